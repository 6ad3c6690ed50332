# Dataset A — SAIPA passenger car powertrain on a rigid base (engine 6 DOF).
# Provenance: public repository hojjatkarami/NVHteam, file InputParameters.m (an early commit;
# Sharif University / SAIPA), as transcribed in shared/reference/datasets.md. Converted from SI:
# mount rates N/m → N/mm (÷1000), positions m → mm. Vehicle frame with origin at the sprung-mass
# CG; its x axis points rearward (the source notes wheels 1 and 4 are the front axle).
# Reference (datasets.md, computed): 7.4515, 7.9442, 9.4101, 11.9821, 16.7923, 22.5776 Hz.
name: nvhteam_6dof
description: Dataset A (NVHteam / SAIPA) powertrain on three mounts, rigid base.

bodies:
  engine:
    mass_kg: 122.922
    cg_mm: [-807.342, -153.998, 312.416]
    # tensor entries about the CG, off-diagonal entries used as they stand in the source
    inertia_kg_m2:
      - [5.163, 0.301, -0.368]
      - [0.301, 3.458, 0.222]
      - [-0.368, 0.222, 4.431]
    crank_axis: [0, 1, 0]          # the source drives its torque about body y

elements:
  # points = engine CG + the source's offsets r1, r2, r3 (datasets.md)
  mount_1:
    body: engine
    point_mm: [-714.684, 168.271, 440.660]
    rates_n_per_mm: [91, 200, 155]
    angles_deg: [0, 0, 90]
  mount_2:
    body: engine
    point_mm: [-481.684, -490.681, 57.000]
    rates_n_per_mm: [147, 61, 140]
  mount_3:
    body: engine
    point_mm: [-995.594, -429.996, 116.167]
    rates_n_per_mm: [80, 156, 150]
    angles_deg: [0, -10, 0]

damping:
  loss_factor: 0.01                # source: mount damping c = η·k with η = 0.01

excitation:
  idle_rpm: 1000                   # source idle speed
  order: 2                         # 2nd order: a 4-cylinder's firing (source FRF)
