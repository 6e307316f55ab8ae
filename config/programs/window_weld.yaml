# Short linear FSW weld for process-window studies (config/sweeps/process_window.yaml): the
# short_weld program with force control switched on after the first 10 mm of travel, not at
# standstill. With the static axial-force model the force at standstill is ~0.72 of the force
# at the reference travel speed (its travel-speed floor), so 7 kN reached in the dwell needs a
# deeper plunge than the same 7 kN while travelling. KUKA units: mm, deg; plate top at world
# z = 800 mm; weld depth z = 794.1 mm (5.7 mm pin + 0.2 mm shoulder plunge).
program: window_weld
units: kuka
motions:
  - PTP: {pos: {x: 1800, y: -150, z: 810, a: 0, b: 0, c: 180}, vel: 30, label: approach}
  - SET: {spindle: 1500, label: spindle on}
  - LIN: {pos: {x: 1800, y: -150, z: 801, a: 0, b: 0, c: 180}, vel: 0.02, acc: 0.5,
          label: approach surface}
  - LIN: {pos: {x: 1800, y: -150, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 72, acc: 0.05,
          label: plunge}
  - WAIT: {time: 1.0, label: dwell}
  - SET: {force_reference: 7000, label: force reference}
  - LIN: {pos: {x: 1800, y: -140, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 500, acc: 0.05,
          label: weld start}
  - SET: {force_control: true, label: force control on}
  - LIN: {pos: {x: 1800, y: -90, z: 794.1, a: 0, b: 0, c: 180}, vel_mm_min: 500, acc: 0.05,
          label: weld}
  - SET: {force_control: false, label: force control off}
  - LIN: {pos: {x: 1800, y: -90, z: 850, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5,
          label: retract}
  - SET: {spindle: 0, label: spindle off}
