# The paper's 16-DOF vehicle (problems/paper_16dof.yaml, whose header gives every assumption)
# with frequency-dependent mount rates (model/dynamic_rates.py, model/mount_models.py). The
# tables and the hydromount below are ASSUMED, typical of the literature (elastomer
# dynamic-to-static ratio 1.2–2 at idle, rising with frequency; a hydromount's damping peak at
# 8–15 Hz), not measured data.
#
# - Rubber mounts: rates_n_per_mm are the paper case's rates, now read as the rates at 14.17 Hz
#   (850 rpm × order 1, the idle frequency: scale 1 there). Below it they soften to 0.7× at
#   0 Hz, the paper case's static ratio, so the load cases are those of paper_16dof.yaml, and
#   the dynamic-to-static ratio at idle is 1/0.7 = 1.43; above idle they stiffen slowly. The
#   loss factor rises from 0.06 to 0.14 (the paper case: 0.08 at every frequency).
# - engine_mount_RH (engine side) is a hydromount on its vertical axis w: rubber 0.6 × 80 N/mm,
#   fluid 0.5 × 80 N/mm, inertia track tuned to 10 Hz (damping ratio 0.3); its u and v keep
#   the paper case's constant rates. Its static w rate is the model at 0 Hz, (0.6 + 0.5 ×
#   0.1) × 80 = 52 N/mm (the paper case: 0.7 × 80 = 56).
# - Design: the paper case's (paper_16dof.yaml): the 18 mount rates (at scale 1) in
#   [20, 480] N/mm, every engine mode at least √2 × the idle frequency (isolation), DSR at idle
#   minimised. `solve`, `check` and `robust` judge the modes at their own frequencies
#   (self-consistent) and the idle response with K*(14.17 Hz); README, "Frequency-dependent
#   mount rates", states the difference from the constant-rate answer.
name: paper_16dof_dynamic
description: >-
  The paper's 3-cylinder small car, 16 DOF (engine 6, chassis 6, wheels 4 × z), six engine
  mounts; assumed inputs tuned to reproduce Table II. Idle 850 rpm, 1st order 14.17 Hz.

bodies:
  engine:
    mass_kg: 135
    cg_mm: [120, -30, 520]
    inertia_kg_m2:                 # tensor entries about the CG (Ixy = −∫xy dm), assumed
      - [9.0, 0.15, -0.35]
      - [0.15, 3.75, 0.10]
      - [-0.35, 0.10, 7.5]
    crank_axis: [0, 1, 0]          # transverse inline-3: crank along vehicle y (assumed to
                                   # turn positively about +y, the forward-rolling wheels' sense)
  chassis:
    mass_kg: 950
    cg_mm: [-1000, 0, 530]
    inertia_kg_m2: [420, 990, 1390]
  # wheels in the paper's Table I order FL, RL, RR, FR; inertia entries are inert (z only)
  wheel_FL:
    mass_kg: 28.0
    cg_mm: [0, 650, 280]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]
  wheel_RL:
    mass_kg: 29.4
    cg_mm: [-2400, 645, 280]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]
  wheel_RR:
    mass_kg: 29.4
    cg_mm: [-2400, -645, 280]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]
  wheel_FR:
    mass_kg: 28.0
    cg_mm: [0, -650, 280]
    inertia_kg_m2: [0.8, 1.2, 0.8]
    dofs: [z]

