algo: ppo
env: auv_coord_v0
seed: 0
num_timesteps: 20004864
timesteps_this_run: 20004864
wall_time_s: 902.243
wall_time_this_run_s: 902.243
resumed_from: null
started_utc: '2026-12-15T17:24:42+00:00'
n_threads: 1
cpu_count: 2
versions:
  python: 3.11.7
  numpy: 2.4.6
  torch: 2.13.0+cpu
  stable-baselines3: 2.9.2
  gymnasium: 1.4.0
  pettingzoo: 1.28.0
  auv-coord-env: 0.1.0
command:
- auv-coord
- train
- --algo
- ppo
- --env
- auv_coord_v0
- --timesteps
- '20000000'
- --seed
- '0'
- --out
- runs/ppo_paper_faults
- --no-progress-bar
- --env-kwargs
- 'link_faults={delay_steps: 4, delay_jitter_steps: 16, loss_probability: 0.1}'
- 'disturbances={current: {north: -0.1}}'
- 'model_mismatch={relative: {M_uw: 0.2, M_uq: 0.2, M_uud: 0.2}}'
