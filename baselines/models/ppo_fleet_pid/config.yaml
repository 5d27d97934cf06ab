algo: ppo
env: auv_coord_v0
n_timesteps: 0
normalize: null
env_kwargs:
  n_slots: 3
  message_dim: 0
  observation_memory: integral
