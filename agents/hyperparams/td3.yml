# TD3 hyperparameters keyed by env id ("default" for every id so far); see ppo.yml for the
# keys.
default: &default
  n_envs: 4
  policy: MlpPolicy
  n_timesteps: 300000
  normalize: true
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
steer_env/Overtaking-v2:
  <<: *default
  n_timesteps: 200000
  normalize: {norm_obs: false, norm_reward: true}
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
