# Five AUVs on a chain: the longest information path for five vehicles.
name: chain5
description: 5 AUVs on a chain (v0 -> 1 -> 2 -> 3 -> 4 -> 5), ideal links
seed: 0

n_vehicles: 5
graph: chain
vehicle: paper
initial_depths: [10.0, 12.0, 8.0, 14.0, 6.0]   # [m]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
