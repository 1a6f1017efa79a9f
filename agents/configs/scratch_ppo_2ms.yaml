# PPO from scratch at the 2 ms physics option, 0.10 -> 0.411 m (rl_zoo3 format; issue #18 item 1).
# A copy to edit: swcf config NAME --out NAME.yaml (this file ships in the package).
#   swcf train --algo ppo --config scratch_ppo_2ms.yaml --seed 0 --out runs/scratch_ppo_2ms \
#     --eval-freq 100000 --eval-episodes 4
# The env's own observation and reward (SWCF-v0 defaults, default reset noise) at
# physics_timestep 0.002 (the offered 2 ms option, fewer substeps per control step).
# One env in the training process: on a 2-core machine SB3's subprocess envs run slower
# than one env in process (pipes and context switches), so two runs (two seeds, or this
# and scratch_ppo.yaml) use the two cores better than one run with two workers. The curriculum starts at 0.10 m (crossed with the legs held), promotes at
# 60 % rolling success over 30 episodes, and from 0.35 m on replays 0.30 m and above on
# 40 % of the episodes, so the top level (the paper's 411.1 mm maximum) does not unlearn
# the lower steps. env_kwargs.obstacle_height is the evaluation env's height.
SWCF-v0:
  n_timesteps: !!float 4e6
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
        heights: [0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.38, 0.4111]
        success_threshold: 0.6
        window: 30
        replay_fraction: 0.4
        replay_from: 0.30
