# A residual PPO agent over the PID crossing sequence (rl_zoo3 format): the policy adds a
# bounded correction to the PID's valve command, env action = clip(PID + 0.2·a, −1, 1)
# (agents/residual.py; the env stays unaware). A copy to edit: swcf config residual_ppo.
#   swcf train --algo ppo --config residual_ppo.yaml --env-id SWCF-Residual-v0 --out runs/residual
#   python -m rl_zoo3.train --algo ppo --env SWCF-Residual-v0 --gym-packages agents.residual --conf-file residual_ppo.yaml
# The PID runs in valve mode at 100 Hz (frame_skip 10 of 1 ms): an 11-s episode is 1100
# steps; one rollout (n_steps) is about two episodes. Residual settings: the agent starts
# as the PID — SB3's orthogonal init (ortho_init, default on) gives the action net a gain
# of 0.01, so the mean correction starts near 0, and log_std_init -2 (σ 0.14: ±0.03 of
# the command range after the 0.2 scale) keeps exploration near the PID's episode — a
# small learning rate, and a smaller clip range than from scratch.
SWCF-Residual-v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 2048
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-2.0, activation_fn=nn.Tanh, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_kwargs:
    obstacle_height: 0.30
    reset_noise_scale: 0.01
    residual_scale: 0.2
    observe_reference: true
