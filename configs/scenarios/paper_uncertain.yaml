# Section 5 on the reproduction's uncertain plant (docs/reproduction.md): the true vehicle
# differs from Table 1; the scripted autopilots keep the nominal Table 1 model.
name: paper_uncertain
description: paper on the reproduction's uncertain plant (M_uw x1.2, M_uq x0.8, M_uud x0.8, x_G = +1 cm); the autopilots keep the nominal Table 1 model
seed: 0
autopilot_model: paper    # what the scripted controllers assume (the plant below differs)

n_vehicles: 3
graph: figure1
vehicle:                  # auv_coord_env.experiments.reproduce.uncertain_plant()
  preset: paper
  scale: {M_uw: 1.2, M_uq: 0.8, M_uud: 0.8}
  replace: {x_g: 0.01}    # [m] 1 cm trim offset of the centre of gravity
initial_depths: [10.0, 12.0, 8.0]   # [m]
desired_depth: 20.0
control_dt: 0.05
substeps: 2
episode_duration: 300.0
