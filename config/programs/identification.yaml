# Identification trajectory (docs/architecture.md §7, thesis §3.5): free-space Fourier-series excitation
# of all six axes, no contact (the tool stays above z = 850 mm, 50 mm over the plate top at
# 800 mm; the test checks it). KUKA units: axis values in deg, coefficients in deg/s.
# A_j(t) = center_j + sum_l a_jl/(l w) sin(l w t) - b_jl/(l w) cos(l w t), w = 2 pi / period
# (Swevers et al. 1997); each row of a sums to 0 so the excitation starts and ends at rest.
# Peak use of the limits: 46 % of v_max, 70 % of a_max.
program: identification
units: kuka
motions:
  - PTP: {axes: [0, -80, 100, 0, 50, 0], vel: 30, label: excitation centre}
  - FOURIER:
      label: excitation
      center: [0, -80, 100, 0, 50, 0]
      period: 10.0
      cycles: 2
      vel: 30
      a: [[-8.59, -5.73, 14.32], [5.01, -3.01, -2.0], [5.01, -2.01, -3.0],
          [-8.59, -5.73, 14.32], [-4.58, 11.46, -6.88], [-5.73, 14.32, -8.59]]
      b: [[-2.86, 2.86, 5.73], [2.01, -1.0, 1.0], [2.01, 1.0, -1.0],
          [-2.86, 2.86, 5.73], [2.29, 4.58, -2.29], [2.86, 5.73, -2.86]]
  - PTP: {axes: [0, -80, 100, 0, 50, 0], vel: 30, label: back to centre}
