"""agents.learning_curve: the log swcf train writes, its reader, the plot and swcf curve."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.cli import main
from agents.learning_curve import (
    LEARNING_CURVE_FILE,
    pid_level,
    plot_learning_curve,
    read_learning_curve,
)
from agents.residual import make_residual_env
from agents.train import parse_block, train

# a synthetic log, written here by hand: env steps, success rate, CoM fluctuation (mm)
LOG = [
    (2_048, 0.0, 140.5),
    (4_096, 0.2, 120.0),
    (6_144, 0.6, None),  # no finite CoM value in that evaluation
    (8_192, 1.0, 70.25),
]


def _write_log(folder: Path, rows: list[tuple[int, float, float | None]]) -> Path:
    (folder / "eval").mkdir(parents=True, exist_ok=True)
    path = folder / "eval" / LEARNING_CURVE_FILE
    lines = [
        json.dumps({"timesteps": t, "n_episodes": 5, "success_rate": s, "com_fluctuation_mm": c,
                    "swing_x_deg": 1.0, "swing_z_deg": 15.0, "return_mean": 10.0, "episodes": []})
        for t, s, c in reversed(rows)  # out of order on disk: the reader sorts by step
    ]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


def test_plot_draws_what_was_logged(tmp_path: Path) -> None:
    _write_log(tmp_path / "a", LOG)
    _write_log(tmp_path / "b", [(1_000, 0.5, 90.0), (3_000, 0.75, 80.0)])
    curves = {"a": read_learning_curve(tmp_path / "a"), "b": read_learning_curve(tmp_path / "b")}
    pid = {"success_rate": 0.9, "com_fluctuation_mm": 57.1}
    drawn = plot_learning_curve(curves, tmp_path / "plots", pid=pid)
    assert drawn.path == tmp_path / "plots" / "learning_curve.png"
    assert drawn.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and drawn.path.stat().st_size > 5000
    steps = [t for t, _, _ in LOG]
    x, y = drawn.series["success_rate"]["a"]
    assert x.tolist() == steps
    assert y.tolist() == pytest.approx([0.0, 20.0, 60.0, 100.0])  # percent
    x, y = drawn.series["com_fluctuation_mm"]["a"]
    assert x.tolist() == steps
    assert y[[0, 1, 3]].tolist() == [140.5, 120.0, 70.25] and math.isnan(y[2])
    assert drawn.series["success_rate"]["b"][1].tolist() == pytest.approx([50.0, 75.0])
    assert drawn.reference == pytest.approx({"success_rate": 90.0, "com_fluctuation_mm": 57.1})
    # without a PID level: no line
    assert plot_learning_curve(curves, tmp_path / "p2").reference == {}
    with pytest.raises(ValueError, match="no evaluation records"):
        plot_learning_curve({"a": []}, tmp_path)


def test_reader_rejects_a_malformed_log(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=LEARNING_CURVE_FILE):
        read_learning_curve(tmp_path)
    log = tmp_path / LEARNING_CURVE_FILE
    log.write_text('{"timesteps": 10, "success_rate": 0.5}\nnot json\n')
    with pytest.raises(ValueError, match=r"learning_curve.jsonl:2: not JSON"):
        read_learning_curve(log)
    log.write_text('{"timesteps": -1, "success_rate": 0.5}\n')
    with pytest.raises(ValueError, match=r":1: expected an object with an integer 'timesteps'"):
        read_learning_curve(log)


def test_swcf_train_logs_the_curve_and_resume_continues_it(tmp_path: Path) -> None:
    """Two evaluations of 2 episodes (30 steps each) in 128 steps: the log has them, with
    the returns SB3's own evaluations.npz has; a resume keeps them and adds its own; an
    earlier log in a fresh run's folder is replaced."""
    run = tmp_path / "run"
    _write_log(run, [(999_999, 1.0, 1.0)])  # left over from an earlier run in that folder
    cfg = parse_block(
        {"n_timesteps": 128, "policy": "MlpPolicy", "n_steps": 64, "batch_size": 64,
         "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16])",
         "env_kwargs": {"max_episode_steps": 30, "obstacle_height": 0.3}},
        "ppo",
        "SWCF-v0",
    )  # fmt: skip
    kw = {"eval_freq": 64, "n_eval_episodes": 2, "save_freq": 0, "progress_bar": False,
          "verbose": 0, "log": lambda _: None}  # fmt: skip
    train(cfg, run, **kw)
    recs = read_learning_curve(run)
    assert [r["timesteps"] for r in recs] == [64, 128]
    with np.load(run / "eval" / "evaluations.npz") as npz:
        sb3_returns = npz["results"]
        assert npz["timesteps"].tolist() == [64, 128]
    for rec, returns in zip(recs, sb3_returns, strict=True):
        assert rec["n_episodes"] == 2 and [e["length"] for e in rec["episodes"]] == [30, 30]
        assert [e["return"] for e in rec["episodes"]] == pytest.approx(returns.tolist())
        assert rec["return_mean"] == pytest.approx(float(np.mean(returns)))
        coms = [e["com_fluctuation_mm"] for e in rec["episodes"]]
        assert all(c is not None and c >= 0 for c in coms)  # the env's metrics were read
        assert rec["com_fluctuation_mm"] == pytest.approx(float(np.mean(coms)))
        assert rec["success_rate"] == 0.0  # 0.3 s cannot cross a step
    # a kept line with a null mean (an env without metrics) survives the resume as written
    log = run / "eval" / LEARNING_CURVE_FILE
    first, second = log.read_text().splitlines()
    first = json.dumps({**json.loads(first), "com_fluctuation_mm": None})
    log.write_text(f"{first}\n{second}\n")
    train(cfg, run, resume=run, **kw)
    resumed = read_learning_curve(run)
    assert [r["timesteps"] for r in resumed] == [64, 128, 192, 256]
    assert log.read_text().splitlines()[:2] == [first, second]
    assert math.isnan(resumed[0]["com_fluctuation_mm"])


