algo: ppo
env: auv_coord_v0
n_timesteps: 20000000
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
  link_faults:
    delay_steps: 4
    delay_jitter_steps: 16
    loss_probability: 0.1
  disturbances:
    current:
      north: -0.1
  model_mismatch:
    relative:
      M_uw: 0.2
      M_uq: 0.2
      M_uud: 0.2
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
