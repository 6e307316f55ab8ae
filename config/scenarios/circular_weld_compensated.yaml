# circular_weld_compensated: circular_weld with deflection compensation, offline and online. The program
# config/programs/circular_weld_compensated.yaml is circular_weld.yaml pre-deformed by `fsw-cell compensate
# circular_weld.yaml` (tool x-y against the deflection the compliance model predicts); the
# deflection_compensator node corrects online what remains. Select one of the two with -p:
#   offline only: -p deflection_compensator.gain:=0.0
#   online only:  -p trajectory_generator.program:=circular_weld.yaml
description: deflection-compensated FSW weld on a 200 mm circle (CIRC motions), 500 mm/min, 1500 rpm, 7 kN
program: circular_weld_compensated.yaml
duration: 110.0  # [s] sim time: plunge ~24 s, dwell 3 s, 628 mm of circle at 500 mm/min ~75 s
seed: 2
nodes: [deflection_compensator]   # the optional online compensator runs
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
