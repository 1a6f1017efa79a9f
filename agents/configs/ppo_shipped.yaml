# The config of the PPO agent shipped until issue #18 (earlier physics; removed, see CHANGELOG): PPO with an obstacle-height curriculum
# A copy to edit: swcf config NAME --out NAME.yaml (this file ships in the package).
# 0.10 -> 0.30 m on SWCF-v0, 2 ms physics (the implicit hydraulic coupling is stable
# there; see docs/scaling.md), one env (on a 2-core machine subprocess envs are slower).
#   swcf train --algo ppo --config ppo_shipped.yaml --seed 0 --out runs/ppo_shipped
SWCF-v0:
  n_timesteps: !!float 1.5e6
  policy: MlpPolicy
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 2048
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
    physics_timestep: 0.002
  callback:
    - agents.curriculum.ObstacleHeightCurriculum:
        heights: [0.10, 0.15, 0.20, 0.25, 0.30]
        success_threshold: 0.6
        window: 30
