# Wang & Zhang (2018), Section 5: three AUVs on the Figure 1 graph, ideal links.
# Every key is an EnvConfig key (docs/scenarios.md); this file equals preset="paper".
name: paper
description: Section 5 of the paper - 3 AUVs, Figure 1 graph, no faults
seed: 0

n_vehicles: 3
graph: figure1            # v1 hears v0; v2 hears v1; v3 hears v1 and v2
vehicle: paper            # the paper's AUV (Table 1)
initial_depths: [10.0, 12.0, 8.0]   # [m]
desired_depth: 20.0       # [m], constant
control_dt: 0.05          # [s]
substeps: 2               # RK4 steps per control step
episode_duration: 300.0   # [s]
