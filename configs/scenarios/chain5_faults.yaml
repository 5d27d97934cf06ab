# chain5 under acoustic-link faults, a link outage, a head current and sensor noise.
name: chain5_faults
description: chain5 with delay, bursty loss, a link outage (60-90 s), current and noise
seed: 0

n_vehicles: 5
graph: chain
vehicle: paper
initial_depths: [10.0, 12.0, 8.0, 14.0, 6.0]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0

link_faults:
  delay_steps: 10             # 0.5 s latency of every packet
  delay_jitter_steps: 4       # + 0..0.2 s per packet
  loss_probability: 0.05      # independent loss
  gilbert_elliott:            # bursts: ~1 % of steps start one, mean length 5 steps
    p_good_to_bad: 0.01
    p_bad_to_good: 0.2
topology:
  schedule:
    - [60.0, {remove: [[3, 2]]}]   # vehicle 3 stops hearing vehicle 2: 3 is isolated, 3-5 disconnected
    - [90.0, chain]                # the link is back
disturbances:
  current: {north: -0.2}           # [m/s] head current
  sensor_noise: {depth_std: 0.05, pitch_std: 0.002, pitch_rate_std: 0.001}
