# A residual ARS agent over the PID crossing sequence that starts from a fixed blend of the
# PID and the feedforward (rl_zoo3 format; sb3-contrib's ARS, the `train` extra).
# env action = clip(PID + 0.2·clip(p + a, −1, 1), −1, 1) with the prior
# p = clip(5·(feedforward − PID), −1, 1) (agents/residual.py, prior_gain): a = 0 is the
# feedforward wherever it lies within ±2 V of the PID's command, which crosses both steps
# (python -m benchmarks.feedforward_blend). The agent sees the two commands (PID's and
# feedforward's), not the chassis state; linear policy with a bias, 6×12 + 6 weights.
# A copy to edit: swcf config residual_ars_prior.
#   swcf train --algo ars --config residual_ars_prior.yaml --env-id SWCF-Residual-v0 \
#     --out runs/residual_ars_prior --eval-freq 70400 --eval-episodes 2
# Both steps are trained: the resets alternate 300 and 411.1 mm, and every candidate is
# scored on the same two episodes (one at each height, no reset noise, so the candidates'
# scores differ by their weights alone) by the episode's metric score, paid at its end
# (metric_reward: 1000·success − CoM fluctuation (mm) − 5·pitch swing (deg) − 5·roll
# swing (deg)). zero_policy: the agent starts as the blend, bit for bit. No observation
# normalisation: the commands are in [−1, 1] already, and early running statistics of a
# command that is constant for a while blow its entries up to the clip, which throws the
# candidates off the blend (the k = 10 blend already tips over). Small steps (noise and
# learning rate 0.002): a weight noise of 0.005 already loses 411.1 mm on some seeds, as
# the blend is open loop wherever it lies within ±2 V of the PID. n_envs: worker
# processes evaluating the candidates (one per core here).
SWCF-Residual-v0:
  n_timesteps: !!float 7e5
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
