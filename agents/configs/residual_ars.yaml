# A residual ARS agent over the PID crossing sequence (rl_zoo3 format; sb3-contrib's
# Augmented Random Search, the `train` extra). The policy is linear in the normalised
# observation and adds a bounded correction to the PID's valve command,
# env action = clip(PID + 0.2·a, −1, 1) (agents/residual.py; the env stays unaware).
# A copy to edit: swcf config residual_ars.
#   swcf train --algo ars --config residual_ars.yaml --env-id SWCF-Residual-v0 --out runs/residual_ars
# ARS scores every candidate policy on whole episodes, so the reward is the episode's
# score on the paper's metrics, paid at its end (metric_reward: MetricObjective, defaults
# 1000·success − CoM fluctuation (mm) − 5·pitch swing (deg) − 5·roll swing (deg); the
# bonus is larger than any metric gain, so that not climbing the step never pays).
# obstacle_heights: the resets alternate 300 and 411.1 mm, and n_eval_episodes 2 gives
# every candidate one episode of each. zero_policy: the agent starts as the PID, bit for
# bit. n_envs: worker processes evaluating the candidates (one per core here).
# observe_profile false: the agent sees the chassis state, the PID's command and the
# sequence's feedforward command (observe_feedforward: the open-loop schedule's valve
# voltage), not the 101 terrain heights: 60 inputs, a 6×60 linear map.
SWCF-Residual-v0:
  n_timesteps: !!float 1.5e6
  policy: LinearPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_delta: 8
  n_top: 4
  delta_std: 0.01
  learning_rate: 0.005
  n_eval_episodes: 2
  zero_policy: true
  env_kwargs:
    obstacle_height: 0.30
    reset_noise_scale: 0.01
    residual_scale: 0.2
    observe_reference: true
    observe_profile: false
    observe_feedforward: true
    obstacle_heights: [0.30, 0.4111]
    metric_reward: {}
