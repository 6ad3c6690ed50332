# Best verified design of `mountopt compare problems/paper_16dof.yaml`: ipopt (baseline start) (rates filled in; the original problem file is unchanged).
name: paper_16dof_design
description: "The paper's 3-cylinder small car, 16 DOF (engine 6, chassis 6, wheels\
  \ 4 \xD7 z), six engine mounts; assumed inputs tuned to reproduce Table II. Idle\
  \ 850 rpm, 1st order 14.17 Hz."
bodies:
  engine:
    mass_kg: 135
    cg_mm:
    - 120
    - -30
    - 520
    inertia_kg_m2:
    - - 9.0
      - 0.15
      - -0.35
    - - 0.15
      - 3.75
      - 0.1
    - - -0.35
      - 0.1
      - 7.5
    crank_axis:
    - 0
    - 1
    - 0
  chassis:
    mass_kg: 950
    cg_mm:
    - -1000
    - 0
    - 530
    inertia_kg_m2:
    - 420
    - 990
    - 1390
  wheel_FL:
    mass_kg: 28.0
    cg_mm:
    - 0
    - 650
    - 280
    inertia_kg_m2:
    - 0.8
    - 1.2
    - 0.8
    dofs:
    - z
  wheel_RL:
    mass_kg: 29.4
    cg_mm:
    - -2400
    - 645
    - 280
    inertia_kg_m2:
    - 0.8
    - 1.2
    - 0.8
    dofs:
    - z
  wheel_RR:
    mass_kg: 29.4
    cg_mm:
    - -2400
    - -645
    - 280
    inertia_kg_m2:
    - 0.8
    - 1.2
    - 0.8
    dofs:
    - z
  wheel_FR:
    mass_kg: 28.0
    cg_mm:
    - 0
    - -650
    - 280
    inertia_kg_m2:
    - 0.8
    - 1.2
    - 0.8
    dofs:
    - z
elements:
  engine_mount_RH:
    body: engine
    to: chassis
    point_mm:
    - 120
    - -430
    - 630
    rates_n_per_mm:
    - 20.000128
    - 20.001303
    - 20.000015
  trans_mount_LH:
    body: engine
    to: chassis
    point_mm:
    - 110
    - 330
    - 620
    rates_n_per_mm:
    - 20.000177
    - 36.740636
    - 20.000025
  gearbox_mount:
    body: engine
    to: chassis
    point_mm:
    - 0
    - 190
    - 420
    rates_n_per_mm:
    - 20.000194
    - 20.000319
    - 73.783639
  torque_rod_front:
    body: engine
    to: chassis
    point_mm:
    - 300
    - -70
    - 410
    rates_n_per_mm:
    - 20.000104
    - 20.000206
    - 96.581864
    angles_deg:
    - 0
    - 10
    - 0
  torque_rod_rear:
    body: engine
    to: chassis
    point_mm:
    - -80
    - -10
    - 400
    rates_n_per_mm:
    - 200.433198
    - 20.00019
    - 69.302732
    angles_deg:
    - 0
    - -10
    - 0
  engine_mount_lower:
    body: engine
    to: chassis
    point_mm:
    - 210
    - -290
    - 400
    rates_n_per_mm:
    - 20.000111
    - 20.00017
    - 20.000051
  suspension_FL:
    kind: suspension
    body: chassis
    to: wheel_FL
    point_mm:
    - 0
    - 650
    - 485
    rates_n_per_mm:
    - 29
    - 31
    - 22
    damping_n_s_per_mm:
    - 0
    - 0
    - 2.0
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RL:
    kind: suspension
    body: chassis
    to: wheel_RL
    point_mm:
    - -2400
    - 645
    - 485
    rates_n_per_mm:
    - 17
    - 30
    - 28
    damping_n_s_per_mm:
    - 0
    - 0
    - 1.8
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_RR:
    kind: suspension
    body: chassis
    to: wheel_RR
    point_mm:
    - -2400
    - -645
    - 485
    rates_n_per_mm:
    - 17
    - 30
    - 28
    damping_n_s_per_mm:
    - 0
    - 0
    - 1.8
    loss_factor: 0.0
    static_ratio: 1.0
  suspension_FR:
    kind: suspension
    body: chassis
    to: wheel_FR
    point_mm:
    - 0
    - -650
    - 485
    rates_n_per_mm:
    - 29
    - 31
    - 22
    damping_n_s_per_mm:
    - 0
    - 0
    - 2.0
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_FL:
    kind: tyre
    body: wheel_FL
    point_mm:
    - 0
    - 650
    - 0
    rates_n_per_mm:
    - 200
    - 150
    - 190
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RL:
    kind: tyre
    body: wheel_RL
    point_mm:
    - -2400
    - 645
    - 0
    rates_n_per_mm:
    - 200
    - 150
    - 190
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_RR:
    kind: tyre
    body: wheel_RR
    point_mm:
    - -2400
    - -645
    - 0
    rates_n_per_mm:
    - 200
    - 150
    - 190
    loss_factor: 0.0
    static_ratio: 1.0
  tyre_FR:
    kind: tyre
    body: wheel_FR
    point_mm:
    - 0
    - -650
    - 0
    rates_n_per_mm:
    - 200
    - 150
    - 190
    loss_factor: 0.0
    static_ratio: 1.0
