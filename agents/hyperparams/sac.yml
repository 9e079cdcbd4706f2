# SAC hyperparameters keyed by env id; each block merges "default" (`<<: *default`), ids
# without a block get "default". See ppo.yml for the keys.
default: &default
  n_envs: 4
  policy: MlpPolicy
  n_timesteps: 300000
  normalize: true
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
steer_env/Overtaking-v1:
  <<: *default
  n_timesteps: 100000
  normalize: {norm_obs: false, norm_reward: true}  # v1 observations are O(1) already
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
steer_env/Overtaking-v2:
  <<: *default
  n_timesteps: 200000
  normalize: {norm_obs: false, norm_reward: true}
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
