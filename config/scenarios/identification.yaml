# identification (docs/architecture.md §7): free-space Fourier-series joint excitation, no contact.
description: free-space Fourier-series excitation trajectory for dynamic identification
program: identification.yaml
duration: 25.0   # [s]
seed: 3
overrides:
  robot_plant:
    # Start at rest with the TCP 100 mm above the plate at (1.80, 0.00, 0.90) m, tool down
    # (IK of the weld posture lifted by 100 mm; the link side then sags ~2.3 mm under gravity).
    initial_q: [0.0, 0.3486998, 0.28984244, 0.0, 0.93225409, 0.0]
