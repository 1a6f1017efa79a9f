"""agents.evaluate: one evaluation path for models and reference policies; swcf evaluate."""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from agents import cmd_evaluate
from agents.evaluate import (
    SCALAR_METRICS,
    aggregate_episodes,
    evaluate_policy_episodes,
    load_model,
    reference_policy_env_kwargs,
    reference_policy_factory,
    rollout_traces,
    to_jsonable,
)
from agents.safe_load import load_vecnormalize
from agents.train import make_env, parse_block, train

STEPS = 40  # SWCF episode length in these tests (0.8 s at 50 Hz)

AGG_KEYS = {"success_rate", "n_episodes", "n_success", "peak_wheel_force_n", *SCALAR_METRICS}
EPISODE_KEYS = {"seed", "return", "length", "success", "peak_wheel_force_n", *SCALAR_METRICS}


@pytest.fixture(scope="module")
def swcf_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """A tiny PPO run on SWCF-v0; returns the folder and the training obs_rms mean."""
    out = tmp_path_factory.mktemp("ppo_run")
    cfg = parse_block(
        {"n_timesteps": 256, "policy": "MlpPolicy", "normalize": True, "n_steps": 128,
         "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16])",
         "env_kwargs": {"max_episode_steps": STEPS, "obstacle_height": 0.2}},
        "ppo",
        "SWCF-v0",
    )  # fmt: skip
    res = train(cfg, out, eval_freq=0, save_freq=0, progress_bar=False, verbose=0,
                log=lambda _: None)  # fmt: skip
    mean = res.model.get_vec_normalize_env().obs_rms.mean.copy()
    return out, mean