damping:
  loss_factor: 0.08
excitation:
  body: engine
  idle_rpm: 850
  order: 1
  engine:
    cylinders: 3
    reciprocating_mass_kg: 0.45
    crank_radius_mm: 39.5
    conrod_length_mm: 135
    cylinder_spacing_mm: 84
    mean_torque_n_m: 10
    torque_fluctuation_n_m: 60
  sweep_rpm:
  - 600
  - 6000
dsr:
  body: chassis
  point_mm:
  - -1250
  - -350
  - 300
  direction: z
load_cases:
  body: engine
  static_ratio: 0.7
  cases:
    1g_down:
      accel_g:
      - 0
      - 0
      - -1
    braking_0.8g:
      accel_g:
      - 0.8
      - 0
      - -1
    acceleration_0.5g:
      accel_g:
      - -0.5
      - 0
      - -1
    cornering_left_0.8g:
      accel_g:
      - 0
      - -0.8
      - -1
    cornering_right_0.8g:
      accel_g:
      - 0
      - 0.8
      - -1
    bump_2.5g:
      accel_g:
      - 0
      - 0
      - -2.5
    torque_1st_gear:
      accel_g:
      - 0
      - 0
      - -1
      torque_n_m: 90
      gear_ratio: 13
      efficiency: 0.9
  limits:
  - element: engine_mount_RH
    axis: u
    limit_mm: 12
    load_cases: &id001
    - 1g_down
    - braking_0.8g
    - acceleration_0.5g
    - cornering_left_0.8g
    - cornering_right_0.8g
    - bump_2.5g
  - element: engine_mount_RH
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: engine_mount_RH
    axis: w
    limit_mm: 10
    load_cases: &id002
    - 1g_down
    - braking_0.8g
    - acceleration_0.5g
    - cornering_left_0.8g
    - cornering_right_0.8g
  - element: engine_mount_RH
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
  - element: trans_mount_LH
    axis: u
    limit_mm: 12
    load_cases: *id001
  - element: trans_mount_LH
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: trans_mount_LH
    axis: w
    limit_mm: 10
    load_cases: *id002
  - element: trans_mount_LH
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
  - element: gearbox_mount
    axis: u
    limit_mm: 12
    load_cases: *id001
  - element: gearbox_mount
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: gearbox_mount
    axis: w
    limit_mm: 10
    load_cases: *id002
  - element: gearbox_mount
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
  - element: torque_rod_front
    axis: u
    limit_mm: 12
    load_cases: *id001
  - element: torque_rod_front
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: torque_rod_front
    axis: w
    limit_mm: 10
    load_cases: *id002
  - element: torque_rod_front
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
  - element: torque_rod_rear
    axis: u
    limit_mm: 12
    load_cases: *id001
  - element: torque_rod_rear
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: torque_rod_rear
    axis: w
    limit_mm: 10
    load_cases: *id002
  - element: torque_rod_rear
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
  - element: engine_mount_lower
    axis: u
    limit_mm: 12
    load_cases: *id001
  - element: engine_mount_lower
    axis: v
    limit_mm: 12
    load_cases: *id001
  - element: engine_mount_lower
    axis: w
    limit_mm: 10
    load_cases: *id002
  - element: engine_mount_lower
    axis: w
    limit_mm: 20
    load_cases:
    - bump_2.5g
design:
  variables:
  - element: engine_mount_RH
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000128
  - element: engine_mount_RH
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.001303
  - element: engine_mount_RH
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000015
  - element: trans_mount_LH
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000177
  - element: trans_mount_LH
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 36.740636
  - element: trans_mount_LH
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000025
  - element: gearbox_mount
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000194
  - element: gearbox_mount
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000319
  - element: gearbox_mount
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 73.783639
  - element: torque_rod_front
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000104
  - element: torque_rod_front
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000206
  - element: torque_rod_front
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 96.581864
  - element: torque_rod_rear
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 200.433198
  - element: torque_rod_rear
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.00019
  - element: torque_rod_rear
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 69.302732
  - element: engine_mount_lower
    axis: u
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000111
  - element: engine_mount_lower
    axis: v
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.00017
  - element: engine_mount_lower
    axis: w
    lower_n_per_mm: 20
    upper_n_per_mm: 480
    start_n_per_mm: 20.000051
  constraints:
    isolation:
      ratio: 1.4142135623730951
  objective:
    dsr_idle: 1.0