elements:
  # ------------------------------------------------------------------ engine mounts (assumed)
  engine_mount_RH:                 # upper, engine (timing) side, right side member
    body: engine
    to: chassis
    point_mm: [120, -430, 630]     # CG + (0, −400, +110)
    rates_n_per_mm: [178, 26, 80]
    dynamic:                       # hydromount on w (engine side)
      hydromount: {rubber_scale: 0.6, rubber_loss_factor: 0.08, fluid_scale: 0.5,
                   compliance_ratio: 0.9, track_hz: 10, track_damping_ratio: 0.3}
      axes: [w]
  trans_mount_LH:                  # upper, transaxle side, left side member
    body: engine
    to: chassis
    point_mm: [110, 330, 620]      # CG + (−10, +360, +100)
    rates_n_per_mm: [32, 26, 80]
    dynamic: {table: [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]}
  gearbox_mount:                   # lower transaxle mount on the subframe
    body: engine
    to: chassis
    point_mm: [0, 190, 420]        # CG + (−120, +220, −100)
    rates_n_per_mm: [26, 26, 30]
    dynamic: {table: [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]}
  torque_rod_front:                # lower front roll restrictor to the front crossmember
    body: engine
    to: chassis
    point_mm: [300, -70, 410]      # CG + (+180, −40, −110)
    rates_n_per_mm: [36, 30, 26]   # u along the rod
    angles_deg: [0, 10, 0]         # rod runs forward and 10° down
    dynamic: {table: [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]}
  torque_rod_rear:                 # lower rear torque rod to the subframe rear crossmember
    body: engine
    to: chassis
    point_mm: [-80, -10, 400]      # CG + (−200, +20, −120)
    rates_n_per_mm: [46, 26, 26]   # u along the rod
    angles_deg: [0, -10, 0]        # rod runs rearward and 10° down
    dynamic: {table: [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]}
  engine_mount_lower:              # sixth mount: small lower engine-side mount on the subframe
    body: engine
    to: chassis
    point_mm: [210, -290, 400]     # CG + (+90, −260, −120)
    rates_n_per_mm: [26, 26, 90]
    dynamic: {table: [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]}

  # ------------------------------------------------------------ suspension: chassis → wheel
  # w: vertical wheel rate; u, v: horizontal compliance chassis → ground (wheels are z only);
  # point at the wheel's x, y and the effective restraint height 485 mm (see the header).
  # Dampers: viscous shock absorbers on the vertical axis (assumed, at the wheel).
  suspension_FL:
    kind: suspension
    body: chassis
    to: wheel_FL
    point_mm: [0, 650, 485]
    rates_n_per_mm: [29, 31, 22]
    damping_n_s_per_mm: [0, 0, 2.0]
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RL:
    kind: suspension
    body: chassis
    to: wheel_RL
    point_mm: [-2400, 645, 485]
    rates_n_per_mm: [17, 30, 28]
    damping_n_s_per_mm: [0, 0, 1.8]
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RR:
    kind: suspension
    body: chassis
    to: wheel_RR
    point_mm: [-2400, -645, 485]
    rates_n_per_mm: [17, 30, 28]
    damping_n_s_per_mm: [0, 0, 1.8]
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_FR:
    kind: suspension
    body: chassis
    to: wheel_FR
    point_mm: [0, -650, 485]
    rates_n_per_mm: [29, 31, 22]
    damping_n_s_per_mm: [0, 0, 2.0]
    loss_factor: 0.0
    static_ratio: 1.0

  # -------------------------------------------------------------- tyres: wheel → ground
  # w: vertical tyre rate; u, v inert (the wheel has z only), written as plausible tyre
  # longitudinal/lateral rates because the schema needs positive rates. Contact patch point.
  tyre_FL:
    kind: tyre
    body: wheel_FL
    point_mm: [0, 650, 0]
    rates_n_per_mm: [200, 150, 190]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RL:
    kind: tyre
    body: wheel_RL
    point_mm: [-2400, 645, 0]
    rates_n_per_mm: [200, 150, 190]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RR:
    kind: tyre
    body: wheel_RR
    point_mm: [-2400, -645, 0]
    rates_n_per_mm: [200, 150, 190]
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_FR:
    kind: tyre
    body: wheel_FR
    point_mm: [0, -650, 0]
    rates_n_per_mm: [200, 150, 190]
    loss_factor: 0.0
    static_ratio: 1.0

# Damping (assumed): rubber mounts η = 0.08 (typical 0.05–0.1), the global default used by
# every element without its own loss_factor (only the mounts here). Suspension: the viscous
# dampers above, front 2.0, rear 1.8 N·s/mm at the wheel (≈ 0.4 of critical for each
# corner's sprung mass on its ride rate), no hysteretic loss. Tyres: undamped (loss_factor 0).
damping:
  loss_factor: 0.08

excitation:
  body: engine
  idle_rpm: 850                    # the paper's idle
  order: 1                         # inline-3: unbalanced 1st-order rocking couple, 14.17 Hz
  # Engine data ASSUMED (a 1.0 L inline-3, bore ≈ 73 mm, stroke 79 mm, no balance shaft):
  engine:
    cylinders: 3
    reciprocating_mass_kg: 0.45    # piston, rings, pin and the conrod's small-end share
    crank_radius_mm: 39.5          # stroke 79 mm
    conrod_length_mm: 135
    cylinder_spacing_mm: 84        # bore pitch
    mean_torque_n_m: 10            # at idle (friction and accessories); static, not a harmonic
    torque_fluctuation_n_m: 60     # gas-torque amplitude at the 1.5 firing order at idle
                                   # (peak pressure ≈ 15–20 bar on a 73 mm bore)
    # cylinder_axis: default (0, 0, 1), upright block. Primary rocking couple
    # √3·m·r·ω²·s ≈ 20 N·m at 850 rpm, about vehicle x (the plane of the cylinders is y-z).
  sweep_rpm: [600, 6000]

# Driver's seat rail (assumed): driver side (right, y < 0), inner rail of the front seat 1250 mm
# behind the front axle, 350 mm right of the centre line, floor level 300 mm above ground;
# vertical acceleration (the paper's measured 35 mm/s², computed 39.12 mm/s² at idle).
dsr:
  body: chassis
  point_mm: [-1250, -350, 300]
  direction: z

