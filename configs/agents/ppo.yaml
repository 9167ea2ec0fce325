# PPO hyperparameters for ExergyHEV-v0 (rl-zoo3 format: keyed by environment id).
# One episode is one mission of 1,800 steps. Training-only: the initial SOC drawn in
# [0.5, 0.7]; evaluation always starts from the environment's SOC_0.
#
# action_map (ours, not rl-zoo3's; agents/policies/action_maps.py, docs/modelling.md §10.6):
# the agent sets the ECMS equivalence factor s = s0 * gain^(r + c), r in [-1, 1] its action
# and c a SOC feedback (band narrowing from 0.1 to 0.01, reference lowered by 0.4 of the
# kinetic energy's charge; beyond the band no command moves SOC further off); s0 is the
# objective's factor of configs/agents/aecms.yaml. gain and kinetic share set with r = 0
# on munson-slope and random-1..8 (quick grid), gains 1.1-1.2 x shares 0.2-0.4: the least
# mean gap over the three objectives among the settings whose |SOC_f - SOC_0| stays within
# 0.01 (half the 0.02 band) everywhere: gain 1.2, share 0.4 (fuel +0.06 %, exergy
# destruction +0.70 %, heat exergy +0.39 %; at most 0.009 off SOC_0).
# Earlier actions: the absolute command (P_gen over [0, 237 kW]) charged to SOC_max and
# learned nothing in 150k steps (+12 % on munson-slope); a residual on power following
# (kind: residual, 60-80 kW spans) stayed at the power follower's cost on heat exergy
# (+3.7 to +4.9 %), whose optimum alternates between idle and 30-90 kW.
# learning_rate 1e-4 and log_std_init -2: with 3e-4 and -0.5 the gap drifted up from
# its start as training went on (0.37 % to 0.66 % over 100k steps on heat exergy).
ExergyHEV-v0:
  n_timesteps: 100000
  policy: "MlpPolicy"
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 2048
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
  action_map:
    kind: equivalence
    gain: 1.2
    soc_feedback_band: [0.1, 0.01]
    soc_reference_kinetic_share: 0.4
  env_kwargs:
    soc_initial: [0.5, 0.7]
