"""The smallest PPO run the loading and CLI tests train: 64 steps, observation
statistics on, an 8-unit network (rl_zoo3 hyperparameter block)."""

from pathlib import Path

TINY = {
    "n_timesteps": 64,
    "policy": "MlpPolicy",
    "normalize": "{'norm_obs': True, 'norm_reward': False}",
    "n_steps": 64,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": "dict(net_arch=[8])",
}


def train_tiny_ppo(out: Path) -> Path:
    """Train :data:`TINY` on Pendulum-v1 into run folder ``out`` (quietly); return it."""
    from agents.train import parse_block, train

    cfg = parse_block(TINY, "ppo", "Pendulum-v1")
    train(cfg, out, eval_freq=0, save_freq=0, progress_bar=False, verbose=0, log=lambda _: None)
    return out
