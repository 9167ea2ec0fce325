# PPO hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
# Short runs on 2 shared CPU cores; one episode is one mission of 1,800 steps.
# Training-only shaping: a quadratic SOC term (weight 5) and initial SOC drawn in
# [0.5, 0.7]; evaluation always uses the environment's defaults (cost + terminal term).
# log_std_init 0 (std 1): with a narrower start the commands above P_req are all clipped
# to the same point once SOC reaches SOC_max, and PPO sees no gradient (tried: -1, -1.5).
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
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=0.0)"
  env_kwargs:
    reward_weights: {cost: 1.0, soc: 5.0, terminal: 1.0}
    soc_initial: [0.5, 0.7]
