# Short disturbance weld (closed-loop acceptance of the force controller): short_weld's quick approach and
# plunge (1.2 mm/s), 1 s dwell, then a 100 mm weld at 500 mm/min under 7 kN force control over
# a plate with a 1 mm surface step 40 mm into the weld (the plate shape is the process model's,
# config/scenarios/short_disturbance.yaml; the programmed path is the flat-plate one, the force
# controller has to absorb the step). KUKA units: mm, deg (A-B-C = Z-Y-X Euler). Plate top at
# world z = 800 mm; weld depth z = 794.1 mm (5.7 mm pin + 0.2 mm shoulder plunge); tool down.
program: short_disturbance
units: kuka
motions:
  - PTP: {pos: {x: 1800, y: -150, z: 810, a: 0, b: 0, c: 180}, vel: 30, label: approach}
  - SET: {spindle: 1500, label: spindle on}
  - LIN: {pos: {x: 1800, y: -150, z: 801, a: 0, b: 0, c: 180}, vel: 0.02, acc: 0.5,
          label: approach surface}
  # 6.9 mm at 1.2 mm/s (72 mm/min): contact after 0.8 s, full pin + shoulder after 5.8 s.
  - LIN: {pos: {x: 1800, y: -150, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 72, acc: 0.05,
          label: plunge}
  - WAIT: {time: 1.0, label: dwell}
  - SET: {force_reference: 7000, force_control: true, label: force control on}
  # 100 mm at 500 mm/min (12 s); the step at s = 40 mm is met ~4.8 s after the weld starts.
  - LIN: {pos: {x: 1800, y: -50, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 500, acc: 0.05,
          label: weld}
  - SET: {force_control: false, label: force control off}
  - LIN: {pos: {x: 1800, y: -50, z: 850, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: retract}
  - SET: {spindle: 0, label: spindle off}
