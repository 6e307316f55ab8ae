# circular_weld (docs/architecture.md §7): the linear weld's process on a 200 mm-diameter circle (CIRC).
description: FSW weld on a 200 mm circle (CIRC motions), 500 mm/min, 1500 rpm, 7 kN
program: circular_weld.yaml
duration: 110.0  # [s] sim time: plunge ~24 s, dwell 3 s, 628 mm of circle at 500 mm/min ~75 s
seed: 2
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