# Static load cases on the engine, F = m·g·[ax, ay, az] at its CG (d'Alembert load in g;
# az = −1 is its weight), with x forward, y left: braking loads the engine forward (+x),
# acceleration rearward (−x); cornering left loads it to the right (−y), cornering right to the
# left (+y); bump: 2.5 g downward in total (weight included). Torque reaction: max engine torque
# 90 N·m in 1st gear, overall ratio 13 (e.g. 3.55 × 3.65), driveline efficiency 0.9 (≈ 1050 N·m
# about the crank axis), with the weight. Static rate = 0.7 × dynamic (ratio 1.43; assumed).
load_cases:
  body: engine
  static_ratio: 0.7
  cases:
    1g_down:
      accel_g: [0, 0, -1]
    braking_0.8g:
      accel_g: [0.8, 0, -1]
    acceleration_0.5g:
      accel_g: [-0.5, 0, -1]
    cornering_left_0.8g:
      accel_g: [0, -0.8, -1]
    cornering_right_0.8g:
      accel_g: [0, 0.8, -1]
    bump_2.5g:
      accel_g: [0, 0, -2.5]
    torque_1st_gear:
      accel_g: [0, 0, -1]
      torque_n_m: 90
      gear_ratio: 13
      efficiency: 0.9
  # Limits (ASSUMED: free travel before the snubbers) per mount and local axis:
  # u, v 12 mm in every case but the torque reaction; w 10 mm in the 1 g based cases; w 20 mm
  # in bump_2.5g: with the paper's soft vertical mode (8.4 Hz) the CG alone sinks
  # 2.5·g/(0.7·ω²) ≈ 12.6 mm, so no 10 mm limit can hold there in a linear model.
  # LIMITATION: torque_1st_gear carries no limits. In a linear model whose pitch (torque-roll)
  # mode is at 5.71 Hz, ~1050 N·m turns the powertrain ≈ 0.2 rad and the torque rods and the
  # lower mounts deflect 40–60 mm: real roll restrictors are progressive (soft around idle, a
  # stiff snubber beyond a few mm), which one static_ratio per element cannot describe. The
  # case is kept for the deflection report.
  # Baseline (K_static = 0.7 K, scratch check): largest |w| 8.1 mm in the 1 g cases
  # (trans_mount_LH, cornering_right_0.8g), |v| 10.3 mm (cornering_right_0.8g), |u| 9.9 mm
  # (trans_mount_LH, braking_0.8g), bump_2.5g w 18.1 mm (trans_mount_LH, nearest its limit).
  # (&name / *name: YAML anchors, the same list of load cases written once)
  limits:
    - element: engine_mount_RH
      axis: u
      limit_mm: 12
      load_cases: &not_torque [1g_down, braking_0.8g, acceleration_0.5g, cornering_left_0.8g,
                               cornering_right_0.8g, bump_2.5g]
    - {element: engine_mount_RH, axis: v, limit_mm: 12, load_cases: *not_torque}
    - element: engine_mount_RH
      axis: w
      limit_mm: 10
      load_cases: &one_g [1g_down, braking_0.8g, acceleration_0.5g, cornering_left_0.8g,
                          cornering_right_0.8g]
    - {element: engine_mount_RH, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
    - {element: trans_mount_LH, axis: u, limit_mm: 12, load_cases: *not_torque}
    - {element: trans_mount_LH, axis: v, limit_mm: 12, load_cases: *not_torque}
    - {element: trans_mount_LH, axis: w, limit_mm: 10, load_cases: *one_g}
    - {element: trans_mount_LH, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
    - {element: gearbox_mount, axis: u, limit_mm: 12, load_cases: *not_torque}
    - {element: gearbox_mount, axis: v, limit_mm: 12, load_cases: *not_torque}
    - {element: gearbox_mount, axis: w, limit_mm: 10, load_cases: *one_g}
    - {element: gearbox_mount, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
    - {element: torque_rod_front, axis: u, limit_mm: 12, load_cases: *not_torque}
    - {element: torque_rod_front, axis: v, limit_mm: 12, load_cases: *not_torque}
    - {element: torque_rod_front, axis: w, limit_mm: 10, load_cases: *one_g}
    - {element: torque_rod_front, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
    - {element: torque_rod_rear, axis: u, limit_mm: 12, load_cases: *not_torque}
    - {element: torque_rod_rear, axis: v, limit_mm: 12, load_cases: *not_torque}
    - {element: torque_rod_rear, axis: w, limit_mm: 10, load_cases: *one_g}
    - {element: torque_rod_rear, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
    - {element: engine_mount_lower, axis: u, limit_mm: 12, load_cases: *not_torque}
    - {element: engine_mount_lower, axis: v, limit_mm: 12, load_cases: *not_torque}
    - {element: engine_mount_lower, axis: w, limit_mm: 10, load_cases: *one_g}
    - {element: engine_mount_lower, axis: w, limit_mm: 20, load_cases: [bump_2.5g]}
design:
  variables:
    - {element: engine_mount_RH, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: engine_mount_RH, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: engine_mount_RH, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: trans_mount_LH, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: trans_mount_LH, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: trans_mount_LH, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: gearbox_mount, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: gearbox_mount, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: gearbox_mount, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_front, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_front, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_front, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_rear, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_rear, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: torque_rod_rear, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: engine_mount_lower, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: engine_mount_lower, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480}
    - {element: engine_mount_lower, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480}
  constraints:
    isolation: {ratio: 1.4142135623730951}
  objective: {dsr_idle: 1.0}
