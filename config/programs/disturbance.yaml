# Disturbance weld (docs/architecture.md §7): the linear weld program over a plate with a 1 mm surface
# step and a 2 mm-over-100 mm ramp (the plate shape is the process model's; the programmed
# path is the nominal flat-plate one, the force controller has to absorb the disturbance).
# KUKA units: mm, deg; plate top at world z = 800 mm; weld depth z = 794.1 mm (5.7 mm pin +
# 0.2 mm shoulder plunge); tool pointing down (A 0, B 0, C 180).
program: disturbance
units: kuka
motions:
  - PTP: {pos: {x: 1800, y: -150, z: 850, a: 0, b: 0, c: 180}, vel: 30, label: approach}
  - SET: {spindle: 1500, label: spindle on}
  - LIN: {pos: {x: 1800, y: -150, z: 801, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: approach surface}
  # 6.9 mm at 0.3 mm/s (18 mm/min): contact after 3.3 s, full pin + shoulder after 23 s.
  - LIN: {pos: {x: 1800, y: -150, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 18, acc: 0.05,
          label: plunge}
  - WAIT: {time: 3.0, label: dwell}
  - SET: {force_reference: 7000, force_control: true, label: force control on}
  - LIN: {pos: {x: 1800, y: 150, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 500, acc: 0.05,
          label: weld}
  - SET: {force_control: false, label: force control off}
  - LIN: {pos: {x: 1800, y: 150, z: 850, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: retract}
  - SET: {spindle: 0, label: spindle off}
