# PPO hyperparameters, one section per env id (rl-baselines3-zoo style).
# Read by `auv-coord train --algo ppo` / auv_coord_env.rl.train(algo="ppo", ...);
# see docs/training.md.  Plain YAML only: activation_fn is a name (tanh, relu, elu, ...),
# schedules are "lin_<start>" strings (linear decay to 0).
#
# Run keys: n_timesteps, policy, n_envs, normalize, env_kwargs, policy_kwargs.
# Every other key is a keyword of stable_baselines3.PPO (unknown keys are errors).
# Time scale: control_dt = 0.05 s, so gamma = 0.995 looks ~200 steps = 10 s ahead.

# Multi-agent env, one policy shared by the N agents (SharedPolicyVecEnv):
# n_envs = worlds B, so a rollout holds n_envs * N * n_steps samples.
auv_coord_v0:
  n_timesteps: 3.4e7                 # the shipped model (baselines/models/ppo_paper): 17 min, 1 core
  policy: MlpPolicy
  n_envs: 16
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs:
    initial_depth_range: [2.0, 38.0]   # training diversity; evaluated on the fixed paper depths
    episode_duration: 100.0            # more resets per sample; the time limit is bootstrapped
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: lin_3e-4            # linear decay to 0 over n_timesteps
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.5                # initial rudder noise std exp(-1.5) * 15 deg = 3.3 deg

auv_coord_env/DepthControl-v1: &depth
  n_timesteps: 1.0e6
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs:
    episode_duration: 100.0
  n_steps: 512
  batch_size: 1024
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0

# Centralised: one agent commands all N rudders (message_dim 0).
auv_coord_env/FleetDepthControl-v1: &fleet
  n_timesteps: 2.0e6
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs:
    initial_depth_range: [2.0, 38.0]
    episode_duration: 100.0
  n_steps: 512
  batch_size: 1024
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -1.0

# The v0 ids (float64 spaces, nested infos; docs/environments.md "Version history"): the
# same hyperparameters as their v1 sections.
auv_coord_env/DepthControl-v0: *depth
auv_coord_env/FleetDepthControl-v0: *fleet
