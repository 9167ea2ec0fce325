# SAC hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
ExergyHEV-v0:
  n_timesteps: 60000
  policy: "MlpPolicy"
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: 3.0e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 1
  ent_coef: "auto"
  policy_kwargs: "dict(net_arch=[64, 64])"
  residual_span_kw: 60
  # ours: the residual centred on a charge-sustaining SOC feedback whose band narrows
  # from 0.1 to 0.01 over the mission (docs/modelling.md §10.6)
  soc_feedback_band: [0.1, 0.01]
  env_kwargs:
    reward_weights: {cost: 1.0, soc: 5.0, terminal: 1.0}
    soc_initial: [0.5, 0.7]
