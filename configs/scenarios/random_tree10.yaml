# Ten AUVs on a random spanning tree rooted at the virtual leader (fixed graph_seed).
name: random_tree10
description: 10 AUVs on a random directed spanning tree (graph_seed 7), ideal links
seed: 0

n_vehicles: 10
graph: random_tree
graph_seed: 7                 # the tree is drawn once, from this seed
vehicle: paper
initial_depth_range: [5.0, 15.0]   # [m], drawn per vehicle at every reset (from the seed)
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
