# short_weld_compensated: short_weld with deflection compensation, offline (config/programs/
# short_weld_compensated.yaml, written by `fsw-cell compensate short_weld.yaml`) and online (the
# deflection_compensator node); the quick one of the compensated scenarios, for tests. Select
# one of the two with -p:
#   offline only: -p deflection_compensator.gain:=0.0
#   online only:  -p trajectory_generator.program:=short_weld.yaml
description: deflection-compensated 60 mm linear weld at 500 mm/min with a quick plunge (tests, quick looks)
program: short_weld_compensated.yaml
duration: 17.0
seed: 5
nodes: [deflection_compensator]   # the optional online compensator runs
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
