# cycles20 with delay, loss, random link failures (Markov), a scheduled outage of the
# leader links of two vehicles, waves near the surface, a current and sensor noise.
name: cycles20_faults
description: cycles20 with delay, loss, Markov link failures, a leader-link outage, current and noise
seed: 0

n_vehicles: 20
graph: {preset: random_tree, seed: 20, leader_links: 3, extra_edges: 20}
vehicle: paper
initial_depth_range: [5.0, 15.0]
desired_depth: [[0.0, 20.0], [150.0, 20.0], [200.0, 25.0]]   # [t s, z m]: a 5 m descent at 150-200 s
control_dt: 0.05
substeps: 2
episode_duration: 300.0

link_faults:
  delay_steps: 4
  delay_jitter_steps: 2
  loss_probability: 0.1
  max_age: 5.0                # [s] data older than this are not used
topology:
  schedule:                   # 100-130 s: vehicles 14 and 17 lose the leader (node 0 = v0)
    - [100.0, {remove: [[14, 0], [17, 0]]}]
    - [130.0, {preset: random_tree, seed: 20, leader_links: 3, extra_edges: 20}]
  p_fail: 0.001               # and, on top, every link fails: down ~2 % of the time ...
  p_recover: 0.05             # ... for 1 s on average
disturbances:
  current: {north: -0.15, down: 0.01}
  waves: {heave_amplitude: 200.0, pitch_amplitude: 100.0, period: 8.0}   # [N], [N m] at z = 0
  sensor_noise: {depth_std: 0.05, pitch_std: 0.002, pitch_rate_std: 0.001}
