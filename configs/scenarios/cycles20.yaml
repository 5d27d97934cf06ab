# Twenty AUVs on a random spanning tree plus 20 extra follower links (cycles).
# Note: with ideal links the scripted SMC / adaptive SMC bring this fleet to the surface
# within ~27 s (seed 0; the same in sim.closed_loop.simulate); the PID reaches 20 m.
name: cycles20
description: 20 AUVs, 3 hear v0, a spanning tree plus 20 extra follower links (cycles)
seed: 0

n_vehicles: 20
graph: {preset: random_tree, seed: 20, leader_links: 3, extra_edges: 20}
vehicle: paper
initial_depth_range: [5.0, 15.0]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
