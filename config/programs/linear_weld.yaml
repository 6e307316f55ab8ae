# Linear FSW weld (docs/architecture.md §7): approach, plunge at 1500 rpm, dwell, 300 mm LIN at 500 mm/min
# under 7 kN force control, retract. KUKA units: mm, deg (A-B-C = Z-Y-X Euler); LIN vel in m/s
# ($VEL.CP) or vel_mm_min. Plate (AA6061-T6, 6 mm) top at world z = 800 mm; the TCP is the pin
# tip, so the programmed weld depth z = 794.1 mm is the 5.7 mm pin plus 0.2 mm shoulder plunge.
# Tool pointing down: A 0, B 0, C 180 (tool +z = -world z).
program: linear_weld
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
