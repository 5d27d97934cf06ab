# One AUV (DepthControl-v0's size) under every disturbance that acts on a single
# vehicle: a sheared current, a slowly varying pitch moment, sensor noise and bias, a
# rate-limited rudder with one step of actuator delay, and a perturbed plant.
# gymnasium.make("auv_coord_env/DepthControl-v0", scenario="single_faults") accepts it.
name: single_faults
description: one AUV with current, pitch-moment disturbance, sensor noise, actuator limits and model mismatch
seed: 0

n_vehicles: 1
graph: star
vehicle: {preset: paper, replace: {rudder_rate_limit: 0.5}}   # [rad/s]
initial_depth_range: [5.0, 35.0]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
message_dim: 0

disturbances:
  current: {north: -0.2}
  pitch_moment: {mean: 10.0, spread: 5.0, sigma: 20.0, tau: 30.0}   # [N m]
  sensor_noise: {depth_std: 0.05, pitch_std: 0.002, pitch_rate_std: 0.001}
  actuator_delay: {steps: 1}
model_mismatch:
  relative: {M_uw: 0.2, M_uq: 0.2, M_uud: 0.2}
