"""Reliability: bad input, physics divergence, determinism and training robustness.

Extends tests/test_env.py (NaN/inf/shape/string actions, a first set of bad kwargs) and
tests/test_train.py (unknown/missing config keys, in-process Ctrl-C, resume) without
repeating them.  Every bad input must give a ``ValueError``/``TypeError`` naming the
argument (and its range) or a documented clip — never a MuJoCo traceback or a silent NaN.
docs/reliability.md tabulates the cases.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from train_cli import default_sigint

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env.coupling import compiled_callback

ROOT = Path(__file__).resolve().parent.parent
BACKENDS = ["python"] + (["numba"] if compiled_callback() is not None else [])


@pytest.fixture(scope="module")
def env() -> gym.Env:
    e = gym.make("SWCF-v0")
    e.reset(seed=0)
    yield e
    e.close()


# --------------------------------------------------------------------------- bad actions
@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        ([-np.inf, 0, 0, 0, 0, 0], ValueError, "finite"),
        (np.array([0, 0, np.nan, 0, 0, 0], dtype=np.float32), ValueError, "finite"),
        (np.zeros(6, dtype=complex), TypeError, "complex"),
        (np.full(6, 0.5 + 0.5j), TypeError, "real numeric"),
        (np.array([object()] * 6), TypeError, "object"),
        (np.zeros(6, dtype=object), TypeError, "object"),
        (["0.1"] * 6, TypeError, "real numeric"),
        (np.zeros(6, dtype=bool), TypeError, "bool"),
        (None, TypeError, "real numeric"),
        ({"a": 1}, TypeError, "real numeric"),
        ([10**400, 0, 0, 0, 0, 0], TypeError, "real numeric"),
        ([[0.0, 1.0], [2.0]], TypeError, "numeric array"),
        (0.0, ValueError, r"shape \(6,\)"),
        ([], ValueError, r"shape \(6,\)"),
        (np.zeros(8), ValueError, r"shape \(6,\)"),
    ],
)
def test_bad_action_matrix(env: gym.Env, action: Any, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        env.step(action)
    obs, *_ = env.step(np.zeros(6))  # the rejected action changed nothing
    assert np.isfinite(obs).all()


@pytest.mark.parametrize(
    "action",
    [
        np.zeros(6, dtype=np.float16),
        np.zeros(6, dtype=np.float32),
        np.zeros(6, dtype=np.int64),
        np.zeros(6, dtype=np.uint8),
        (0, 0, 0, 0, 0, 0),
        [1e308, -1e308, 2.0, -5.0, 0.0, 1.0],
    ],
)
def test_real_numeric_actions_are_accepted_and_clipped(env: gym.Env, action: Any) -> None:
    before = np.array(action, dtype=float).copy()
    obs, r, *_, info = env.step(action)
    assert np.isfinite(obs).all() and np.isfinite(r)
    assert info["action_clipped"] == int(np.count_nonzero(np.abs(before) > 1))
    np.testing.assert_array_equal(np.asarray(action, dtype=float), before)  # not mutated


def test_eight_actions_in_drive_mode_action() -> None:
    e = gym.make("SWCF-v0", drive_mode="action")
    e.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        e.step(np.zeros(6))
    assert np.isfinite(e.step(np.full(8, 3.0))[0]).all()
    e.close()


# --------------------------------------------------------------------------- bad kwargs
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"obstacle_height": None}, TypeError, "obstacle_height"),
        ({"obstacle_height": "0.3"}, TypeError, "obstacle_height"),
        ({"obstacle_height": float("nan")}, ValueError, r"obstacle_height.*\[0.0, 0.6\] m"),
        ({"obstacle_height": 0.61}, ValueError, r"obstacle_height.*\[0.0, 0.6\] m"),
        ({"frame_skip": -1}, ValueError, r"frame_skip.*\[1, 1000\]"),
        ({"frame_skip": 10**9}, ValueError, r"frame_skip.*\[1, 1000\]"),
        ({"frame_skip": True}, TypeError, "frame_skip"),
        ({"physics_timestep": -0.001}, ValueError, r"physics_timestep.*\[0.0001, 0.002\] s"),
        ({"physics_timestep": 0.0}, ValueError, "physics_timestep"),
        ({"physics_timestep": float("inf")}, ValueError, "physics_timestep"),
        ({"physics_timestep": "1ms"}, TypeError, "physics_timestep"),
        ({"domain_randomization": {"friction": -0.1}}, ValueError, r"friction.*\[0, 1\)"),
        ({"domain_randomization": {"friction": 1.0}}, ValueError, r"friction.*\[0, 1\)"),
        ({"domain_randomization": {"friction": "x"}}, TypeError, "friction"),
        ({"domain_randomization": ["friction"]}, TypeError, "domain_randomization"),
        ({"profile_points": 0}, ValueError, r"profile_points.*\[1, 10000\]"),
        ({"profile_points": 10**7}, ValueError, r"profile_points.*\[1, 10000\]"),
        ({"profile_points": 5.0}, TypeError, "profile_points"),
        ({"profile_spacing": 0.0}, ValueError, "profile_spacing"),
        ({"profile_spacing": 1e9}, ValueError, r"profile_spacing.*\(0.0, 1.0\] m"),
        ({"profile_start": float("inf")}, ValueError, "profile_start"),
        ({"width": 0}, ValueError, r"width.*\[1, 1920\]"),
        ({"width": 10**6}, ValueError, r"width.*\[1, 1920\]"),
        ({"height": -1}, ValueError, "height"),
        ({"height": 4000}, ValueError, r"height.*\[1, 1080\]"),
        ({"camera_name": "nope"}, ValueError, r"camera_name.*\['side', 'chase'\]"),
        ({"camera_name": 3}, TypeError, "camera_name"),
        ({"obstacle_distance": 0.0}, ValueError, "obstacle_distance"),
        ({"obstacle_distance": 1e6}, ValueError, r"obstacle_distance.*\(0.0, 100.0\] m"),
        ({"obstacle_distance": float("nan")}, ValueError, "obstacle_distance"),
        ({"privileged": "yes"}, TypeError, "privileged"),
        ({"tip_over_angle": 2.0}, ValueError, "tip_over_angle"),
        ({"reset_noise_scale": -0.1}, ValueError, "reset_noise_scale"),
        ({"obs_noise_scale": float("inf")}, ValueError, "obs_noise_scale"),
        ({"terrain": "moon"}, ValueError, "terrain"),
        ({"drive_mode": "fast"}, ValueError, "drive_mode"),
        ({"tilt_cost_weight": float("nan")}, ValueError, "tilt_cost_weight"),
    ],
)
def test_bad_constructor_matrix(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        gym.make("SWCF-v0", **kwargs)


def test_unknown_camera_fails_at_construction_not_at_render() -> None:
    with pytest.raises(ValueError, match="camera_name"):
        gym.make("SWCF-v0", render_mode="rgb_array", camera_name="top")
    from swcf_env.render import gl_available

    for cam in ("chase", None):  # None: MuJoCo's free camera
        e = gym.make("SWCF-v0", render_mode="rgb_array", camera_name=cam, width=64, height=48)
        e.reset(seed=0)
        if gl_available():  # headless machines without EGL/OSMesa cannot draw at all
            assert e.render().shape == (48, 64, 3)
        e.close()
        e.close()  # twice is safe


def test_reset_noise_beyond_the_leg_limits_is_clipped() -> None:
    """A huge reset_noise_scale is a documented clip to the leg-angle limits."""
    e = gym.make("SWCF-v0", reset_noise_scale=10.0)
    u = e.unwrapped
    obs, _ = e.reset(seed=0)
    assert np.isfinite(obs).all()
    assert np.all(u.physics.target_angle >= u.physics.angle_min)
    assert np.all(u.physics.target_angle <= u.physics.angle_max)
    e.close()


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"bogus": 1}, ValueError, r"bogus.*allowed: \['faults'\]"),
        ({"faults": None, "seed": 3}, ValueError, "seed"),
        ([("faults", None)], TypeError, "options"),
        ("faults", TypeError, "options"),
    ],
)
def test_reset_options_are_checked(env: gym.Env, options: Any, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        env.reset(seed=0, options=options)
    obs, _ = env.reset(seed=0, options={})  # {} and None are fine
    assert np.isfinite(obs).all()


# --------------------------------------------------------------------------- configs, files
def _block(**changes: Any) -> dict:
    base = {"n_timesteps": 128, "policy": "MlpPolicy", "n_steps": 64, "batch_size": 32}
    base.update(changes)
    return {k: v for k, v in base.items() if v is not None}


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ({"SWCF-v0": _block(policy=None)}, "missing required key 'policy'"),
        ({"SWCF-v0": _block(n_timesteps="many")}, "n_timesteps must be a number"),
        ({"SWCF-v0": _block(n_timesteps=0)}, "n_timesteps must be an integer ≥ 1"),
        ({"SWCF-v0": _block(n_envs=-2)}, "n_envs must be an integer ≥ 1"),
        ({"SWCF-v0": _block(env_kwargs=[0.3])}, "env_kwargs must be a mapping"),
        ({"SWCF-v0": _block(policy="a.b.Policy")}, "policy must be one of"),
        ({"SWCF-v0": _block(learning_rate="fast")}, "learning_rate: expected a number"),
        ({"SWCF-v0": ["n_timesteps", 1]}, "expected a mapping of hyperparameters"),
        (["SWCF-v0"], "expected a mapping of env id"),
        (None, "expected a mapping of env id"),
        ("SWCF-v0: {n_timesteps: [1, 2", "invalid YAML"),
    ],
)
def test_bad_yaml_configs_name_the_problem(tmp_path: Path, content: Any, match: str) -> None:
    from agents.train import load_config

    p = tmp_path / "bad.yaml"
    p.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
    with pytest.raises(ValueError, match=match):
        load_config(p, "ppo", "SWCF-v0")


def test_unknown_env_kwarg_in_config_is_named_at_train_time(tmp_path: Path) -> None:
    from agents.train import parse_block, train

    cfg = parse_block(_block(env_kwargs={"obstacle_hieght": 0.3}), "ppo", "SWCF-v0")
    with pytest.raises(TypeError, match="obstacle_hieght"):
        train(cfg, tmp_path, eval_freq=0, save_freq=0, progress_bar=False, verbose=0,
              log=lambda _: None)  # fmt: skip


def test_evaluate_missing_model_is_a_clean_error(capsys: pytest.CaptureFixture) -> None:
    from agents.cli import main

    assert main(["evaluate", "--model", "/nonexistent", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "swcf evaluate:" in err and "/nonexistent" in err and "Traceback" not in err


# --------------------------------------------------------------------------- divergence
def _diverge(kind: str, u: Any) -> None:
    """Break the state between two steps (the test-only hook: write into MjData/bank)."""
    if kind == "nan_qvel":
        u.data.qvel[3] = np.nan
    elif kind == "nan_qpos":
        u.data.qpos[2] = np.nan
    elif kind == "huge_qvel":
        u.data.qvel[0] = 1e12  # finite but beyond MuJoCo's mjMAXVAL: it auto-resets
    elif kind == "nan_pressure":
        u.physics.bank.state[3, 1] = float("nan")  # load pressure row


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", ["nan_qvel", "nan_qpos", "huge_qvel", "nan_pressure"])
def test_divergence_terminates_cleanly_and_reset_recovers(
    backend: str, kind: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MuJoCo silently auto-resets a non-finite state to qpos0 and only leaves a warning;
    the env must see it (every backend, numba's control callback included): terminated,
    failure "divergence: …", finite observation and reward, then a normal reset."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    e = gym.make("SWCF-v0", action_mode="valve", privileged=True)
    u = e.unwrapped
    u.physics.backend = backend
    first, _ = e.reset(seed=0)
    e.step(np.zeros(6))
    _diverge(kind, u)
    obs, r, term, trunc, info = e.step(np.full(6, 0.2))
    assert term and not trunc
    assert info["failure"].startswith("divergence"), info["failure"]
    assert np.isfinite(obs).all() and np.isfinite(r)
    assert "episode_metrics" in info
    again, _ = e.reset(seed=0)
    np.testing.assert_array_equal(again, first)  # the next episode is a normal one
    for _ in range(5):
        obs, _, term, _, info = e.step(np.full(6, 0.2))
        assert not term and np.isfinite(obs).all(), info["failure"]
    e.close()


def test_absurd_supply_pressure_never_gives_nan(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """10⁶ × P_s (a stiff, wild setting): the episode ends with a named failure, finite."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    from swcf_env.params import ASSUMPTIONS, HYDRAULICS

    e = gym.make("SWCF-v0")
    u = e.unwrapped
    e.reset(seed=0)
    u.physics.rebuild_bank(HYDRAULICS, ASSUMPTIONS.replace(supply_pressure=1.6e13))
    term, info = False, {}
    for k in range(550):  # one whole 11 s episode: the chassis shakes itself over
        obs, r, term, _, info = e.step(np.full(6, 1.0 if k % 2 else -1.0))
        assert np.isfinite(obs).all() and np.isfinite(r)
        if term:
            break
    failure = str(info["failure"])
    assert term and (failure in ("tip_over", "frame_contact") or failure.startswith("diverg"))
    e.close()


