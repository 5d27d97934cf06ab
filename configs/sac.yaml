# SAC hyperparameters, one section per env id (rl-baselines3-zoo style).
# Read by `auv-coord train --algo sac`; see docs/training.md.  Plain YAML only.
# Every key other than n_timesteps, policy, n_envs, normalize, env_kwargs,
# policy_kwargs is a keyword of stable_baselines3.SAC (unknown keys are errors).

auv_coord_env/DepthControl-v1: &depth
  n_timesteps: 3.0e5
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    episode_duration: 100.0
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu

auv_coord_env/FleetDepthControl-v1: &fleet
  n_timesteps: 5.0e5
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    initial_depth_range: [2.0, 38.0]
    episode_duration: 100.0
  buffer_size: 500000
  learning_starts: 2000
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: relu

# Multi-agent, parameter sharing: n_envs worlds -> n_envs * N sub-envs, so each
# env step adds n_envs * N transitions; gradient_steps keeps the update ratio.
auv_coord_v0:
  n_timesteps: 1.0e6
  policy: MlpPolicy
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    initial_depth_range: [2.0, 38.0]
    episode_duration: 100.0
  buffer_size: 500000
  learning_starts: 5000
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu

# The v0 ids (float64 spaces, nested infos; docs/environments.md "Version history"): the
# same hyperparameters as their v1 sections.
auv_coord_env/DepthControl-v0: *depth
auv_coord_env/FleetDepthControl-v0: *fleet
