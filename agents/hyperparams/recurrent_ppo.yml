# sb3-contrib RecurrentPPO (an LSTM policy that can infer the hidden freeplay and friction from
# the history): a "default" block, updated by the env id's block; see ppo.yml for the keys.
default:
  n_envs: 16
  policy: MlpLstmPolicy
  n_timesteps: 1000000
  normalize: reward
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
  n_timesteps: 200000
