# Section 5 with the faults of chain5_faults.yaml, the outage moved to the paper graph's
# vehicle 2 (whose only neighbour is vehicle 1).
name: paper_faults
description: paper with 0.5 s delay + 0-0.2 s jitter, 5 % Bernoulli + bursty loss on the follower links, vehicle 2 hears nobody 60-90 s, 0.2 m/s head current, sensor noise
seed: 0

n_vehicles: 3
graph: figure1
vehicle: paper
initial_depths: [10.0, 12.0, 8.0]   # [m]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0

link_faults:
  delay_steps: 10             # 0.5 s latency of every packet
  delay_jitter_steps: 4       # + 0..0.2 s per packet
  loss_probability: 0.05      # independent loss
  gilbert_elliott: {p_good_to_bad: 0.01, p_bad_to_good: 0.2}
topology:
  schedule:
    - [60.0, {remove: [[2, 1]]}]   # vehicle 2 stops hearing vehicle 1: it is isolated
    - [90.0, figure1]              # the link is back
disturbances:
  current: {north: -0.2}           # [m/s] head current
  sensor_noise: {depth_std: 0.05, pitch_std: 0.002, pitch_rate_std: 0.001}
