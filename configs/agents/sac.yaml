# SAC hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
# One episode is one mission of 1,800 steps. Training-only: the initial SOC drawn in
# [0.5, 0.7]; evaluation always starts from the environment's SOC_0.
# action_map: the same as PPO's (configs/agents/ppo.yaml, docs/modelling.md §10.6).
ExergyHEV-v0:
  n_timesteps: 40000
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
  action_map:
    kind: equivalence
    gain: 1.2
    soc_feedback_band: [0.1, 0.01]
    soc_reference_kinetic_share: 0.4
  env_kwargs:
    soc_initial: [0.5, 0.7]
