# A residual ARS agent over the PID crossing sequence that starts from the open loop
# (rl_zoo3 format; sb3-contrib's ARS, the `train` extra). The shipped agent
# (agents/pretrained/ars/) was trained with this file.
# env action = clip(PID + 0.2·clip(p + a, −1, 1), −1, 1) with the prior
# p = clip(5·(feedforward − PID), −1, 1) (agents/residual.py, prior_gain): at a = 0 the env
# gets the feedforward (the open-loop policy's command) wherever it lies within ±2 V of the
# PID's; at 300 mm that is everywhere: a = 0 is the open-loop baseline's episode. The
# agent sees the two commands (PID's and feedforward's), not the chassis state; linear
# policy with a bias, 6×12 + 6 weights, zero at the start (zero_policy).
#   swcf config residual_ars_prior > residual_ars_prior.yaml
#   swcf train --algo ars --config residual_ars_prior.yaml --env-id SWCF-Residual-v0 \
#     --seed 0 --out runs/residual_ars_prior --eval-freq 70400 --eval-episodes 2
# Every candidate is scored on two noise-free episodes, one at 300 mm and one at 411.1 mm
# (obstacle_heights: each worker's env takes the next height at each episode, and
# n_eval_episodes 2 gives every candidate one of each), by the episodes' mean metric
# score, paid at each episode's end (metric_reward: 1000·success − CoM fluctuation (mm) −
# 5·pitch swing (deg) − 5·roll swing (deg)). An agent scored at 300 mm only crossed
# 411.1 mm on 3 of 20 seeds (docs/training.md). No observation normalisation: the commands
# are in [−1, 1] already, and early running statistics of a command that is constant for
# a while blow its entries up to the clip. Small steps (noise and learning rate 0.002):
# the open loop corrects nothing, and a weight noise of 0.005 already loses 411.1 mm on
# some seeds. n_envs: worker processes evaluating the candidates (one per core here).
SWCF-Residual-v0:
  n_timesteps: !!float 1.5e6
  policy: LinearPolicy
  n_envs: 2
  normalize: false
  n_delta: 4
  n_top: 2
  delta_std: 0.002
  learning_rate: 0.002
  n_eval_episodes: 2
  zero_policy: true
  policy_kwargs: "dict(with_bias=True)"
  env_kwargs:
    obstacle_height: 0.30
    obstacle_heights: [0.30, 0.4111]
    reset_noise_scale: 0.0
    residual_scale: 0.2
    prior_gain: 5.0
    observe_reference: true
    observe_feedforward: true
    observe_state: false
    metric_reward: {}
