# random_tree10 with delay, loss, a star-shaped fallback topology, current, noise and
# a randomised plant (model mismatch: the controllers keep the nominal model).
name: random_tree10_faults
description: random_tree10 with delay, loss, switching, current, noise and model mismatch
seed: 0

n_vehicles: 10
graph: random_tree
graph_seed: 7
vehicle: paper
initial_depth_range: [5.0, 15.0]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0

link_faults:
  delay_steps: 6              # 0.3 s
  loss_probability: 0.1
  message_period_steps: 2     # a packet every 0.1 s ...
  staggered_phases: true      # ... in a round robin (TDMA-like)
topology:
  schedule:
    - [100.0, star]           # 100-150 s: every vehicle hears the support vessel (v0) only
    - [150.0, {preset: random_tree, seed: 7}]   # back to the tree
disturbances:
  current:                    # a sheared current: -0.1 m/s at the surface, -0.3 m/s at 30 m
    profile_depths: [0.0, 30.0]
    profile_north: [-0.1, -0.3]
  sensor_noise: {depth_std: 0.05, pitch_std: 0.002, depth_bias_max: 0.1}
model_mismatch:
  relative: {M_uw: 0.2, M_uq: 0.2, M_uud: 0.2}   # +/- 20 % on the pitch derivatives
  x_g: 0.005                                    # [m] +/- 5 mm centre of gravity
