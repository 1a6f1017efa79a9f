"""What the ``[train]`` and ``[video]`` extras promise, run in the CI stage that installs
them (``.ci/run`` stage 2, ``make test-extras``): rl_zoo3 train + enjoy with our configs,
Gymnasium's ``RecordVideo`` and SB3's ``VecVideoRecorder`` on SWCF-v0. Not skipped when a
package is missing: the import fails the test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest

import swcf_env  # noqa: F401  (registers the envs)
from agents.train import CONFIG_DIR

pytestmark = pytest.mark.extras
ROOT = Path(__file__).resolve().parent.parent


def _zoo(module: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", module, "--algo", "ppo", "--env", "SWCF-v0",
           "--gym-packages", "swcf_env", *args]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


@pytest.mark.parametrize("name", ["ppo", "curriculum_ppo"])
def test_rl_zoo3_train_then_enjoy_with_our_config(name: str, tmp_path: Path) -> None:
    proc = _zoo("rl_zoo3.train", "-n", "2048", "--conf-file", str(CONFIG_DIR / f"{name}.yaml"),
                "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0",
                "-params", "n_envs:2", cwd=tmp_path)  # fmt: skip
    runs = list((tmp_path / "ppo").glob("SWCF-v0_*"))
    assert runs and (runs[0] / "SWCF-v0.zip").is_file()
    if name == "curriculum_ppo":  # rl_zoo3 instantiated our callback from the `callback` key
        assert "curriculum: obstacle height 0.100 m" in proc.stdout
        return
    # rl_zoo3.enjoy needs `requests` (undeclared by rl_zoo3; our [train] extra adds it)
    out = _zoo("rl_zoo3.enjoy", "-f", str(tmp_path), "-n", "600", "--no-render",
               "--deterministic", "--exp-id", "1", cwd=tmp_path)  # fmt: skip
    # one 11-s episode is 550 steps: enjoy finished at least one and reports it
    assert "Episode Reward" in out.stdout or "Atari Episode Score" in out.stdout, out.stdout


def _frames(path: Path) -> np.ndarray:
    return np.stack(list(iio.imiter(path)))


def test_gymnasium_record_video(tmp_path: Path) -> None:
    from gymnasium.wrappers import RecordVideo

    base = gym.make("SWCF-v0", render_mode="rgb_array", max_episode_steps=30)
    env = RecordVideo(base, str(tmp_path / "v"), episode_trigger=lambda _: True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        done = term or trunc
    env.close()
    videos = sorted((tmp_path / "v").glob("*.mp4"))
    assert len(videos) == 1
    frames = _frames(videos[0])
    assert len(frames) == 31  # the reset frame and one per step
    assert frames.std() > 1.0  # a picture, not a blank frame


def test_sb3_vec_video_recorder(tmp_path: Path) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv, VecVideoRecorder

    venv = DummyVecEnv([lambda: gym.make("SWCF-v0", render_mode="rgb_array")])
    venv = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0,
                            video_length=20, name_prefix="swcf")  # fmt: skip
    venv.reset()
    for _ in range(25):
        venv.step(np.zeros((1, *venv.action_space.shape), np.float32))
    venv.close()
    videos = sorted(tmp_path.glob("swcf*.mp4"))
    assert len(videos) == 1
    assert 20 <= len(_frames(videos[0])) <= 21


def test_ars_residual_trains_with_workers_and_loads_without_unpickling(tmp_path: Path) -> None:
    """``swcf train --algo ars`` (sb3-contrib, the train extra) on the residual env with
    two evaluation workers, which score each candidate on n_eval_episodes episodes (4
    candidates × 2 episodes × 50 steps an iteration): the weights move off the zero
    policy (the PID), and the run loads without unpickling with the trained parameters
    as ARS's weight vector."""
    import torch
    import yaml

    from agents.evaluate import load_model
    from agents.train import load_config, train

    doc = yaml.safe_load((CONFIG_DIR / "residual_ars.yaml").read_text())
    block = doc["SWCF-Residual-v0"]
    block.update(n_timesteps=1000, n_envs=2, n_delta=2, n_top=1, n_eval_episodes=2)
    # the metric reward is paid at the env's own 11-s end, which 50-step episodes never reach
    del block["env_kwargs"]["metric_reward"]
    block["env_kwargs"]["max_episode_steps"] = 50
    (tmp_path / "ars.yaml").write_text(yaml.safe_dump(doc))
    cfg = load_config(tmp_path / "ars.yaml", "ars", "SWCF-Residual-v0")
    result = train(cfg, tmp_path / "run", eval_freq=0, save_freq=0, progress_bar=False, verbose=0)
    assert result.num_timesteps == 1200  # 3 iterations of 400 steps (one episode: 5 of 200)
    trained = torch.nn.utils.parameters_to_vector(result.model.policy.parameters()).detach()
    assert float(trained.abs().max()) > 0.0  # moved off the zero policy
    loaded = load_model(tmp_path / "run")
    assert loaded.algo == "ars"
    torch.testing.assert_close(loaded.model.weights, trained, rtol=0, atol=0)
    obs = np.zeros(loaded.model.observation_space.shape, dtype=np.float32)
    a, _ = loaded.model.predict(obs, deterministic=True)
    b, _ = result.model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)


