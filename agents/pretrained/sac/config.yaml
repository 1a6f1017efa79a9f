algo: sac
env_id: SWCF-v0
seed: 0
command:
- swcf
- train
- --algo
- sac
- --config
- agents/configs/scratch_sac.yaml
- --env-id
- SWCF-v0
- --eval-episodes
- '4'
- --eval-freq
- '50000'
- --no-progress-bar
- --out
- runs/scratch_sac
- --save-freq
- '25000'
- --seed
- '0'
- --timesteps
- '200000'
- --vec-env
- subproc
- --verbose
- '1'
config_file: agents/configs/scratch_sac.yaml
resumed_from: null
tensorboard: false
versions:
  python: 3.11.7
  stable_baselines3: 2.9.2
  gymnasium: 1.4.0
  torch: 2.13.0+cpu
  numpy: 2.4.6
  swcf_env: 0.1.0
hyperparams:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 1
  normalize: '{''norm_obs'': True, ''norm_reward'': False}'
  learning_rate: 0.0003
  buffer_size: 500000
  batch_size: 256
  learning_starts: 10000
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  use_sde: false
  policy_kwargs: dict(net_arch=[256, 256])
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
      - 0.35
      - 0.38
      - 0.4111
      success_threshold: 0.6
      window: 30
      replay_fraction: 0.4
      replay_from: 0.3
