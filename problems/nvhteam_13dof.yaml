# Dataset A — SAIPA passenger car: powertrain on three mounts coupled to its vehicle, 13 DOF
# (engine 6 + chassis z, rx, ry + four wheels z), the source's own coupled model.
# Provenance: public repository hojjatkarami/NVHteam, file InputParameters.m (an early commit;
# Sharif University / SAIPA; suspension data credited there to "Ohadi"), as transcribed in
# shared/reference/datasets.md. Converted from SI: rates N/m → N/mm (÷1000), dampers
# N·s/m → N·s/mm (÷1000), positions m → mm. Engine and mounts identical to nvhteam_6dof.yaml.
#
# Frame: the source's vehicle frame, origin at the sprung-mass (chassis) CG, z up. Its x axis
# points REARWARD: the source notes wheels 1 and 4 are the front axle and they sit at
# x = −1.4 m. Taking the frame as right-handed with z up, +y then points to the vehicle's RIGHT
# (y = z × x = up × rearward = right), so y < 0 is the LEFT side. The source's wheels 1 and 2
# (the driver side) are at y = −0.72 m: the driver sits on the left (left-hand drive, as for a
# SAIPA car in Iran). Wheel mapping (source wheel → name, position x, y in mm):
#   wheel 1 → wheel_FL (−1400, −720)   front axle, driver side = left
#   wheel 2 → wheel_RL (+1400, −720)   rear axle,  driver side = left
#   wheel 3 → wheel_RR (+1400, +720)   rear axle,  right
#   wheel 4 → wheel_FR (−1400, +720)   front axle, right
# (declared in the paper's Table I order FL, RL, RR, FR, which is also the source's 1, 2, 3, 4).
#
# Assumptions (not in the source):
# - Chassis Izz = 1000 kg·m² (≈ 1.1 × Iyy, typical of a saloon). It is INERT here: the chassis
#   has no rz DOF, so Izz never enters M.
# - Wheel and suspension points at the sprung-mass CG height (z = 0): the source's 7-DOF model
#   gives wheel positions in plan only. At z = 0 the x/y rates of the suspension elements see
#   no chassis motion (with z, rx, ry only, a point at CG height moves only vertically), and
#   the wheels have z only, so every x/y rate of the suspension and tyre elements is INERT for
#   this DOF subset. The schema requires positive rates: small plausible values are written
#   (suspension bushes 20/25 N/mm, tyre longitudinal/lateral 300/150 N/mm); changing them
#   does not change K.
# - Wheel inertias [0.8, 1.2, 0.8] kg·m²: inert (wheels have z only).
# - Damping as the source's code builds it, all viscous: each mount axis c = 0.01 s × k
#   (its "η = 0.01" multiplies K into a viscous matrix C, N·s/m; not a hysteretic loss
#   factor), the suspension's own dampers, the tyres undamped. No element has a loss factor.
#   The mount dampers are fixed N·s/mm values: a design that changed a mount rate would keep
#   them (this file declares no design).
# - Suspension springs and tyres: static rate = dynamic rate (static_ratio 1.0); the source's
#   factor 1/1.5 is for the rubber mounts only (load_cases.static_ratio).
# - Mount static load cases, limits and the DSR point: see the sections below.
name: nvhteam_13dof
description: >-
  Dataset A (NVHteam / SAIPA) powertrain on three mounts on its vehicle: engine 6 DOF,
  chassis z, rx, ry, four wheels z (13 DOF), the source's coupled model.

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
  chassis:
    mass_kg: 868                   # source: sprung mass Ms
    cg_mm: [0, 0, 0]               # the frame origin is the sprung-mass CG
    inertia_kg_m2: [235, 920, 1000]  # Ixx, Iyy from the source; Izz assumed, inert (no rz)
    dofs: [z, rx, ry]
  wheel_FL:                        # source wheel 1 (front, driver side)
    mass_kg: 29.5                  # source: Mu1 (front unsprung mass)
    cg_mm: [-1400, -720, 0]
    inertia_kg_m2: [0.8, 1.2, 0.8]  # assumed, inert (z only)
    dofs: [z]
  wheel_RL:                        # source wheel 2 (rear, driver side)
    mass_kg: 27.5                  # source: Mu2 (rear unsprung mass)
    cg_mm: [1400, -720, 0]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]
  wheel_RR:                        # source wheel 3 (rear)
    mass_kg: 27.5                  # source: Mu3
    cg_mm: [1400, 720, 0]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]
  wheel_FR:                        # source wheel 4 (front)
    mass_kg: 29.5                  # source: Mu4
    cg_mm: [-1400, 720, 0]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]

