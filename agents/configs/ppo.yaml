# PPO on the SWC&F step-crossing task, in rl_zoo3's hyperparameter format.
# A copy to edit: swcf config NAME --out NAME.yaml (this file ships in the package).
#   swcf train --algo ppo --config ppo.yaml
#   python -m rl_zoo3.train --algo ppo --env SWCF-v0 --gym-packages swcf_env --conf-file ppo.yaml
# Episodes: 11 s at 50 Hz = 550 steps; one rollout = n_envs * n_steps = 4096 steps.
SWCF-v0:
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=False, activation_fn=nn.Tanh, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_kwargs:
    obstacle_height: 0.30

SWCF-Forest-v1:
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=False, activation_fn=nn.Tanh, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
