"""The smallest PPO run the loading and CLI tests train: 64 steps, observation
statistics on, an 8-unit network (rl_zoo3 hyperparameter block)."""

TINY = {
    "n_timesteps": 64,
    "policy": "MlpPolicy",
    "normalize": "{'norm_obs': True, 'norm_reward': False}",
    "n_steps": 64,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": "dict(net_arch=[8])",
}
