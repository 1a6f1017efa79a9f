"""agents.benchmark: bootstrap CIs, policy discovery and ``swcf benchmark`` end to end."""

from __future__ import annotations

import argparse
import inspect
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from agents import cmd_benchmark
from agents.benchmark import (
    DEGENERATE_ALL_EQUAL,
    DEGENERATE_TOO_FEW,
    best_agent,
    bootstrap_ci,
    discover_policies,
    find_run,
    run_benchmark,
)
from agents.evaluate import evaluate_policy_episodes, reference_policy_factory
from agents.train import parse_block, train
from swcf_env.versions import resolved_versions


def test_bca_interval_of_a_normal_mean_is_the_t_interval() -> None:
    """For normal data the 95 % interval of the mean is x̄ ± t₀.₉₇₅,ₙ₋₁·s/√n.  Each bound
    must be within 8 % of that half-width: a 90 % or 99 % interval is 16 % / 31 % off."""
    for s in range(4):
        x = np.random.default_rng(s).normal(10.0, 2.0, 100)
        half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
        ci = bootstrap_ci(x, seed=s)
        assert ci["method"] == "BCa" and ci["n"] == 100
        assert ci["mean"] == pytest.approx(x.mean())
        assert ci["lo"] == pytest.approx(x.mean() - half, abs=0.08 * half)
        assert ci["hi"] == pytest.approx(x.mean() + half, abs=0.08 * half)
        for level in (0.90, 0.99):
            other = bootstrap_ci(x, confidence=level, seed=s)
            assert abs(other["hi"] - (x.mean() + half)) > 0.12 * half, level


def test_bca_corrects_the_skew_that_a_percentile_interval_misses() -> None:
    """Exponential data: the exact 95 % interval of the mean is 2n·x̄/χ²(2n) at 0.975 and
    0.025.  Over 100 samples of 20, each BCa bound is on average nearer to its exact
    value than a percentile bootstrap's (written here with numpy), by more than 2.5 % of
    the bound (measured: 6 % at the lower, 5 % at the upper bound; the percentile
    interval sits too low)."""
    n, rng = 20, np.random.default_rng(2024)
    ratio_bca, ratio_pct = [], []
    for _ in range(100):
        x = rng.exponential(2.0, n)
        exact = 2 * n * x.mean() / stats.chi2.ppf([0.975, 0.025], 2 * n)
        ci = bootstrap_ci(x, seed=1)
        means = x[rng.integers(0, n, size=(9999, n))].mean(axis=1)
        ratio_bca.append(np.array([ci["lo"], ci["hi"]]) / exact)
        ratio_pct.append(np.quantile(means, [0.025, 0.975]) / exact)
    bias_bca = np.abs(np.mean(ratio_bca, axis=0) - 1)
    bias_pct = np.abs(np.mean(ratio_pct, axis=0) - 1)
    assert np.all(bias_bca < bias_pct - 0.025), (bias_bca, bias_pct)


