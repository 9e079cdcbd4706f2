# PPO hyperparameters: a "default" block, updated by the block of the env id when there is one.
# Keys: n_envs, policy, n_timesteps, normalize (VecNormalize: true = observations and rewards,
# "reward", "obs" or false), curriculum (gate_widen_m, success_threshold, step_m: gates widened
# at the start, narrowed by step_m whenever the last 100 training episodes reach
# success_threshold), policy_kwargs, and any keyword of stable_baselines3.PPO. Unknown keys are
# an error. The v1 blocks are the shipped agents' settings (results/agents/README.md).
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
steer_env/Overtaking-v1:
  n_timesteps: 200000
  normalize: reward     # v1 observations are O(1) already
  policy_kwargs: {net_arch: [64, 64]}
steer_env/ISO3888-1-v1:
  n_timesteps: 1000000
  normalize: reward
  policy_kwargs: {net_arch: [64, 64]}
  curriculum: {gate_widen_m: 1.0, success_threshold: 0.8, step_m: 0.1}
steer_env/ISO3888-2-v1:
  n_timesteps: 1000000
  normalize: reward
  policy_kwargs: {net_arch: [64, 64]}
  curriculum: {gate_widen_m: 1.0, success_threshold: 0.8, step_m: 0.1}