# --------------------------------------------------------------------------- determinism
def _digest_info(h: Any, info: dict) -> None:
    for key in sorted(info):
        v = info[key]
        h.update(key.encode())
        if isinstance(v, np.ndarray):
            h.update(v.tobytes())
        elif isinstance(v, dict):
            _digest_info(h, v)
        else:
            h.update(repr(v).encode())


def rollout_digest(seed: int, steps: int = 1000, **kwargs: Any) -> tuple[str, np.ndarray]:
    """SHA-256 of every observation, reward, flag and info of ``steps`` random-action
    steps (resets without a seed after each episode end); and the first observation."""
    e = gym.make("SWCF-v0", reset_noise_scale=0.05, obs_noise_scale=0.01, **kwargs)
    obs, info = e.reset(seed=seed)
    first = obs.copy()
    rng = np.random.default_rng(seed)
    h = hashlib.sha256(obs.tobytes())
    _digest_info(h, info)
    for _ in range(steps):
        obs, r, term, trunc, info = e.step(rng.uniform(-1, 1, 6))
        h.update(obs.tobytes() + np.float64(r).tobytes() + bytes([term, trunc]))
        _digest_info(h, info)
        if term or trunc:
            obs, info = e.reset()
            h.update(obs.tobytes())
    e.close()
    return h.hexdigest(), first


