algo: ppo
env: auv_coord_v0
n_timesteps: 0
normalize: null
env_kwargs:
  n_slots: 3
  message_dim: 0
  observation_memory: integral
policy_memory:
  kind: reference_filter
  dt: 0.05
  theta_scale: 0.8
  omega_min: 0.1
  omega_max: 2.0
