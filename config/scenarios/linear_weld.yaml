# linear_weld (default of `make run`, docs/architecture.md §7): approach, plunge at 1500 rpm, dwell, 300 mm
# straight weld at 500 mm/min on a 6 mm AA6061-T6 plate under 7 kN axial-force control, retract.
description: 300 mm linear FSW weld at 500 mm/min, 1500 rpm, 7 kN force control
program: linear_weld.yaml
duration: 68.0   # [s] sim time: approach ~2 s, plunge ~24 s, dwell 3 s, weld 36 s, retract ~1 s
seed: 1          # seeds the F/T sensor noise (robot_plant.ft_seed) and the process noise
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
