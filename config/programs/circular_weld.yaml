# Circular FSW weld (docs/architecture.md §7): the linear weld's process on a 200 mm diameter circle about
# (1800, 0) mm, as two CIRC motions (KUKA's CIRC needs an auxiliary point; a full circle is two
# half circles). 628 mm at 500 mm/min = 75 s in contact. KUKA units: mm, deg. Plate top at
# world z = 800 mm; weld depth z = 794.1 mm (5.7 mm pin + 0.2 mm shoulder plunge).
program: circular_weld
units: kuka
motions:
  - PTP: {pos: {x: 1800, y: -100, z: 850, a: 0, b: 0, c: 180}, vel: 30, label: approach}
  - SET: {spindle: 1500, label: spindle on}
  - LIN: {pos: {x: 1800, y: -100, z: 801, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: approach surface}
  - LIN: {pos: {x: 1800, y: -100, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 18, acc: 0.05,
          label: plunge}
  - WAIT: {time: 3.0, label: dwell}
  - SET: {force_reference: 7000, force_control: true, label: force control on}
  - CIRC: {aux: {x: 1900, y: 0, z: 794.1}, pos: {x: 1800, y: 100, z: 794.1, a: 0, b: 0, c: 180},
           vel_mm_min: 500, acc: 0.05, label: weld first half}
  - CIRC: {aux: {x: 1700, y: 0, z: 794.1}, pos: {x: 1800, y: -100, z: 794.1, a: 0, b: 0,
                                                 c: 180},
           vel_mm_min: 500, acc: 0.05, label: weld second half}
  - SET: {force_control: false, label: force control off}
  - LIN: {pos: {x: 1800, y: -100, z: 850, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: retract}
  - SET: {spindle: 0, label: spindle off}
