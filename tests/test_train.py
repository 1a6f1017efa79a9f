"""swcf train: config parsing/validation, SB3 training runs, resume, Ctrl-C, curriculum."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
from torch import nn

from agents import cmd_train
from agents.curriculum import ObstacleHeightCurriculum
from agents.safe_load import load_vecnormalize
from agents.train import (
    CONFIG_DIR,
    build_callback,
    load_config,
    make_env,
    parse_block,
    parse_python_expr,
    train,
)

ROOT = Path(__file__).resolve().parent.parent


TINY_PPO = {
    "n_timesteps": 256,
    "policy": "MlpPolicy",
    "n_envs": 1,
    "normalize": "{'norm_obs': True, 'norm_reward': False}",
    "n_steps": 64,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": "dict(net_arch=[16, 16])",
}


def _write_config(path: Path, env_id: str, block: dict) -> Path:
    path.write_text(yaml.safe_dump({env_id: block}))
    return path


# --------------------------------------------------------------------------- parsing
def test_parse_python_expr_whitelist() -> None:
    got = parse_python_expr(
        "dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, "
        "net_arch=dict(pi=[64, 64], vf=[128]), optimizer_class=th.optim.AdamW)"
    )
    assert got["log_std_init"] == -2
    assert got["ortho_init"] is False
    assert got["activation_fn"] is nn.ReLU
    assert got["net_arch"] == {"pi": [64, 64], "vf": [128]}
    assert got["optimizer_class"].__name__ == "AdamW"
    assert parse_python_expr("{'norm_obs': True, 'norm_reward': False}") == {
        "norm_obs": True,
        "norm_reward": False,
    }


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('echo pwned')",
        "open('/etc/passwd')",
        "nn.ReLU.__subclasses__()",
        "dict(a=(lambda: 1))",
        "os.system",
        "dict(**{'a': 1})",
        "[x for x in range(3)]",
        "1 + 1",
    ],
)
def test_parse_python_expr_rejects_code(text: str) -> None:
    with pytest.raises(ValueError):
        parse_python_expr(text)


def test_shipped_configs_validate() -> None:
    for algo, name in (("ppo", "ppo"), ("sac", "sac"), ("td3", "td3"), ("ppo", "curriculum_ppo"),
                      ("ppo", "scratch_ppo"), ("ppo", "scratch_ppo_2ms"),
                      ("sac", "scratch_sac"), ("td3", "scratch_td3")):  # fmt: skip
        cfg = load_config(CONFIG_DIR / f"{name}.yaml", algo, "SWCF-v0")
        assert cfg.n_timesteps >= 100_000
        assert cfg.normalize is True
        assert "net_arch" in cfg.policy_kwargs
    td3 = load_config(CONFIG_DIR / "td3.yaml", "td3")
    assert td3.action_noise == ("normal", 0.1)
    assert "noise_type" not in td3.algo_kwargs
    cur = load_config(CONFIG_DIR / "curriculum_ppo.yaml", "ppo")
    [(name, kwargs)] = cur.callbacks
    cb = build_callback(name, kwargs)
    assert isinstance(cb, ObstacleHeightCurriculum)
    assert cb.heights[0] == pytest.approx(0.10) and cb.heights[-1] == pytest.approx(0.45)
    [(name, kwargs)] = load_config(CONFIG_DIR / "scratch_ppo.yaml", "ppo").callbacks
    cb = build_callback(name, kwargs)
    assert cb.heights[-1] == pytest.approx(0.4111) and cb.replay_fraction > 0


def test_unknown_key_names_key_and_allowed(tmp_path: Path) -> None:
    p = _write_config(tmp_path / "c.yaml", "SWCF-v0", {**TINY_PPO, "learning_rat": 1e-3})
    with pytest.raises(ValueError, match="learning_rat") as exc:
        load_config(p, "ppo")
    assert "learning_rate" in str(exc.value) and "n_timesteps" in str(exc.value)
    # a SAC-only key is unknown to PPO
    p2 = _write_config(tmp_path / "d.yaml", "SWCF-v0", {**TINY_PPO, "buffer_size": 10})
    with pytest.raises(ValueError, match="buffer_size"):
        load_config(p2, "ppo")


def test_config_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        load_config(tmp_path / "nope.yaml", "ppo")
    p = _write_config(tmp_path / "c.yaml", "Other-v0", TINY_PPO)
    with pytest.raises(ValueError, match="SWCF-v0.*Other-v0"):
        load_config(p, "ppo", "SWCF-v0")
    with pytest.raises(ValueError, match="n_timesteps"):
        parse_block({"policy": "MlpPolicy"}, "ppo", "X")
    with pytest.raises(ValueError, match="normalize"):
        parse_block({**TINY_PPO, "normalize": "{'norm_obz': True}"}, "ppo", "X")
    with pytest.raises(ValueError, match="frame_stack"):
        parse_block({**TINY_PPO, "frame_stack": 4}, "ppo", "X")
    with pytest.raises(ValueError, match="only classes from"):
        parse_block({**TINY_PPO, "callback": "os.system"}, "ppo", "X")
    with pytest.raises(ValueError, match="unknown algo"):
        load_config(p, "a2c", "Other-v0")


def test_schedule_and_train_freq_parsing() -> None:
    cfg = parse_block(
        {"n_timesteps": "1e4", "policy": "MlpPolicy", "learning_rate": "lin_1e-3",
         "train_freq": [1, "episode"]},
        "sac",
        "X",
    )  # fmt: skip
    lr = cfg.algo_kwargs["learning_rate"]
    assert lr(1.0) == pytest.approx(1e-3) and lr(0.5) == pytest.approx(5e-4)
    assert cfg.algo_kwargs["train_freq"] == (1, "episode")
    assert cfg.n_timesteps == 10_000


def test_make_env_uses_subproc_for_several_envs() -> None:
    one = make_env("Pendulum-v1", 1, seed=0)
    two = make_env("Pendulum-v1", 2, seed=0)
    try:
        assert isinstance(one, DummyVecEnv)
        assert isinstance(two, SubprocVecEnv) and two.num_envs == 2
    finally:
        one.close()
        two.close()


# --------------------------------------------------------------------------- training
def _check_run_dir(out: Path, algo: str, seed: int) -> None:
    assert (out / "model.zip").is_file()
    assert (out / "vecnormalize.npz").is_file()
    meta = yaml.safe_load((out / "config.yaml").read_text())
    assert meta["algo"] == algo and meta["seed"] == seed
    assert meta["hyperparams"]["policy"] == "MlpPolicy"
    assert isinstance(meta["command"], list) and meta["command"]
    assert list((out / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((out / "checkpoints").glob("rl_model_vecnormalize_*_steps.npz"))
    with np.load(out / "eval" / "evaluations.npz") as d:
        assert len(d["timesteps"]) >= 1
    if importlib.util.find_spec("tensorboard") is not None:
        assert any((out / "tb").iterdir())


def test_ppo_trains_and_saves_on_swcf(tmp_path: Path) -> None:
    cfg = parse_block(
        {**TINY_PPO, "n_timesteps": 1024, "env_kwargs": {"max_episode_steps": 60}},
        "ppo",
        "SWCF-v0",
    )
    res = train(cfg, tmp_path, seed=3, eval_freq=512, save_freq=512, n_eval_episodes=1,
                progress_bar=False, verbose=0)  # fmt: skip
    assert res.num_timesteps >= 1024
    _check_run_dir(tmp_path, "ppo", 3)
    vn = load_vecnormalize(tmp_path / "vecnormalize.npz", make_env("SWCF-v0", 1, 0))
    assert vn.obs_rms.count > 1000  # statistics were learned from the rollouts
    with np.load(tmp_path / "eval" / "evaluations.npz") as d:
        assert "successes" in d.files  # SWCF reports info["is_success"]


def test_sac_trains_and_saves_on_swcf(tmp_path: Path) -> None:
    cfg = parse_block(
        {"n_timesteps": 300, "policy": "MlpPolicy", "normalize": True, "learning_starts": 100,
         "batch_size": 32, "buffer_size": 5000, "policy_kwargs": "dict(net_arch=[16, 16])",
         "env_kwargs": {"max_episode_steps": 50}},
        "sac",
        "SWCF-v0",
    )  # fmt: skip
    res = train(cfg, tmp_path, seed=1, eval_freq=150, save_freq=150, n_eval_episodes=1,
                progress_bar=False, verbose=0)  # fmt: skip
    assert res.num_timesteps == 300
    _check_run_dir(tmp_path, "sac", 1)


def test_sac_resume_on_swcf_keeps_replay_buffer(tmp_path: Path) -> None:
    cfg = parse_block(
        {"n_timesteps": 200, "policy": "MlpPolicy", "normalize": True, "learning_starts": 50,
         "batch_size": 32, "buffer_size": 5000, "policy_kwargs": "dict(net_arch=[16])",
         "env_kwargs": {"max_episode_steps": 40}},
        "sac",
        "SWCF-v0",
    )  # fmt: skip
    quiet = {"progress_bar": False, "verbose": 0, "log": lambda _: None, "eval_freq": 0}
    train(cfg, tmp_path, save_freq=200, save_replay_buffer=True, **quiet)
    ckpt = tmp_path / "checkpoints" / "rl_model_200_steps.zip"
    assert (tmp_path / "checkpoints" / "rl_model_replay_buffer_200_steps.pkl").is_file()
    cfg.n_timesteps = 100
    # the replay buffer is a pickle: without trust it is not loaded
    res = train(cfg, tmp_path / "untrusted", resume=ckpt, save_freq=0, **quiet)
    assert res.model.replay_buffer.size() == 100
    res = train(cfg, tmp_path, resume=ckpt, save_freq=0, trust=True, **quiet)
    assert res.num_timesteps == 300
    # SB3's CheckpointCallback runs before the 200th transition is stored: 199 loaded + 100 new
    assert res.model.replay_buffer.size() == 199 + 100


def test_cli_train_then_resume_continues_step_count(tmp_path: Path) -> None:
    conf = _write_config(tmp_path / "pend.yaml", "Pendulum-v1", TINY_PPO)
    out = tmp_path / "run"
    parser = argparse.ArgumentParser()
    cmd_train.add_arguments(parser)
    base = ["--algo", "ppo", "--config", str(conf), "--env-id", "Pendulum-v1",
            "--eval-freq", "128", "--eval-episodes", "1", "--save-freq", "128",
            "--no-progress-bar", "--verbose", "0"]  # fmt: skip
    assert cmd_train.run(parser.parse_args([*base, "--out", str(out), "--seed", "5"])) == 0
    first = PPO.load(out / "model.zip")
    assert first.num_timesteps == 256
    ckpt = out / "checkpoints" / "rl_model_256_steps.zip"
    assert ckpt.is_file()
    # resume without --out: continues in the run folder the checkpoint belongs to
    args = parser.parse_args([*base, "--resume", str(ckpt), "--timesteps", "128"])
    assert cmd_train.run(args) == 0
    resumed = PPO.load(out / "model.zip")
    assert resumed.num_timesteps == 256 + 128 > first.num_timesteps
    meta = yaml.safe_load((out / "config.yaml").read_text())
    assert meta["resumed_from"] == str(ckpt)
    with np.load(out / "eval" / "evaluations.npz") as d:
        ts = list(d["timesteps"])
    assert ts == sorted(ts) and ts[-1] == 384 and 128 in ts  # earlier curve kept


def test_cli_train_config_error_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    parser = argparse.ArgumentParser()
    cmd_train.add_arguments(parser)
    args = parser.parse_args(["--algo", "ppo", "--config", str(tmp_path / "missing.yaml")])
    assert cmd_train.run(args) == 2
    assert "missing.yaml" in capsys.readouterr().err


class _InterruptAt(BaseCallback):
    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_keyboard_interrupt_saves_final_checkpoint(tmp_path: Path) -> None:
    cfg = parse_block({**TINY_PPO, "n_timesteps": 10_000}, "ppo", "Pendulum-v1")
    res = train(cfg, tmp_path, eval_freq=0, save_freq=0, progress_bar=False, verbose=0,
                extra_callbacks=[_InterruptAt(100)], log=lambda _: None)  # fmt: skip
    assert res.interrupted
    assert res.num_timesteps == 100
    assert (tmp_path / "checkpoints" / "rl_model_100_steps.zip").is_file()
    assert (tmp_path / "checkpoints" / "rl_model_vecnormalize_100_steps.npz").is_file()
    assert PPO.load(tmp_path / "model.zip").num_timesteps == 100


# --------------------------------------------------------------------------- curriculum
class _StepHeightEnv(gym.Env):
    """Five-step episodes that succeed iff the obstacle is lower than 0.25 m."""

    observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, with_setter: bool = True) -> None:
        self.obstacle_height = 0.30
        self.pending: float | None = None
        self.t = 0
        if with_setter:
            self.set_obstacle_height = self._set

    def _set(self, height_m: float) -> None:
        self.pending = height_m

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.pending is not None:
            self.obstacle_height, self.pending = self.pending, None
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        done = self.t >= 5
        info = {"is_success": bool(done and self.obstacle_height < 0.25)}
        return np.zeros(2, np.float32), 0.0, False, done, info


def test_curriculum_raises_height_with_success_and_stops() -> None:
    env = DummyVecEnv([_StepHeightEnv, _StepHeightEnv])
    cb = ObstacleHeightCurriculum([0.10, 0.20, 0.30, 0.40], success_threshold=0.8, window=4,
                                  verbose=0)  # fmt: skip
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(640, callback=cb)
    # 0.10 and 0.20 always succeed → promoted twice; 0.30 never → stays.
    assert [h for _, h in cb.history] == [0.10, 0.20, 0.30]
    assert cb.level == 2 and cb.height == pytest.approx(0.30)
    assert env.get_attr("obstacle_height") == [0.30, 0.30]
    assert cb.success_rate == 0.0  # the in-flight 0.20 m episodes were not counted at 0.30 m


class _LoggingStepHeightEnv(_StepHeightEnv):
    """:class:`_StepHeightEnv` that records the height of every episode it begins."""

    def __init__(self) -> None:
        super().__init__()
        self.begun: list[float] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        out = super().reset(seed=seed, options=options)
        self.begun.append(self.obstacle_height)
        return out


def test_curriculum_replays_earlier_levels_and_counts_only_the_current_one() -> None:
    env = DummyVecEnv([_LoggingStepHeightEnv, _LoggingStepHeightEnv])
    cb = ObstacleHeightCurriculum([0.10, 0.20, 0.30], success_threshold=0.8, window=4,
                                  replay_fraction=0.5, replay_from=0.15, verbose=0)  # fmt: skip
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(1280, callback=cb)
    assert [h for _, h in cb.history] == [0.10, 0.20, 0.30]
    # (each env begins its first episode at its own 0.30 m, before training)
    at_top = [h for e in env.envs for h in e.begun[e.begun.index(0.30, 1) :]]
    # at the top level about half the episodes replay 0.20 m (≥ replay_from), none 0.10 m
    assert 0.10 not in at_top
    share = at_top.count(0.20) / len(at_top)
    assert 0.3 < share < 0.7, share
    # 0.20 m always succeeds and 0.30 m never: had a replayed episode counted, the rate would be > 0
    assert cb.success_rate == 0.0 and cb.episodes_at_level >= 40
    with pytest.raises(ValueError, match="replay_fraction"):
        ObstacleHeightCurriculum([0.1, 0.2], replay_fraction=1.5)


def test_curriculum_validation_and_fallback() -> None:
    with pytest.raises(ValueError, match="increasing"):
        ObstacleHeightCurriculum([0.3, 0.2])
    with pytest.raises(ValueError, match="success_threshold"):
        ObstacleHeightCurriculum([0.1], success_threshold=0)
    env = DummyVecEnv([lambda: _StepHeightEnv(with_setter=False)])
    cb = ObstacleHeightCurriculum([0.15, 0.2], verbose=0)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1)
    with pytest.warns(RuntimeWarning, match="set_obstacle_height"):
        model.learn(16, callback=cb)
    assert env.get_attr("obstacle_height") == [0.15]


def test_curriculum_reaches_swcf_envs() -> None:
    """The real env: set_obstacle_height if it has it, else the attribute fallback."""
    import warnings

    env = make_env("SWCF-v0", 1, 0, {"max_episode_steps": 5})
    cb = ObstacleHeightCurriculum([0.12, 0.2], verbose=0)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1,
                policy_kwargs={"net_arch": [8]})  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model.learn(16, callback=cb)
    assert env.get_attr("obstacle_height") == [pytest.approx(0.12)]
    env.close()


@pytest.mark.parametrize(("name", "n_envs"), [("ppo", 1), ("curriculum_ppo", 2)])
def test_swcf_train_accepts_shipped_config(
    name: str, n_envs: int, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """The rl_zoo3 YAML as shipped, shortened on the command line (2 envs: SubprocVecEnv)."""
    parser = argparse.ArgumentParser()
    cmd_train.add_arguments(parser)
    args = parser.parse_args(["--algo", "ppo", "--config", str(CONFIG_DIR / f"{name}.yaml"),
                              "--timesteps", "256", "--n-envs", str(n_envs),
                              "--max-episode-steps", "40", "--eval-freq", "0", "--save-freq",
                              "0", "--out", str(tmp_path), "--no-progress-bar",
                              "--verbose", "0"])  # fmt: skip
    assert cmd_train.run(args) == 0
    meta = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert meta["hyperparams"]["n_envs"] == n_envs
    assert meta["hyperparams"]["env_kwargs"]["max_episode_steps"] == 40
    assert PPO.load(tmp_path / "model.zip").num_timesteps == 512 * n_envs  # one rollout
    if name == "curriculum_ppo":
        assert "curriculum: obstacle height 0.100 m" in capsys.readouterr().out