def test_ars_ctrl_c_to_the_process_group_saves_and_exits_130(tmp_path: Path) -> None:
    """Ctrl-C during an ARS iteration: the evaluation workers ignore SIGINT, the main
    process saves a checkpoint and model.zip, terminates the workers (no wait for their
    results) and exits 130 without a traceback."""
    import yaml
    from train_cli import interrupt_training

    block = {"n_timesteps": 10_000_000, "policy": "LinearPolicy", "n_envs": 2,
             "normalize": "{'norm_obs': True, 'norm_reward': False}", "n_delta": 4}  # fmt: skip
    conf = tmp_path / "c.yaml"
    conf.write_text(yaml.safe_dump({"Pendulum-v1": block}))
    out = tmp_path / "run"
    proc, waited = interrupt_training("ars", "Pendulum-v1", conf, out, after_s=5.0)
    stdout, stderr = proc.stdout, proc.stderr
    assert proc.returncode == 130, stdout[-2000:] + stderr[-2000:]
    assert waited < 30  # the workers were terminated, not waited for
    assert "Traceback" not in stderr, stderr[-3000:]
    assert "interrupted at" in stdout
    assert (out / "model.zip").is_file() and (out / "vecnormalize.npz").is_file()


def test_shipped_residual_ars_is_checked_loads_and_beats_its_open_loop_start() -> None:
    """agents/pretrained/ars: its manifest lists the loaded files with their SHA-256
    (hashlib, independently); it loads by name, and at 300 mm (seed 0, default reset
    noise) it crosses with a CoM fluctuation below 60 mm, where its a = 0 start (the open
    loop) gives 129.9 mm and the PID 166.7 (seeds 0–19): a loader that lost the weights
    fails this."""
    from manifest_check import assert_manifest_lists

    from agents.evaluate import evaluate_policy_episodes, load_model
    from agents.residual import evaluation_kwargs
    from agents.safe_load import MANIFEST_FILE, pretrained_dir

    folder = pretrained_dir("ars")
    assert_manifest_lists(folder, ("model.zip", "config.yaml"), MANIFEST_FILE)
    text = (folder / "README.md").read_text(encoding="utf-8")
    assert "swcf train --algo ars" in text and "--seed 0" in text and "pretrained:ars" in text
    loaded = load_model("pretrained:ars")
    assert loaded.algo == "ars" and float(loaded.model.weights.abs().max()) > 0.01
    kwargs = {**evaluation_kwargs(loaded.env_kwargs), "obstacle_height": 0.30}
    assert "reset_noise_scale" not in kwargs  # evaluated at the env's default noise
    [ep] = evaluate_policy_episodes(loaded, loaded.env_id, kwargs, episodes=1)["episodes"]
    assert ep["success"] and ep["com_fluctuation_mm"] < 60.0