elements:
  # Mounts: engine → chassis, points = engine CG + the source's offsets r1, r2, r3 (datasets.md);
  # viscous dampers c = 0.01 s × k per local axis (the source's C = 0.01·K of the mounts)
  mount_1:
    body: engine
    to: chassis
    point_mm: [-714.684, 168.271, 440.660]
    rates_n_per_mm: [91, 200, 155]
    angles_deg: [0, 0, 90]
    damping_n_s_per_mm: [0.91, 2.00, 1.55]   # source: c = 0.01 s × k
  mount_2:
    body: engine
    to: chassis
    point_mm: [-481.684, -490.681, 57.000]
    rates_n_per_mm: [147, 61, 140]
    damping_n_s_per_mm: [1.47, 0.61, 1.40]   # source: c = 0.01 s × k
  mount_3:
    body: engine
    to: chassis
    point_mm: [-995.594, -429.996, 116.167]
    rates_n_per_mm: [80, 156, 150]
    angles_deg: [0, -10, 0]
    damping_n_s_per_mm: [0.80, 1.56, 1.50]   # source: c = 0.01 s × k

  # Suspension: chassis → wheel, vertical (w) rate and damper from the source; u, v (x, y)
  # rates assumed and inert for this DOF subset (see the header).
  suspension_FL:
    kind: suspension
    body: chassis
    to: wheel_FL
    point_mm: [-1400, -720, 0]
    rates_n_per_mm: [20, 25, 20.58]    # source ks1 = 20 580 N/m
    damping_n_s_per_mm: [0, 0, 3.2]    # source cs1 = 3200 N·s/m
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RL:
    kind: suspension
    body: chassis
    to: wheel_RL
    point_mm: [1400, -720, 0]
    rates_n_per_mm: [20, 25, 19.60]    # source ks2 = 19 600 N/m
    damping_n_s_per_mm: [0, 0, 1.7]    # source cs2 = 1700 N·s/m
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RR:
    kind: suspension
    body: chassis
    to: wheel_RR
    point_mm: [1400, 720, 0]
    rates_n_per_mm: [20, 25, 19.60]    # source ks3
    damping_n_s_per_mm: [0, 0, 1.7]    # source cs3
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_FR:
    kind: suspension
    body: chassis
    to: wheel_FR
    point_mm: [-1400, 720, 0]
    rates_n_per_mm: [20, 25, 20.58]    # source ks4
    damping_n_s_per_mm: [0, 0, 3.2]    # source cs4
    loss_factor: 0.0
    static_ratio: 1.0

  # Tyres: wheel → ground, vertical rate from the source (kt = 200 000 N/m); u, v inert.
  tyre_FL:
    kind: tyre
    body: wheel_FL
    point_mm: [-1400, -720, 0]
    rates_n_per_mm: [300, 150, 200]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RL:
    kind: tyre
    body: wheel_RL
    point_mm: [1400, -720, 0]
    rates_n_per_mm: [300, 150, 200]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RR:
    kind: tyre
    body: wheel_RR
    point_mm: [1400, 720, 0]
    rates_n_per_mm: [300, 150, 200]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_FR:
    kind: tyre
    body: wheel_FR
    point_mm: [-1400, 720, 0]
    rates_n_per_mm: [300, 150, 200]
    loss_factor: 0.0
    static_ratio: 1.0

damping:
  loss_factor: 0.0                 # the source damps viscously only (element dampers above)

excitation:
  body: engine
  idle_rpm: 1000                   # source idle speed
  order: 2                         # 2nd order: a 4-cylinder's firing (source FRF)
  # The source's FRF drives a torque about the crank axis (body y) at 2 × rpm/60 with the
  # maximum engine torque, 70 N·m, as its amplitude (eng.max_torque·sin(2ω t)); kept as such,
  # constant over the sweep (it is the source's load, not a physical gas-torque harmonic).
  harmonics:
    - order: 2
      moment_n_m: [0, 70, 0]
  sweep_rpm: [600, 6000]

# Driver's seat rail (assumed, not in the source): front-seat rail on the driver side (left,
# y < 0), 250 mm ahead of the sprung-mass CG (x rearward, so x = −250: a 2.8 m wheelbase puts the
# front seat a little ahead of mid-wheelbase), 370 mm off the centre line (driver's seat
# centre), 150 mm below the CG (floor level). Vertical response; z of the point does not enter
# the vertical motion of a body with z, rx, ry only.
dsr:
  body: chassis
  point_mm: [-250, -370, -150]
  direction: z

# Static load cases: the source's six g-loads on the engine mass, F = m·g·[ax, ay, az] at the
# engine CG (d'Alembert load in g; az = −1 is the engine weight). The source's x axis points
# rearward, so ax < 0 is a forward load on the engine (the vehicle braking) and ax > 0 a
# rearward one (the vehicle accelerating). The source's y axis points right (see the header),
# so ay > 0 pushes the engine to the right: the vehicle cornering LEFT (centripetal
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
  # nearest its limit, 89 %). The same mount deflections hold on the rigid base (the chassis
  # is rigid, the mounts see the engine's motion relative to it).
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
