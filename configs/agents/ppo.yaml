# PPO hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
# Short runs on 2 shared CPU cores; one episode is one mission of 1,800 steps.
ExergyHEV-v0:
  n_timesteps: 200000
  policy: "MlpPolicy"
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
  use_sde: false
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
  env_kwargs:
    reward_weights: {cost: 1.0, soc: 0.0, terminal: 1.0}
