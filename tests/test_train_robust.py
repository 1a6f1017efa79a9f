"""Training survives what kills runs: a NaN action from the policy (caught in the main
process, checkpoint saved, the step named) and Ctrl-C to the whole process group
(checkpoint saved, exit 130, no BrokenPipeError from the SubprocVecEnv workers)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from train_cli import interrupt_training

from agents.train import parse_block, train

TINY = {
    "n_timesteps": 100_000,
    "policy": "MlpPolicy",
    "n_envs": 2,
    "normalize": "{'norm_obs': True, 'norm_reward': True}",
    "n_steps": 32,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": "dict(net_arch=[8])",
}


class _PoisonAt(BaseCallback):
    """Sets every policy weight to NaN at step ``at``: the next action is NaN."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            with torch.no_grad():
                for p in self.model.policy.parameters():
                    p.fill_(math.nan)
        return True


TINY_TD3 = {
    "n_timesteps": 100_000,
    "policy": "MlpPolicy",
    "n_envs": 2,
    "normalize": True,
    "learning_starts": 50,
    "batch_size": 16,
    "buffer_size": 1000,
    "policy_kwargs": "dict(net_arch=[8])",
}


@pytest.mark.parametrize(
    ("algo", "block"), [("ppo", TINY), ("td3", TINY_TD3)], ids=["ppo-dist", "td3-vecchecknan"]
)
def test_nan_action_stops_training_with_a_checkpoint(
    algo: str, block: dict, tmp_path: Path
) -> None:
    """PPO: torch's distribution check sees the NaN; TD3's actor has none, so the NaN
    action reaches VecCheckNan. 2 envs: SubprocVecEnv + VecNormalize, whose close()
    hung when a worker died."""
    cfg = parse_block(block, algo, "Pendulum-v1")
    t0 = time.perf_counter()
    res = train(cfg, tmp_path, eval_freq=0, save_freq=0, progress_bar=False, verbose=0,
                extra_callbacks=[_PoisonAt(100)], log=lambda _: None)  # fmt: skip
    assert time.perf_counter() - t0 < 120  # close() did not hang
    assert res.non_finite is not None and "nan" in res.non_finite.lower()
    assert f"step {res.num_timesteps}" in res.non_finite
    assert 100 <= res.num_timesteps <= 104
    ckpt = tmp_path / "checkpoints" / f"rl_model_{res.num_timesteps}_steps.zip"
    assert ckpt.is_file() and str(ckpt) in res.non_finite
    assert tmp_path / "checkpoints" / f"rl_model_vecnormalize_{res.num_timesteps}_steps.npz"


def test_ctrl_c_to_the_process_group_saves_and_exits_130(tmp_path: Path) -> None:
    conf = tmp_path / "c.yaml"
    conf.write_text(yaml.safe_dump({"Pendulum-v1": TINY}))
    out = tmp_path / "run"
    proc, _ = interrupt_training("ppo", "Pendulum-v1", conf, out, after_s=3.0)
    stdout, stderr = proc.stdout, proc.stderr
    assert proc.returncode == 130, stdout[-2000:] + stderr[-2000:]
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr[-3000:]
    assert "interrupted at" in stdout
    assert list((out / "checkpoints").glob("rl_model_*_steps.zip"))
    assert (out / "model.zip").is_file() and (out / "vecnormalize.npz").is_file()


def test_close_after_an_interrupted_step_wait_does_not_hang() -> None:
    """Ctrl-C inside ``SubprocVecEnv.step_wait`` can leave one worker's reply read and the
    other's not; SB3's ``close`` then waits for a reply that never comes.  ``close_vec_env``
    reads only the replies that arrive and closes the workers (here within 30 s)."""
    import threading

    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from agents.train import close_vec_env

    env = make_vec_env("Pendulum-v1", n_envs=2, vec_env_cls=SubprocVecEnv)
    env.reset()
    env.step_async(np.zeros((2, 1), dtype=np.float32))
    env.remotes[0].recv()  # the interrupt came after the first worker's reply
    done = threading.Event()

    def close() -> None:
        close_vec_env(env)
        done.set()

    threading.Thread(target=close, daemon=True).start()
    assert done.wait(30.0), "close_vec_env hung"
    assert env.closed


def test_close_after_a_worker_died_in_step_wait_does_not_raise() -> None:
    """A worker that died while a step was pending: its pipe ends (EOF), and SB3's close
    could not send it ``close``.  ``close_vec_env`` terminates the workers instead."""
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    from agents.train import close_vec_env

    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, vec_env_cls=SubprocVecEnv))
    env.reset()
    inner = env.venv
    inner.remotes[1].send(("step", np.zeros(1, dtype=np.float32)))
    inner.processes[0].kill()  # worker 0 died before it got (or answered) its step
    inner.processes[0].join(10.0)
    inner.waiting = True  # as step_async leaves it
    close_vec_env(env, poll_s=5.0)
    assert inner.closed
    assert not any(p.is_alive() for p in inner.processes)
