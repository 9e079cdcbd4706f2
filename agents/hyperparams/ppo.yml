# PPO hyperparameters per env id ("default" for the rest). Keys: n_envs, policy, n_timesteps,
# normalize (VecNormalize of observations and rewards), policy_kwargs, and any keyword of
# stable_baselines3.PPO. Unknown keys are an error.
default:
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
