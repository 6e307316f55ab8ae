# short_weld: a 60 mm version of linear_weld with a quicker approach and plunge, for tests and
# quick looks (~17 s of sim time instead of 68 s). Same plate, tool, process and controller.
description: 60 mm linear weld at 500 mm/min with a quick plunge (tests, quick looks)
program: short_weld.yaml
duration: 17.0
seed: 5
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