def test_same_seed_is_bitwise_identical_over_1000_steps_and_across_processes() -> None:
    d1, _ = rollout_digest(7)
    d2, _ = rollout_digest(7)
    assert d1 == d2
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "123"}
    proc = subprocess.run(
        [sys.executable, __file__, "--digest", "7"], capture_output=True, text=True,
        cwd=ROOT, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == d1
    d3, _ = rollout_digest(8)
    assert d3 != d1


def test_reset_seed_after_a_long_run_equals_a_fresh_env() -> None:
    kwargs = {"reset_noise_scale": 0.05, "domain_randomization": {"mass": 0.1, "friction": 0.2,
              "supply_pressure": 0.1}}  # fmt: skip
    used = gym.make("SWCF-v0", **kwargs)
    used.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(600):  # past one time-limit truncation
        *_, term, trunc, _ = used.step(rng.uniform(-1, 1, 6))
        if term or trunc:
            used.reset()
    fresh = gym.make("SWCF-v0", **kwargs)
    a, _ = used.reset(seed=42)
    b, _ = fresh.reset(seed=42)
    np.testing.assert_array_equal(a, b)
    acts = rng.uniform(-1, 1, (20, 6))
    for x in acts:
        np.testing.assert_array_equal(used.step(x)[0], fresh.step(x)[0])
    c, _ = fresh.reset(seed=43)
    assert not np.array_equal(b, c)  # reset noise and randomisation follow the seed
    used.close()
    fresh.close()


# --------------------------------------------------------------------------- training
def test_sigint_leaves_a_loadable_checkpoint_and_resume_continues(tmp_path: Path) -> None:
    """A real SIGINT to `swcf train` (subprocess) after its first rollout: exit 130, a
    checkpoint that loads, and --resume continues the step count from it."""
    from stable_baselines3 import PPO

    from agents import cmd_train

    conf = tmp_path / "ppo.yaml"
    block = _block(n_timesteps=200_000, n_epochs=1, policy_kwargs="dict(net_arch=[8])",
                   normalize=True)  # fmt: skip
    conf.write_text(yaml.safe_dump({"SWCF-v0": block}))
    out = tmp_path / "run"
    args = ["train", "--algo", "ppo", "--config", str(conf), "--max-episode-steps", "30",
            "--eval-freq", "0", "--save-freq", "0", "--no-progress-bar", "--verbose", "1",
            "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.cli", *args], cwd=ROOT, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        preexec_fn=default_sigint,
    )  # fmt: skip
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 120
        assert proc.stdout is not None
        for line in proc.stdout:  # SB3 prints a table after each rollout (verbose=1)
            lines.append(line)
            if "total_timesteps" in line or time.monotonic() > deadline:
                break
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + rest
    assert proc.returncode == 130, text[-3000:]
    [ckpt] = list((out / "checkpoints").glob("rl_model_*_steps.zip"))
    steps = int(ckpt.stem.split("_")[2])
    assert steps >= 64 and f"interrupted at {steps} steps" in text
    assert PPO.load(ckpt).num_timesteps == steps
    assert (out / "checkpoints" / f"rl_model_vecnormalize_{steps}_steps.npz").is_file()
    assert PPO.load(out / "model.zip").num_timesteps == steps

    parser = argparse.ArgumentParser()
    cmd_train.add_arguments(parser)
    resume = parser.parse_args([*args[1:-2], "--verbose", "0", "--resume", str(ckpt),
                                "--timesteps", "64"])  # fmt: skip
    assert cmd_train.run(resume) == 0
    assert PPO.load(out / "model.zip").num_timesteps == steps + 64


