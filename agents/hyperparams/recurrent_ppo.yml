# sb3-contrib RecurrentPPO (an LSTM policy that can infer the hidden freeplay and friction from
# the history), keyed by env id; each block merges "default" (`<<: *default`). rl-zoo3 calls
# this algorithm ppo_lstm. See ppo.yml for the keys.
default: &default
  n_envs: 16
  policy: MlpLstmPolicy
  n_timesteps: 1000000
  normalize: {norm_obs: false, norm_reward: true}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: {net_arch: [64, 64], lstm_hidden_size: 64}
steer_env/Overtaking-v1:
  <<: *default
  n_timesteps: 200000
# v2: 4 epochs of 1024-sample minibatches instead of 10 of 512 (1.8x the env steps/s: 514
# against 281 in two 20k-step probes side by side on ISO3888-2-v2, the tuning budget) so that
# 1M steps fit in about half an hour
steer_env/Overtaking-v2: &v2
  <<: *default
  n_epochs: 4
  batch_size: 1024
  n_timesteps: 200000
# the ISO ids and the torque id with PPO's gate curriculum (PPO without it finishes nothing).
# Measured: within 1M steps no seed finishes a cell (3 per id); the curriculum narrows the gates
# to 0.1 m on ISO3888-1, 0.1-0.2 m on the torque id, not below 1 m on ISO3888-2. A probe with PPO's
# ISO3888-1 tuning (log_std_init -1, one seed on ISO3888-2-v2) narrowed them to 0.4 m, still
# without a success, so the block stays as it is
steer_env/ISO3888-1-v2: &iso_v2
  <<: *v2
  n_timesteps: 1000000
  callback:
    - agents.curriculum.GateCurriculum: {gate_widen_m: 1.0, success_threshold: 0.8, step_m: 0.1}
steer_env/ISO3888-2-v2:
  <<: *iso_v2
steer_env/ISO3888-2-Torque-v2:
  <<: *iso_v2
