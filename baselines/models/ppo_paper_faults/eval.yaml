env_kwargs:
  preset: paper
depth_iae: 1336.7758875824823
depth_iae_per_vehicle:
- 369.68027779747314
- 364.5270626481475
- 602.5685471368615
max_abs_rudder_deg: 14.999999999999998
max_abs_action0: 1.0
final_abs_depth_error:
- 1.139704140742726
- 1.1033286873419357
- 1.8668489466594664
duration: 300.0
termination_reason: null
