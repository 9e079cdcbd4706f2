# PPO hyperparameters keyed by env id, read by `steer-env train` (agents/config.py) and, as they
# are, by rl-zoo3 (`python -m rl_zoo3.train --conf-file agents/hyperparams/ppo.yml`; README).
# Each env block starts from the "default" block by a YAML merge key (`<<: *default`), so both
# readers see the same complete block; ids without a block get "default". Keys: n_envs, policy,
# n_timesteps, normalize (VecNormalize's keywords: norm_obs, norm_reward; true = both, false =
# none), callback (only agents.curriculum.GateCurriculum, the gate curriculum: gates widened by
# gate_widen_m [m] at the start and narrowed by step_m [m] whenever the last 100 training
# episodes reach success_threshold), policy_kwargs, and any keyword of stable_baselines3.PPO.
# Unknown keys are an error in steer-env train. The v1 blocks are the shipped agents' settings
# (results/agents/README.md).
default: &default
  n_envs: 16
  policy: MlpPolicy
  n_timesteps: 1000000
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: {net_arch: [128, 128]}
steer_env/Overtaking-v1:
  <<: *default
  n_timesteps: 200000
  normalize: {norm_obs: false, norm_reward: true}  # v1 observations are O(1) already
  policy_kwargs: {net_arch: [64, 64]}
steer_env/ISO3888-1-v1: &iso_v1
  <<: *default
  n_timesteps: 1000000
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  callback:
    - agents.curriculum.GateCurriculum: {gate_widen_m: 1.0, success_threshold: 0.8, step_m: 0.1}
steer_env/ISO3888-2-v1:
  <<: *iso_v1
# v2 (issue 22): the v1 settings on the v2 reward (ISO3888-1-v2 tuned, below); budgets per id in
# env steps
steer_env/Overtaking-v2:
  <<: *default
  n_timesteps: 200000
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
steer_env/ISO3888-2-v2: &iso_v2
  <<: *default
  n_timesteps: 1000000
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  callback:
    - agents.curriculum.GateCurriculum: {gate_widen_m: 1.0, success_threshold: 0.8, step_m: 0.1}
# tuned: the initial action noise std 0.61 (log_std_init -0.5) instead of 1. With v1's std 1 the
# curriculum agent's evaluation Jw at 1M was 36-52 over 5 seeds (the reference about 31); the
# tuning budget, two values at 5 seeds of 1M steps each: std 0.37 (-1) gave 32-35 on 4 seeds but
# seed 4 never found a success; std 0.61 gave 32-34 on 4 seeds and 50 on one, every seed through
# the gates by 200k (against 300k with std 1)
steer_env/ISO3888-1-v2:
  <<: *iso_v2
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
# the torque id keeps v1's std: ISO3888-1's value (log_std_init -0.5, 5 seeds of 1M, scored with
# steer-env score) gave a grid IQM of 0.776 against 0.740 [0.653, 0.800], inside the interval
steer_env/ISO3888-2-Torque-v2:  # 20 Hz torque steps
  <<: *iso_v2
