# PPO from scratch on the step crossing, 0.20 -> 0.411 m (rl_zoo3 format; issue #18 item 1).
# A copy to edit: swcf config NAME --out NAME.yaml (this file ships in the package).
#   swcf train --algo ppo --config scratch_ppo.yaml --seed 0 --out runs/scratch_ppo \
#     --eval-freq 100000 --eval-episodes 6
# The env's own observation and reward (SWCF-v0 defaults, default reset noise). gSDE
# (use_sde) explores with a state-dependent perturbation held for sde_sample_freq steps:
# the hydraulic servo low-passes white per-step noise, so a leg moves only on a
# perturbation that persists. The curriculum starts at 0.20 m (which the wheels climb
# with the legs held), promotes at 60 % rolling success over 40 episodes, and from
# 0.35 m on replays 0.30 m and above on 40 % of the episodes, so the top level
# (the paper's 411.1 mm maximum) does not unlearn the lower steps.
# env_kwargs.obstacle_height is the evaluation env's height.
SWCF-v0:
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-2.5, ortho_init=False, activation_fn=nn.Tanh, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_kwargs:
    obstacle_height: 0.30
  callback:
    - agents.curriculum.ObstacleHeightCurriculum:
        heights: [0.20, 0.25, 0.30, 0.35, 0.38, 0.4111]
        success_threshold: 0.6
        window: 40
        replay_fraction: 0.4
        replay_from: 0.30
