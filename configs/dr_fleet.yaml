# Domain randomisation of the fleet policy's training (issue 11):
# auv_coord_env.rl.randomisation.DomainRandomisation.from_yaml("configs/dr_fleet.yaml").
# Every episode draws, from the one training generator and in this order: N, the graph
# kind and its seed (redrawn until no vehicle hears more than n_slots followers), the
# initial depths range, the desired-depth schedule, then for each fault family (in the order below) whether it is on and
# its magnitudes.  Ranges are [low, high], drawn uniformly (integers: both ends included).

n_vehicles: [2, 10]
graph_kinds: [chain, random_tree, cycles]   # drawn with equal probability
leader_links: [1, 3]        # random_tree / cycles: vehicles hearing v0 (at most N)
extra_edges: [1, 6]         # cycles: follower links added to the tree (they may close cycles)
n_slots: 3                  # K: every drawn graph has in-degree <= K (the policy's input)
initial_depth_range: [2.0, 38.0]   # [m] drawn per vehicle at every reset
fault_probability: 0.5      # each family below is on in an episode with this probability
desired_depths:             # z_d schedules, one drawn per episode: a hold, a descent, an ascent
  - 20.0
  - [[0.0, 20.0], [150.0, 20.0], [200.0, 25.0]]
  - [[0.0, 20.0], [100.0, 20.0], [150.0, 15.0]]

families:
  delay:                    # link_faults: packet latency
    delay_steps: [0, 10]          # 0-0.5 s at control_dt 0.05
    delay_jitter_steps: [0, 4]
  loss:                     # link_faults: independent + bursty loss
    loss_probability: [0.0, 0.1]
    p_good_to_bad: [0.0, 0.02]
    p_bad_to_good: [0.1, 0.3]
  outages:                  # topology: Markov link failures of every link
    p_fail: [0.0, 0.002]
    p_recover: [0.03, 0.1]
  current:                  # disturbances.current [m/s]
    north: [-0.2, 0.2]
    down: [-0.01, 0.01]
  noise:                    # disturbances.sensor_noise
    depth_std: [0.0, 0.05]        # [m]
    pitch_std: [0.0, 0.002]       # [rad]
    pitch_rate_std: [0.0, 0.001]  # [rad/s]
  mismatch:                 # model_mismatch: +/- this relative error on the pitch derivatives
    relative: 0.2                 # M_uw, M_uq, M_uud (the shipped scenarios' +/- 20 %)
    x_g: 0.005                    # [m] +/- centre of gravity

# every drawn config also gets these keys (the observation/reward options of issue 11)
base:
  vehicle: paper
  control_dt: 0.05
  substeps: 2
  episode_duration: 300.0
  message_dim: 0
  observation_memory: integral
  reward_model: band
  reward_weights: {team_depth: 0.5, rudder_rate: 0.25}
