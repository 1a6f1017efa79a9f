algo: ppo
env_id: SWCF-v0
seed: 0
command:
- swcf
- train
- --algo
- ppo
- --config
- configs/ppo_shipped.yaml
- --env-id
- SWCF-v0
- --eval-episodes
- '3'
- --eval-freq
- '50000'
- --out
- /work/ppo_run
- --save-freq
- '100000'
- --seed
- '0'
- --verbose
- '1'
config_file: configs/ppo_shipped.yaml
resumed_from: null
tensorboard: true
versions:
  python: 3.11.7
  stable_baselines3: 2.9.2
  gymnasium: 1.4.0
  torch: 2.13.0+cpu
  numpy: 2.4.6
  swcf_env: 0.1.0
hyperparams:
  n_timesteps: 1500000.0
  policy: MlpPolicy
  n_envs: 1
  normalize: '{''norm_obs'': True, ''norm_reward'': True}'
  n_steps: 2048
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: dict(log_std_init=-1.0, ortho_init=False, activation_fn=nn.Tanh,
    net_arch=dict(pi=[256, 256], vf=[256, 256]))
  env_kwargs:
    obstacle_height: 0.3
    physics_timestep: 0.002
  callback:
  - agents.curriculum.ObstacleHeightCurriculum:
      heights:
      - 0.1
      - 0.15
      - 0.2
      - 0.25
      - 0.3
      success_threshold: 0.6
      window: 30
