# TD3 from scratch at the 2 ms physics option, 0.10 -> 0.411 m (rl_zoo3 format; issue #18 item 3).
# A copy to edit: swcf config NAME --out NAME.yaml (this file ships in the package).
#   swcf train --algo td3 --config scratch_td3.yaml --seed 0 --out runs/scratch_td3 \
#     --eval-freq 50000 --eval-episodes 4
# td3.yaml with scratch_ppo_2ms.yaml's curriculum and physics (td3.yaml trains at 300 mm
# from the start). env_kwargs.obstacle_height is the evaluation env's height.
SWCF-v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 500000
  batch_size: 256
  learning_starts: 10000
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[400, 300])"
  env_kwargs:
    obstacle_height: 0.30
    physics_timestep: 0.002
  callback:
    - agents.curriculum.ObstacleHeightCurriculum:
        heights: [0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.38, 0.4111]
        success_threshold: 0.6
        window: 30
        replay_fraction: 0.4
        replay_from: 0.30