class _Recorder:
    """A policy that records what evaluate passes to predict()."""

    def __init__(self, action_dim: int, value: float = 0.0) -> None:
        self.calls: list[tuple[tuple[int, ...], bool]] = []
        self.action = np.full((1, action_dim), value, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls.append((np.shape(observation), bool(np.asarray(episode_start)[0])))
        return self.action, state


# --------------------------------------------------------------------------- generic env
def test_generic_env_schema_seeds_and_episode_start() -> None:
    rec = _Recorder(1, 0.5)
    res = evaluate_policy_episodes(
        rec, "Pendulum-v1", {"max_episode_steps": 5}, episodes=3, seed=10
    )
    assert [e["seed"] for e in res["episodes"]] == [10, 11, 12]
    assert all(e["length"] == 5 and e["truncated"] for e in res["episodes"])
    # batched observations, episode_start True exactly at each episode's first step
    assert {c[0] for c in rec.calls} == {(1, 3)}
    assert [c[1] for c in rec.calls] == ([True] + [False] * 4) * 3
    assert set(res["aggregate"]) >= AGG_KEYS
    assert res["aggregate"]["n_episodes"] == 3 and res["aggregate"]["success_rate"] == 0.0
    assert math.isnan(res["aggregate"]["com_fluctuation_mm"])  # Pendulum has no metrics
    # Pendulum's reset state depends on the seed → returns differ across seeds, repeat equal
    again = evaluate_policy_episodes(
        _Recorder(1, 0.5), "Pendulum-v1", {"max_episode_steps": 5}, episodes=3, seed=10
    )
    assert [e["return"] for e in again["episodes"]] == [e["return"] for e in res["episodes"]]
    assert len({e["return"] for e in res["episodes"]}) == 3


def test_policy_factory_is_built_on_the_evaluation_env() -> None:
    seen = []

    def factory(env: gym.Env) -> _Recorder:
        seen.append(env.spec.id)
        return _Recorder(env.action_space.shape[0])

    evaluate_policy_episodes(factory, "Pendulum-v1", {"max_episode_steps": 2}, episodes=1)
    assert seen == ["Pendulum-v1"]
    with pytest.raises(TypeError):
        evaluate_policy_episodes(42, "Pendulum-v1", {"max_episode_steps": 2}, episodes=1)


def test_aggregate_is_nan_aware() -> None:
    def ep(success: bool, com: float, cross: float) -> dict:
        rec = {"seed": 0, "return": 1.0, "length": 3, "success": success, "has_metrics": True}
        rec.update(dict.fromkeys(SCALAR_METRICS, 1.0))
        rec.update(com_fluctuation_mm=com, crossing_time_s=cross)
        rec["peak_wheel_force_n"] = {"front": 10.0, "middle": math.nan, "rear": 30.0}
        return rec

    agg = aggregate_episodes([ep(True, 40.0, 2.0), ep(False, 60.0, math.nan), ep(True, 50.0, 4.0)])
    assert agg["success_rate"] == pytest.approx(2 / 3)
    assert agg["com_fluctuation_mm"] == pytest.approx(50.0)
    assert agg["crossing_time_s"] == pytest.approx(3.0)  # over the successful episodes
    assert math.isnan(agg["peak_wheel_force_n"]["middle"])
    assert agg["peak_wheel_force_n"]["rear"] == 30.0
    assert to_jsonable(agg)["peak_wheel_force_n"]["middle"] is None


# --------------------------------------------------------------------------- SWCF
def test_load_model_freezes_saved_normalisation(swcf_run: tuple[Path, np.ndarray]) -> None:
    run, trained_mean = swcf_run
    loaded = load_model(run)
    assert loaded.algo == "ppo" and loaded.env_id == "SWCF-v0"
    vn = loaded.vecnormalize
    assert isinstance(vn, VecNormalize)
    assert vn.training is False and vn.norm_reward is False
    np.testing.assert_array_equal(vn.obs_rms.mean, trained_mean)
    saved = load_vecnormalize(run / "vecnormalize.npz", make_env("SWCF-v0", 1, 0))
    np.testing.assert_array_equal(vn.obs_rms.mean, saved.obs_rms.mean)
    np.testing.assert_array_equal(vn.obs_rms.var, saved.obs_rms.var)
    # predict() acts on the normalised observation
    env = gym.make("SWCF-v0", max_episode_steps=STEPS)
    obs, _ = env.reset(seed=0)
    env.close()
    o = obs[None]
    assert not np.allclose(vn.normalize_obs(o), o)
    a_loaded, _ = loaded.predict(o, deterministic=True)
    a_manual, _ = loaded.model.predict(vn.normalize_obs(o), deterministic=True)
    np.testing.assert_array_equal(a_loaded, a_manual)
    # frozen: evaluating does not move the statistics
    evaluate_policy_episodes(loaded, "SWCF-v0", loaded.env_kwargs, episodes=1)
    np.testing.assert_array_equal(vn.obs_rms.mean, trained_mean)


def test_swcf_evaluation_metrics_and_determinism(swcf_run: tuple[Path, np.ndarray]) -> None:
    run, _ = swcf_run
    loaded = load_model(run)
    kw = dict(loaded.env_kwargs)
    a = evaluate_policy_episodes(loaded, "SWCF-v0", kw, episodes=2, seed=4)
    b = evaluate_policy_episodes(loaded, "SWCF-v0", kw, episodes=2, seed=4)
    assert json.dumps(to_jsonable(a)) == json.dumps(to_jsonable(b))
    for e in a["episodes"]:
        assert set(e) >= EPISODE_KEYS
        assert e["has_metrics"], "SWCF episodes must end with episode_metrics"
        assert e["length"] <= STEPS
        assert e["com_fluctuation_mm"] >= 0 and e["swing_x_deg"] >= 0
        assert e["duration_s"] > 0
        assert set(e["peak_wheel_force_n"]) == {"front", "middle", "rear"}
    assert a["aggregate"]["n_with_metrics"] == 2
    # the same policy through a bare SB3 model + vecnormalize_path gives the same numbers
    c = evaluate_policy_episodes(
        loaded.model, "SWCF-v0", kw, episodes=2, seed=4,
        vecnormalize_path=run / "vecnormalize.npz",
    )  # fmt: skip
    assert [e["return"] for e in c["episodes"]] == [e["return"] for e in a["episodes"]]


def test_rollout_traces_shapes(swcf_run: tuple[Path, np.ndarray]) -> None:
    run, _ = swcf_run
    loaded = load_model(run)
    tr = rollout_traces(loaded, "SWCF-v0", loaded.env_kwargs, seed=0)
    n = len(tr["reward"])
    assert 0 < n <= STEPS
    assert tr["time_s"].shape == (n + 1,)
    assert np.allclose(np.diff(tr["time_s"]), gym.make("SWCF-v0").unwrapped.dt)
    assert tr["com_position_m"].shape == (n + 1, 3)
    assert tr["frame_rpy_rad"].shape == (n + 1, 3)
    assert tr["wheel_normal_force_n"].shape == (n + 1, 6)
    assert tr["action"].shape == (n, 6)
    assert tr["episode"]["length"] == n
    # the series are the episode's own: its rewards add up to its return, and the first row
    # is the seeded reset's info
    assert float(np.sum(tr["reward"])) == pytest.approx(tr["episode"]["return"], abs=1e-5)
    env = gym.make("SWCF-v0", **loaded.env_kwargs)
    _, info = env.reset(seed=0)
    env.close()
    np.testing.assert_array_equal(tr["com_position_m"][0], info["com_position_m"])
    np.testing.assert_array_equal(tr["wheel_normal_force_n"][0], info["wheel_normal_force_n"])


def test_cli_evaluate_model_writes_json(
    swcf_run: tuple[Path, np.ndarray], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    run, _ = swcf_run
    parser = argparse.ArgumentParser()
    cmd_evaluate.add_arguments(parser)
    out = tmp_path / "eval.json"
    args = parser.parse_args(["--model", str(run), "--episodes", "2", "--seed", "7",
                              "--obstacle-height-mm", "150", "--json", str(out)])  # fmt: skip
    assert cmd_evaluate.run(args) == 0
    data = json.loads(out.read_text())
    assert data["env_kwargs"]["obstacle_height"] == pytest.approx(0.15)
    assert data["env_kwargs"]["max_episode_steps"] == STEPS  # from the run's config
    assert [e["seed"] for e in data["episodes"]] == [7, 8]
    assert set(data["aggregate"]) >= AGG_KEYS
    assert "CoM mm" in capsys.readouterr().out


def test_cli_evaluate_model_file_reads_the_checkpoint_and_its_statistics(
    swcf_run: tuple[Path, np.ndarray], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """``--model-file checkpoints/rl_model_N_steps.zip`` loads that zip with the
    ``rl_model_vecnormalize_N_steps.npz`` beside it: the same weights with shifted
    observation statistics give other returns than ``model.zip``; a missing file and
    ``--model-file`` without ``--model`` are usage errors naming it."""
    import shutil

    src, _ = swcf_run
    run = tmp_path / "run"
    shutil.copytree(src, run)
    (run / "checkpoints").mkdir(exist_ok=True)
    shutil.copy(run / "model.zip", run / "checkpoints" / "rl_model_7_steps.zip")
    with np.load(run / "vecnormalize.npz", allow_pickle=False) as f:
        stats = {k: f[k] for k in f.files}
    stats = {k: (v + 0.5 if k == "obs_mean" else v) for k, v in stats.items()}
    assert "obs_mean" in stats, sorted(stats)
    np.savez(run / "checkpoints" / "rl_model_vecnormalize_7_steps.npz", **stats)

    def returns(*extra: str) -> list[float]:
        parser = argparse.ArgumentParser()
        cmd_evaluate.add_arguments(parser)
        out = tmp_path / f"e{len(list(tmp_path.iterdir()))}.json"
        argv = ["--model", str(run), "--episodes", "1", "--json", str(out), *extra]
        assert cmd_evaluate.run(parser.parse_args(argv)) == 0
        return [e["return"] for e in json.loads(out.read_text())["episodes"]]

    plain = returns()
    assert returns("--model-file", "model.zip") == plain
    assert returns("--model-file", "checkpoints/rl_model_7_steps.zip") != plain
    capsys.readouterr()
    for argv, message in ((["--model", str(run), "--model-file", "nope.zip"], "nope.zip"),
                          (["--policy", "pid", "--model-file", "model.zip"],
                           "--model-file needs --model")):  # fmt: skip
        parser = argparse.ArgumentParser()
        cmd_evaluate.add_arguments(parser)
        assert cmd_evaluate.run(parser.parse_args([*argv, "--episodes", "1"])) == 2
        err = capsys.readouterr().err
        assert message in err, err


@pytest.mark.parametrize("name", ["pid", "conventional"])
def test_cli_evaluate_reference_policy(name: str, tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    cmd_evaluate.add_arguments(parser)
    out = tmp_path / "ref.json"
    args = parser.parse_args(["--policy", name, "--episodes", "1", "--max-episode-steps", "60",
                              "--json", str(out)])  # fmt: skip
    assert cmd_evaluate.run(args) == 0
    data = json.loads(out.read_text())
    assert data["policy"] == name and data["episodes"][0]["has_metrics"]
    # the CLI's episode is the library's: the same policy, env keywords and seed
    kw = {**reference_policy_env_kwargs(name), "max_episode_steps": 60}
    direct = evaluate_policy_episodes(reference_policy_factory(name), "SWCF-v0", kw, episodes=1)
    for key in ("return", "length", "com_fluctuation_mm", "swing_x_deg", "swing_z_deg"):
        assert data["episodes"][0][key] == direct["episodes"][0][key], key


def _pid_evaluation(tmp_path: Path, episodes: int, *extra: str) -> dict:
    """``swcf evaluate --policy pid`` for 40 steps with ``extra`` options; its JSON."""
    parser = argparse.ArgumentParser()
    cmd_evaluate.add_arguments(parser)
    out = tmp_path / f"pid{len(list(tmp_path.iterdir()))}.json"
    argv = ["--policy", "pid", "--episodes", str(episodes), "--max-episode-steps", "40",
            "--json", str(out), *extra]  # fmt: skip
    assert cmd_evaluate.run(parser.parse_args(argv)) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize(("noise", "distinct"), [("0", False), (None, True)])
def test_cli_evaluate_reset_noise_makes_seeds_differ(
    noise: str | None, distinct: bool, tmp_path: Path
) -> None:
    """``--reset-noise 0`` (and no start-position noise difference in the first 0.4 s of
    a flat approach) repeats one start pose; the default noise gives each seed its own."""
    data = _pid_evaluation(tmp_path, 2, *(() if noise is None else ("--reset-noise", noise)))
    if noise is not None:
        assert data["env_kwargs"]["reset_noise_scale"] == 0.0
    swings = [e["swing_z_deg"] for e in data["episodes"]]
    assert (abs(swings[0] - swings[1]) > 1e-6) == distinct, swings


def test_cli_evaluate_physics_timestep_overrides_the_env(tmp_path: Path, capsys) -> None:
    """``--physics-timestep-ms 2`` runs the 2 ms physics (another trajectory than the 1 ms
    default on the same seed); a timestep outside the env's range is a usage error naming it."""
    default = _pid_evaluation(tmp_path, 1)
    two_ms = _pid_evaluation(tmp_path, 1, "--physics-timestep-ms", "2")
    assert "physics_timestep" not in default["env_kwargs"]
    assert two_ms["env_kwargs"]["physics_timestep"] == 0.002
    swings = [d["episodes"][0]["swing_z_deg"] for d in (default, two_ms)]
    assert abs(swings[0] - swings[1]) > 1e-6, swings
    parser = argparse.ArgumentParser()
    cmd_evaluate.add_arguments(parser)
    capsys.readouterr()
    # refused while the options are parsed, before any env is built or a bar started
    for value, reason in (("5", r"\[0.0001, 0.002\] s"), ("1.5", "does not divide"),
                          ("x", "expected a number")):  # fmt: skip
        with pytest.raises(SystemExit) as exc:
            parser.parse_args(["--policy", "pid", "--physics-timestep-ms", value])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "--physics-timestep-ms" in err and re.search(reason, err), err
