# Five AUVs on a chain: the longest information path for five vehicles.
name: chain5
description: 5 AUVs on a chain (v0 -> 1 -> 2 -> 3 -> 4 -> 5), ideal links
seed: 0

n_vehicles: 5
graph: chain
vehicle: paper
initial_depth_range: [5.0, 15.0]   # [m], drawn per vehicle at every reset
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
