# Dataset B — powertrain on three mounts, rigid base.
# Provenance: public repository Jayashree1131/nvh-calculation, file client/src/utils/defaults.js,
# as transcribed in shared/reference/datasets.md. Mount axes along the vehicle axes; the source's
# static rates (N/mm) are multiplied by its dynamic factor 1.30 here (e.g. LH kx 77 × 1.3 = 100.1).
# Reference (datasets.md, computed): 5.923, 7.720, 8.981, 15.344, 17.223, 27.545 Hz.
# The published inertia tensor's principal moments (1.161, 4.204, 5.728 kg·m²) break
# I₃ ≤ I₁ + I₂, which every rigid body meets; kept as published (the references use it),
# so every command warns about it.
name: nvhcalc_6dof
description: Dataset B (nvh-calculation) powertrain on three mounts, rigid base.

bodies:
  engine:
    mass_kg: 110.5
    cg_mm: [2349.47, -40.89, 138.59]
    inertia_kg_m2:
      - [3.932, 1.371, -0.848]
      - [1.371, 1.924, 0.149]
      - [-0.848, 0.149, 5.237]

elements:
  LH:
    body: engine
    point_mm: [2362.4, 395.0, 279.0]
    rates_n_per_mm: [100.1, 33.8, 124.8]      # (77, 26, 96) × 1.30
  RH:
    body: engine
    point_mm: [2337.8, -481.0, 280.0]
    rates_n_per_mm: [124.8, 33.8, 100.1]      # (96, 26, 77) × 1.30
  RR:
    body: engine
    point_mm: [2000.0, -50.0, -100.0]
    rates_n_per_mm: [130.0, 130.0, 130.0]     # (100, 100, 100) × 1.30

excitation:
  idle_rpm: 800                               # not in the source: a typical idle, 2nd order
  order: 2
