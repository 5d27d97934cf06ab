algo: ppo
env: auv_coord_v0
n_timesteps: 34000000
policy: MlpPolicy
n_envs: 16
normalize:
  norm_obs: true
  norm_reward: true
  gamma: 0.995
  clip_obs: 10.0
env_kwargs:
  initial_depth_range:
  - 2.0
  - 38.0
  episode_duration: 100.0
policy_kwargs:
  net_arch:
    pi:
    - 64
    - 64
    vf:
    - 64
    - 64
  activation_fn: tanh
  log_std_init: -1.5
hyperparams:
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: lin_3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
