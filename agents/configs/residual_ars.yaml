# A residual ARS agent over the PID crossing sequence (rl_zoo3 format; sb3-contrib's
# Augmented Random Search, the `train` extra). The agent adds a bounded correction to the
# PID's valve command, env action = clip(PID + 0.2·a, −1, 1) (agents/residual.py; the env
# stays unaware), and sees two commands of the same crossing sequence: the PID's
# (observe_reference) and the feedforward valve voltage the PID lacks (observe_feedforward:
# the open-loop schedule's, reference cylinder speed ÷ no-load speed per volt); not the
# chassis state (observe_state false). The policy is linear with a bias: 6×12 + 6 weights.
# A copy to edit: swcf config residual_ars.
#   swcf train --algo ars --config residual_ars.yaml --env-id SWCF-Residual-v0 --out runs/residual_ars
# ARS scores every candidate policy on a whole episode, so the reward is the episode's
# score on the paper's metrics, paid at its end (metric_reward: MetricObjective, defaults
# 1000·success − CoM fluctuation (mm) − 5·pitch swing (deg) − 5·roll swing (deg)).
# Trained at 300 mm only: on the way from the PID to the feedforward, the 411.1 mm step is
# lost and found again (docs/training.md), which a local search cannot cross; 411.1 mm is
# evaluated, not trained. zero_policy: the agent starts as the PID, bit for bit. n_envs:
# worker processes evaluating the candidates (one per core here).
SWCF-Residual-v0:
  n_timesteps: !!float 1.5e6
  policy: LinearPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_delta: 8
  n_top: 4
  delta_std: 0.02
  learning_rate: 0.02
  n_eval_episodes: 1
  zero_policy: true
  policy_kwargs: "dict(with_bias=True)"
  env_kwargs:
    obstacle_height: 0.30
    reset_noise_scale: 0.01
    residual_scale: 0.2
    observe_reference: true
    observe_feedforward: true
    observe_state: false
    metric_reward: {}
