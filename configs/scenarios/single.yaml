# One AUV that hears the virtual leader: the setting of auv_coord_env/DepthControl-v0.
name: single
description: one AUV that hears the virtual leader (v0 -> 1), ideal links, no message channel
seed: 0

n_vehicles: 1
graph: star
vehicle: paper
initial_depth_range: [5.0, 35.0]   # [m], drawn at every reset
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
message_dim: 0                    # a single vehicle has no one to talk to
