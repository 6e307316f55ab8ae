# short_disturbance: short_weld's quick plunge, then a 100 mm weld at 500 mm/min over a 1 mm
# surface step (up) 40 mm into the weld, for the closed-loop disturbance-rejection acceptance of
# the force controller (test/test_closed_loop.py). ~22 s of sim time.
description: 100 mm linear weld at 500 mm/min over a 1 mm surface step 40 mm into the weld
program: short_disturbance.yaml
duration: 22.0
seed: 5
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (as short_weld).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
  fsw_process:
    profile_feature_start: [0.040]    # [m] along the weld (s = 0 at its start, y = -0.15 m)
    profile_feature_length: [0.0]     # [m] 0 = step
    profile_feature_height: [0.001]   # [m] + up: 1 mm more material ahead of the tool