@pytest.mark.parametrize("damage", ["truncated", "garbage", "not_sb3", "bad_crc"])
def test_corrupted_checkpoint_is_named_in_the_error(tmp_path: Path, damage: str) -> None:
    import zipfile

    from stable_baselines3 import PPO

    from agents.train import parse_block, train

    good = tmp_path / "good.zip"
    PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=32,
        policy_kwargs={"net_arch": [8]}).save(good)  # fmt: skip
    bad = tmp_path / "checkpoints" / "rl_model_64_steps.zip"
    bad.parent.mkdir()
    data = good.read_bytes()
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        bad.write_bytes(b"\x00" * 100)
    elif damage == "not_sb3":
        with zipfile.ZipFile(bad, "w") as zf:
            zf.writestr("hello.txt", "not a model")
    else:  # flip bytes inside the stored (uncompressed or deflated) policy member
        with zipfile.ZipFile(good) as zf:
            info = zf.getinfo("policy.pth")
        raw = bytearray(data)
        start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 40
        raw[start : start + 16] = bytes(16)
        bad.write_bytes(bytes(raw))
    cfg = parse_block(_block(), "ppo", "Pendulum-v1")
    with pytest.raises(ValueError, match=r"checkpoint .*rl_model_64_steps\.zip is corrupted"):
        train(cfg, tmp_path / "run", resume=bad, eval_freq=0, save_freq=0,
              progress_bar=False, verbose=0, log=lambda _: None)  # fmt: skip


if __name__ == "__main__":  # subprocess half of the cross-process determinism test
    if len(sys.argv) == 3 and sys.argv[1] == "--digest":
        print(rollout_digest(int(sys.argv[2]))[0])