def test_pid_level_is_the_residual_env_at_zero_correction() -> None:
    """pid_level on a residual run's env kwargs (wrapper keys dropped) gives the metrics
    that the residual env with a = 0 gives, episode for episode."""
    kwargs = {"obstacle_height": 0.3, "reset_noise_scale": 0.01, "max_episode_steps": 40,
              "residual_scale": 0.2, "observe_reference": True}  # fmt: skip
    level = pid_level(kwargs, n_seeds=2, seed=7)
    env = make_residual_env(**kwargs)
    coms = []
    for seed in (7, 8):
        env.reset(seed=seed)
        for _ in range(40):
            env.step(np.zeros(6, np.float32))
        coms.append(env.unwrapped.episode_metrics()["com_fluctuation_mm"])
    env.close()
    assert level["n_seeds"] == 2 and level["success_rate"] == 0.0
    assert level["com_fluctuation_mm"] == pytest.approx(float(np.mean(coms)), rel=1e-12)
    assert coms[0] != coms[1]  # the seeds differed


def test_swcf_curve_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write_log(tmp_path / "ppo", LOG)
    out = tmp_path / "plots"
    argv = ["curve", str(tmp_path / "ppo"), "--out", str(out), "--pid-success", "1",
            "--pid-com-mm", "57.1"]  # fmt: skip
    assert main(argv) == 0
    assert (out / "learning_curve.png").stat().st_size > 5000
    assert f"wrote {out / 'learning_curve.png'}" in capsys.readouterr().out
    # errors: a message and exit 2, no traceback
    for bad, needle in (
        (["curve", str(tmp_path / "none"), "--out", str(out), "--pid-seeds", "0"], "no "),
        (["curve", str(tmp_path / "ppo"), "--out", str(out), "--pid-success", "1"], "both"),
        (["curve", str(tmp_path / "ppo"), "--out", str(out)], "config.yaml"),
        (
            [
                "curve",
                str(tmp_path / "ppo"),
                "--out",
                str(out),
                "--labels",
                "a,b",
                "--pid-seeds",
                "0",
            ],
            "--labels",
        ),  # fmt: skip
    ):
        assert main(bad) == 2, bad
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, err
    with pytest.raises(SystemExit) as exc:
        main(["curve", str(tmp_path / "ppo"), "--out", str(out), "--pid-success", "1.5"])
    assert exc.value.code == 2
    # computed PID level: from the run's config.yaml (env kwargs of its evaluation env)
    (tmp_path / "ppo" / "config.yaml").write_text(yaml.safe_dump(
        {"algo": "ppo", "env_id": "SWCF-v0",
         "hyperparams": {"env_kwargs": {"obstacle_height": 0.3, "max_episode_steps": 20}}}
    ))  # fmt: skip
    assert main(["curve", str(tmp_path / "ppo"), "--out", str(out), "--pid-seeds", "1"]) == 0
    assert "PID over 1 seeds: success 0%" in capsys.readouterr().out


def test_pid_level_follows_a_runs_height_cycle() -> None:
    """A residual run's obstacle_heights: the PID's episodes alternate the heights as the
    run's evaluation env does (seed 0 at the first, seed 1 at the second). 250 steps:
    by then the step height shows in the CoM (seed 1: 131.0 mm at 0.3 m, 174.7 at
    0.4111 m), so a level computed at one height fails this."""
    from agents.evaluate import evaluate_policy_episodes, reference_policy_factory
    from agents.policies import PIDPolicy

    kwargs = {"obstacle_height": 0.3, "obstacle_heights": [0.3, 0.4111],
              "max_episode_steps": 250, "residual_scale": 0.2}  # fmt: skip
    level = pid_level(kwargs, n_seeds=2, seed=0)
    coms = []
    for seed, height in ((0, 0.3), (1, 0.4111)):
        res = evaluate_policy_episodes(
            reference_policy_factory("pid"), "SWCF-v0",
            {"obstacle_height": height, "max_episode_steps": 250, **PIDPolicy.env_kwargs},
            episodes=1, seed=seed,
        )  # fmt: skip
        coms.append(res["episodes"][0]["com_fluctuation_mm"])
    assert level["com_fluctuation_mm"] == pytest.approx(float(np.mean(coms)), rel=1e-12)
