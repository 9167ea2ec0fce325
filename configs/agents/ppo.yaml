# PPO hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
# Short runs on 2 shared CPU cores; one episode is one mission of 1,800 steps.
# Training-only shaping: a quadratic SOC term (weight 5) and initial SOC drawn in
# [0.5, 0.7]; evaluation always uses the environment's defaults (cost + terminal term).
# residual_span_kw (ours, not rl-zoo3's): the agent commands P_gen = P_req + r * 60 kW,
# r in [-1, 1], centred on power following. With the environment's absolute action
# (P_gen over [0, 237 kW]) PPO charged to SOC_max, where every command above P_req is
# clipped to the same point, and learned nothing in 150k steps (gap +12 % on
# munson-slope with log_std_init -1.5 and 0).
ExergyHEV-v0:
  n_timesteps: 150000
  policy: "MlpPolicy"
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 1.0e-3
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"
  residual_span_kw: 60
  # ours: the residual centred on a charge-sustaining SOC feedback whose band narrows
  # from 0.1 to 0.01 over the mission (docs/modelling.md §10.6)
  soc_feedback_band: [0.1, 0.01]
  env_kwargs:
    reward_weights: {cost: 1.0, soc: 5.0, terminal: 1.0}
    soc_initial: [0.5, 0.7]