def test_bootstrap_ci_degenerate_cases_and_seeding() -> None:
    # success on 5 of 5 seeds: BCa is undefined, the bounds are the mean and say so
    const = bootstrap_ci([1.0] * 5)
    assert (const["mean"], const["lo"], const["hi"], const["n"]) == (1.0, 1.0, 1.0, 5)
    assert const["method"] == DEGENERATE_ALL_EQUAL
    one = bootstrap_ci([5.0, math.nan])
    assert one["mean"] == 5.0 and one["n"] == 1 and one["method"] == DEGENERATE_TOO_FEW
    assert math.isnan(one["lo"]) and math.isnan(one["hi"])
    empty = bootstrap_ci([math.nan, math.inf])
    assert empty["n"] == 0 and all(math.isnan(empty[k]) for k in ("mean", "lo", "hi"))
    # 4 of 5: a real interval, inside [0, 1], with the rate inside it
    rate = bootstrap_ci([1.0, 1.0, 0.0, 1.0, 1.0])
    assert rate["method"] == "BCa" and 0.0 <= rate["lo"] < 0.8 < rate["hi"] <= 1.0
    assert bootstrap_ci([math.nan, 1.0, 3.0])["n"] == 2
    x = np.random.default_rng(1).normal(10.0, 2.0, 40)
    a, b = bootstrap_ci(x, seed=3), bootstrap_ci(x, seed=3)
    assert a == b  # seeded: the same numbers
    assert bootstrap_ci(x, seed=np.random.default_rng(3)) == a  # a Generator works the same
    assert bootstrap_ci(x, seed=4)["lo"] != a["lo"]  # and the seed is used
    for bad in ({"confidence": 1.0}, {"confidence": 0.0}, {"n_resamples": 10}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            bootstrap_ci(x, **bad)


def test_benchmark_defaults_to_20_seeds() -> None:
    parser = argparse.ArgumentParser()
    cmd_benchmark.add_arguments(parser)
    assert parser.parse_args([]).seeds == 20
    assert inspect.signature(run_benchmark).parameters["n_seeds"].default == 20


def test_missing_algos_are_not_trained(tmp_path: Path) -> None:
    entries = discover_policies(["ppo", "td3"], tmp_path, include_baselines=False,
                                search_pretrained=False)  # fmt: skip
    assert [(e.name, e.status) for e in entries] == [("ppo", "not trained"), ("td3", "not trained")]
    with pytest.raises(ValueError, match="a2c"):
        discover_policies(["a2c"], tmp_path, include_baselines=False)
    entries = discover_policies([], tmp_path, include_baselines=True, search_pretrained=False)
    assert [e.name for e in entries] == ["pid", "conventional"]
    expected = "ok"
    assert {e.status for e in entries} == {expected}


def test_find_run_prefers_direct_then_newest(tmp_path: Path) -> None:
    def fake_run(p: Path) -> Path:
        p.mkdir(parents=True)
        (p / "model.zip").write_bytes(b"")
        (p / "config.yaml").write_text("algo: ppo\n")
        return p

    assert find_run([tmp_path], "ppo") is None
    old = fake_run(tmp_path / "ppo" / "a")
    new = fake_run(tmp_path / "ppo" / "b")
    import os

    os.utime(old / "model.zip", (1, 1))
    assert find_run([tmp_path], "ppo") == new
    direct = fake_run(tmp_path / "sac")
    assert find_run([tmp_path], "sac") == direct


def test_best_agent_picks_highest_success() -> None:
    report = {
        "policies": [
            {"name": "ppo", "kind": "agent", "status": "ok"},
            {"name": "sac", "kind": "agent", "status": "ok"},
            {"name": "pid", "kind": "baseline", "status": "ok"},
        ],
        "results": [
            {"policy": "ppo", "height_mm": 300.0,
             "aggregate": {"success_rate": 0.4, "com_fluctuation_mm": 10.0}},
            {"policy": "sac", "height_mm": 300.0,
             "aggregate": {"success_rate": 0.6, "com_fluctuation_mm": 90.0}},
            {"policy": "pid", "height_mm": 300.0,
             "aggregate": {"success_rate": 1.0, "com_fluctuation_mm": 5.0}},
        ],
    }  # fmt: skip
    assert best_agent(report, 300.0) == "sac"
    assert best_agent(report, 200.0) is None


def test_benchmark_cli_end_to_end(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    cfg = parse_block(
        {"n_timesteps": 128, "policy": "MlpPolicy", "normalize": True, "n_steps": 64,
         "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16])",
         "env_kwargs": {"max_episode_steps": 30}},
        "ppo",
        "SWCF-v0",
    )  # fmt: skip
    train(cfg, runs / "ppo", eval_freq=64, n_eval_episodes=1, save_freq=0, progress_bar=False,
          verbose=0, log=lambda _: None)  # fmt: skip
    out = tmp_path / "bench"
    parser = argparse.ArgumentParser()
    cmd_benchmark.add_arguments(parser)
    args = parser.parse_args(["--algos", "ppo,sac", "--models-dir", str(runs), "--heights-mm",
                              "200,300", "--seeds", "1", "--out", str(out),
                              "--max-episode-steps", "30", "--no-pretrained"])  # fmt: skip
    assert args.include_baselines is True
    assert cmd_benchmark.run(args) == 0

    report = json.loads((out / "benchmark.json").read_text())
    status = {p["name"]: p["status"] for p in report["policies"]}
    assert status["ppo"] == "ok" and status["sac"] == "not trained"
    assert status["pid"] == status["conventional"] == "ok"
    evaluated = {(r["policy"], r["height_mm"]) for r in report["results"]}
    assert {("ppo", 200.0), ("ppo", 300.0)} <= evaluated
    assert {("pid", 300.0), ("conventional", 200.0)} <= evaluated
    for r in report["results"]:
        assert r["env_kwargs"]["obstacle_height"] == pytest.approx(r["height_mm"] / 1000)
        assert set(r["ci"]["success"]) == {"mean", "lo", "hi", "n", "method"}
        assert r["ci"]["success"]["method"] == DEGENERATE_TOO_FEW  # one seed: no interval
        assert r["aggregate"]["n_episodes"] == 1
        assert r["aggregate"]["success_rate"] == 0.0  # 30 steps (0.6 s) cross nothing
    # each cell is the library's evaluation of that policy with the env keywords it reports
    pid = next(r for r in report["results"] if (r["policy"], r["height_mm"]) == ("pid", 300.0))
    direct = evaluate_policy_episodes(reference_policy_factory("pid"), "SWCF-v0",
                                      pid["env_kwargs"], episodes=1, seed=0)  # fmt: skip
    assert pid["episodes"][0]["return"] == direct["episodes"][0]["return"]
    assert pid["episodes"][0]["length"] == direct["episodes"][0]["length"] == 30

    md = (out / "benchmark.md").read_text()
    for name in ("ppo", "sac", "pid", "conventional"):
        assert f"| {name} |" in md
    assert "not trained" in md and "## Success rate vs obstacle height" in md
    assert "## Paper metrics at 300 mm" in md and "paper ADAMS, pid" in md
    for png in ("success_vs_height.png", "metrics_bars.png", "learning_curves.png",
                "learning_curve_vs_pid.png", "comparison_300mm.png"):  # fmt: skip
        assert (out / png).stat().st_size > 1000, png
        assert str(out / png) in report["plots"]


def test_robustness_markdown_names_the_command_that_wrote_it(tmp_path, monkeypatch) -> None:
    """The header of robustness.md is the command line, runnable as printed."""
    import benchmarks.robustness as rb

    row = {"policy": "pid", "condition": "nominal", "height_mm": 300.0, "seeds": 2,
           "success": {"mean": 1.0, "lo": 1.0, "hi": 1.0}}  # fmt: skip
    monkeypatch.setattr(rb, "run", lambda *a, **k: [row])
    assert rb.main(["--seeds", "2", "--out", str(tmp_path)]) == 0
    head = (tmp_path / "robustness.md").read_text().splitlines()[0]
    assert "`python -m benchmarks.robustness --seeds 2`" in head
    # the versions that made the numbers are recorded beside them
    import mujoco

    report = json.loads((tmp_path / "robustness.json").read_text())
    assert report["rows"] == [row] and report["versions"]["mujoco"] == mujoco.__version__
    assert f"Versions: mujoco {mujoco.__version__}," in (tmp_path / "robustness.md").read_text()
    rb.main(["pretrained:ars", "--seeds", "2", "--no-baselines", "--name", "x", "--out",
             str(tmp_path)])  # fmt: skip
    head = (tmp_path / "x.md").read_text().splitlines()[0]
    assert (
        "`python -m benchmarks.robustness pretrained:ars --seeds 2 --no-baselines --name x`" in head
    )


def _pid_returns(tmp_path: Path, *extra: str) -> tuple[dict, list[float]]:
    """The PID cell of a 2-seed, 10-step benchmark at 300 mm: its env keywords and returns."""
    out = tmp_path / "bench"
    parser = argparse.ArgumentParser()
    cmd_benchmark.add_arguments(parser)
    args = parser.parse_args(["--algos", "ppo", "--models-dir", str(tmp_path / "none"),
                              "--heights-mm", "300", "--seeds", "2", "--out", str(out),
                              "--max-episode-steps", "10", "--no-pretrained", "--no-plots",
                              "--no-progress-bar", *extra])  # fmt: skip
    assert cmd_benchmark.run(args) == 0
    report = json.loads((out / "benchmark.json").read_text())
    assert report["settings"]["versions"] == resolved_versions()
    (cell,) = [r for r in report["results"] if r["policy"] == "pid"]
    return cell["env_kwargs"], [e["return"] for e in cell["episodes"]]


def test_benchmark_reset_noise_zero_reaches_every_env(tmp_path: Path) -> None:
    """``--reset-noise 0`` (falsy, yet given) reaches the env: the cell's env keywords carry
    it and its episodes are a direct evaluation with ``reset_noise_scale=0``; without the
    option the default noise runs (other returns)."""
    kwargs, zero = _pid_returns(tmp_path, "--reset-noise", "0")
    assert kwargs["reset_noise_scale"] == 0.0
    direct = evaluate_policy_episodes(reference_policy_factory("pid"), "SWCF-v0", kwargs,
                                      episodes=2, seed=0)  # fmt: skip
    assert zero == [e["return"] for e in direct["episodes"]]
    default_kwargs, noisy = _pid_returns(tmp_path)
    assert "reset_noise_scale" not in default_kwargs
    assert zero[0] != noisy[0] and zero[1] != noisy[1], (zero, noisy)
