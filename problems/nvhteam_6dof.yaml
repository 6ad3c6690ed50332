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
  # The source's FRF drives a torque about the crank axis (body y) at 2 × rpm/60 with the
  # maximum engine torque, 70 N·m, as its amplitude (as in nvhteam_13dof.yaml); on the rigid
  # base, without a seat-rail point, `respond` gives the force each mount transmits.
  harmonics:
    - order: 2
      moment_n_m: [0, 70, 0]
  sweep_rpm: [600, 6000]

# Static load cases: the source's six g-loads on the engine mass, F = m·g·[ax, ay, az] at the
# engine CG (d'Alembert load in g; az = −1 is the engine weight). The source's x axis points
# rearward, so ax < 0 is a forward load on the engine (the vehicle braking) and ax > 0 a
# rearward one (the vehicle accelerating). With x rearward and z up in a right-handed frame
# the y axis points to the vehicle's right (the driver-side wheels 1, 2 are at y < 0: left-hand
# drive), so ay > 0 pushes the engine to the right: the vehicle cornering LEFT (centripetal
# acceleration to the left, inertial load to the right); ay < 0: cornering right.
# (0, 0, 2.5) is taken as written: an upward 2.5 g load (the engine thrown up, as in rebound
# after a bump); the downward bump load would give the same magnitudes, sign reversed.
# Names follow this load convention. Had the source meant the VEHICLE's acceleration in x
# (braking 0.8 g and acceleration 0.4 g, the usual magnitudes), the two x names would swap;
# the loads F = m·g·a, hence the deflections, are the same either way.
# Static rate = dynamic / 1.5 (source) → static_ratio 0.6667.
load_cases:
  body: engine
  static_ratio: 0.6667
  cases:
    1g_down:
      accel_g: [0, 0, -1]
    braking_0.4g:
      accel_g: [-0.4, 0, -1]
    acceleration_0.8g:
      accel_g: [0.8, 0, -1]
    cornering_left_0.8g:
      accel_g: [0, 0.8, -1]
    cornering_right_0.8g:
      accel_g: [0, -0.8, -1]
    bump_2.5g:
      accel_g: [0, 0, 2.5]
  # Limits ASSUMED (the source gives none): |static deflection| per mount and local axis,
  # typical free travel of rubber mounts before their snubbers: 8 mm on the horizontal axes
  # (u, v), 10 mm on the vertical load axis (w), and 15 mm vertical in the 2.5 g case (a short
  # abuse load: travel to the hard snubber). Local axes: mount_1 is yawed 90° (u = vehicle y,
  # v = −x, w = z), mount_2 is aligned (u, v, w = x, y, z), mount_3 is pitched −10° (w ≈ z).
  # Baseline static deflections (K_static = 0.6667 K, computed with model.system): largest
  # |w| 6.7 mm (mount_1, cornering_left_0.8g), largest |u|, |v| 6.0 mm (mount_1.u, same case)
  # and 5.7 mm (mount_2.v, cornering_right_0.8g); bump_2.5g w 13.3 mm at mount_1 (the case
  # nearest its limit, 89 %). Same cases and limits as nvhteam_13dof.yaml (the coupled model
  # gives the same mount deflections: the chassis is rigid).
  limits:
    - {element: mount_1, axis: u, limit_mm: 8}
    - {element: mount_1, axis: v, limit_mm: 8}
    - element: mount_1
      axis: w
      limit_mm: 10
      load_cases: [1g_down, braking_0.4g, acceleration_0.8g, cornering_left_0.8g,
                   cornering_right_0.8g]
    - {element: mount_1, axis: w, limit_mm: 15, load_cases: [bump_2.5g]}
    - {element: mount_2, axis: u, limit_mm: 8}
    - {element: mount_2, axis: v, limit_mm: 8}
    - element: mount_2
      axis: w
      limit_mm: 10
      load_cases: [1g_down, braking_0.4g, acceleration_0.8g, cornering_left_0.8g,
                   cornering_right_0.8g]
    - {element: mount_2, axis: w, limit_mm: 15, load_cases: [bump_2.5g]}
    - {element: mount_3, axis: u, limit_mm: 8}
    - {element: mount_3, axis: v, limit_mm: 8}
    - element: mount_3
      axis: w
      limit_mm: 10
      load_cases: [1g_down, braking_0.4g, acceleration_0.8g, cornering_left_0.8g,
                   cornering_right_0.8g]
    - {element: mount_3, axis: w, limit_mm: 15, load_cases: [bump_2.5g]}

# Design problem. Frequency bands: the source's own targets per dominant engine DOF
# (datasets.md): lower 1.05 × (7, 7, 9, 11, 11, 0) Hz, upper 0.95 × (100, 100, 11, 14, 14, 18) Hz.
# Each band applies to the engine mode identified with that DOF by kinetic energy (a one-to-one
# maximum-KEF assignment, so the two yaw-led modes of the baseline get distinct labels).
# With the rates alone (all nine in 30-400 N/mm) these bands cannot all be met — IPOPT and a
# differential-evolution search both end infeasible, see the issue note — so each mount may
# also move within ±50 mm of its position (a packaging box, ASSUMED; the source gives none).
# Objective: stay as close as possible to the baseline rates. The load-case limits above apply.
design:
  variables:
    - {element: mount_1, axis: u, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_1, axis: v, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_1, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_2, axis: u, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_2, axis: v, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_2, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_3, axis: u, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_3, axis: v, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_3, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}
  positions:   # baseline point ± 50 mm
    - {element: mount_1, lower_mm: [-764.684, 118.271, 390.660], upper_mm: [-664.684, 218.271, 490.660]}
    - {element: mount_2, lower_mm: [-531.684, -540.681, 7.000], upper_mm: [-431.684, -440.681, 107.000]}
    - {element: mount_3, lower_mm: [-1045.594, -479.996, 66.167], upper_mm: [-945.594, -379.996, 166.167]}
  constraints:
    windows:
      - {mode: engine.x, lo_hz: 7.35, hi_hz: 95.0}
      - {mode: engine.y, lo_hz: 7.35, hi_hz: 95.0}
      - {mode: engine.z, lo_hz: 9.45, hi_hz: 10.45}
      - {mode: engine.rx, lo_hz: 11.55, hi_hz: 13.3}
      - {mode: engine.ry, lo_hz: 11.55, hi_hz: 13.3}
      - {mode: engine.rz, lo_hz: 0.0, hi_hz: 17.1}
  objective: {rate_deviation: 1.0}
