# Design written by `mountopt solve problems/paper_16dof_release.yaml`: status optimal, verified True.
# The original problem file is unchanged; this copy has the optimal rates filled in.
# Changed from problems/paper_16dof_release.yaml:
#   elements.engine_mount_RH.rates_n_per_mm: [178, 26, 80] -> [24.252424, 20.000024, 20]
#   elements.trans_mount_LH.rates_n_per_mm: [32, 26, 80] -> [27.030113, 35.171745, 20]
#   elements.gearbox_mount.rates_n_per_mm: [26, 26, 30] -> [20.000008, 20.000005, 73.766355]
#   elements.torque_rod_front.rates_n_per_mm: [36, 30, 26] -> [20.000008, 20.000003, 152.294896]
#   elements.torque_rod_rear.rates_n_per_mm: [46, 26, 26] -> [39.501296, 20.000003, 107.161224]
#   elements.engine_mount_lower.rates_n_per_mm: [26, 26, 90] -> [20.000004, 20.000003, 20]
#   design.variables: start_n_per_mm = the design's rate (a re-solve starts there)
#   name: paper_16dof_release_design (its results go to their own folder)

# The paper's 16-DOF vehicle (problems/paper_16dof.yaml, every input the same) stated as an
# engineer would release it (issue 28): buildable mounts and load cases the linear model can
# carry, on top of the paper's √2 isolation rule. The literal statement's optimum puts
# engine_mount_RH at 480/20/20 N/mm (24:1, no single rubber part) and turns the engine 10.8° in
# its load cases, far outside the small-angle model they are evaluated with.
#
# Added to the paper statement (design.constraints):
# - rate_ratio {max: 10}: every one of the six rubber mounts (all have design rates on three
#   axes) keeps its largest rate within 10 × its smallest (typical rubber parts span 1:5, at
#   most 1:10 with voids or plates);
# - linear_range: true: in every load case each body turns at most 5° (the small-angle limit)
#   and every mount deflects at most its linear range (15 mm, the default for a mount) on each
#   local axis, so `mountopt respond` on the design has nothing to warn about.
# torque_1st_gear, stated honestly: it is NOT in this file. The full 1st-gear reaction (90 N·m
# × 13 × 0.9 = 1053 N·m about the crank axis) is carried in the car by the snubbers, which
# stiffen the mounts progressively beyond their linear range; this linear model cannot represent
# them, so any answer it gave for that case would be outside the model (the baseline turns the
# engine 17° under it, the paper statement's optimum 10.8°). Check that case with a nonlinear
# (snubber) model. Measured (mountopt solve, this file with the torque case kept and held inside
# the linear model too): feasible, but only with the linear rates carrying the whole torque
# (engine 3.6°, mounts ≤ 10.5 mm), at a DSR at idle of 44.1 mm/s² against 31.9 for the baseline
# and 0.27 for the same statement without the case: it would ask the linear rates to do the
# snubbers' work. The paper file's other six load cases and their deflection limits (12 mm u/v,
# 10 mm w in the 1 g cases, 20 mm w in bump) stay; where a limit is looser than the linear
# range (bump w 20 mm) the 15 mm linear range is the one that binds.
# tolerances.idle_rpm_band 50: the idle drifts 800–900 rpm (temperature, AC load, gear); the
# objective is the worst DSR over that band (dsr_band), not the paper's DSR at exactly 850 rpm,
# whose optimum is a notch (0.268 mm/s² at 850 rpm but 5.29 at 800 with the limits above).
# `respond` resolves the band (a point every 5 rpm at least) and reports its worst DSR.
#
# The paper statement's notes follow.
#
# The paper's 16-DOF vehicle: 3-cylinder small car, engine 6 DOF on six mounts, chassis 6 DOF on
# four suspension springs, four wheels (z only) on tyres; idle 850 rpm.
# Provenance: "Modelling & Analysis of Engine Mount System for Vibration Reduction" (the paper,
# shared/reference/paper.md). The paper publishes RESULTS ONLY (Table II: 16 natural frequencies
# and %KEF; DSR acceleration at idle 39.12 mm/s² computed, 35 mm/s² measured), no input data.
# Every input below is therefore an ASSUMPTION: plausible small-car values inside the ranges of
# shared/reference/datasets.md ("Typical targets and ranges": mount rates 26–480 N/mm,
# powertrain 110–140 kg, inertias 2–9 kg·m²), TUNED so the 16 modes and their KEF-based names
# reproduce Table II. Tuning: scipy differential evolution on the engine (rigid base), then on
# the chassis, then a joint least-squares refinement of the 16-DOF model on log frequencies, with
# penalties that keep each mode's own DOF dominant (KEF) and a weak pull toward the paper's KEF;
# the result was rounded to the values written here (scratch scripts, not part of the repo).
#
# Result (mountopt modes; Hz, ours vs Table II), all 16 names as in Table II, each once:
#   engine  pitch 5.72/5.71  lateral 6.18/6.19  fore-aft 6.80/6.80  vertical 8.39/8.39
#           roll 10.44/10.43  yaw 13.02/13.00
#   chassis vertical 1.23/1.24  roll 1.45/1.44  fore-aft 1.46/1.47  lateral 1.56/1.57
#           pitch 1.93/1.93  yaw 2.04/2.04
#   wheels  FL, FR 13.85, 13.86/13.85   RR, RL 13.71, 13.73/13.73
# DSR vertical acceleration at idle (mountopt respond, direct solve): 31.9 mm/s², of which the
# 1st-order rocking couple gives 31.5; the paper: 39.12 computed, 35 measured.
# Our KEFs differ from the paper's (its KEF definition normalises differently, see paper.md III.B);
# the chassis vertical mode is less coupled here (56 % vs 23 %), the engine yaw more pure
# (69 % vs 35 %). Each wheel pair forms in-phase/anti-phase modes split about 50/50 between its
# two wheels (the paper: 53–55 %); the engine's lateral offset breaks the tie, so each wheel
# names one mode.
#
# Frame (ASSUMED): vehicle axes x FORWARD, y LEFT, z UP (ISO 8855), mm; origin on the ground
# plane below the centre of the front axle. Indian small car: right-hand drive (driver at y < 0).
#
# Assumed vehicle (a 3-cylinder 1.0 L A-segment car):
# - wheelbase 2400 mm, front track 1300 mm, rear track 1290 mm, wheel centres 280 mm above
#   ground (13" tyre, rolling radius ≈ 280 mm).
# - chassis = sprung mass without the powertrain: 950 kg (body, fuel, driver and one passenger),
#   CG 1000 mm behind the front axle (42 % of the wheelbase: front-heavy FWD car), on the
#   centre line, 530 mm above ground; inertias about its CG Ixx 420, Iyy 990, Izz 1390 kg·m²
#   (radii of gyration 0.66, 1.02, 1.21 m), no products of inertia.
# - powertrain: transverse inline-3 with its transaxle on the left, 135 kg, CG 120 mm ahead of
#   the front axle, 30 mm right of the centre line, 520 mm above ground; inertia about its CG
#   Ixx 9.0, Iyy 3.75 (about the crank axis: the smallest, the unit is long along y),
#   Izz 7.5 kg·m², products (tensor entries) Ixy 0.15, Ixz −0.35, Iyz 0.10 kg·m².
# - unsprung mass per corner: front 28.0 kg, rear 29.4 kg (steel 13" wheel, tyre, brake, hub,
#   knuckle; the rear a beam axle share).
# - tyres 190 N/mm vertical (a 155/80 R13 at ≈ 2.2 bar).
# - suspension springs and tyres: static rate = dynamic (static_ratio 1.0 on those elements);
#   the load cases' static_ratio 0.7 applies to the rubber mounts.
# - suspension wheel rates (vertical, w): front 22 N/mm, rear 28 N/mm; with the tyres in series
#   the ride rates are 20 / 24 N/mm.
# - horizontal compliance (u = x, v = y rates of the suspension elements): the wheels move in z
#   only, so these rates act between the chassis and ground (model/presets.py: suspension bushes
#   in series with the tyre). Front 29 / 31 N/mm, rear 17 / 30 N/mm, tuned to the paper's chassis
#   fore-aft, lateral and yaw modes. They act at the suspension element's point, whose height is
#   the EFFECTIVE height of the horizontal restraint: 485 mm, 45 mm below the chassis CG. (A real
#   car's roll centres are lower, 50–300 mm; so low a restraint couples lateral/roll and
#   fore-aft/pitch far more strongly than Table II shows, where roll (1.44) and lateral (1.57)
#   are close yet distinct. The vertical rate does not depend on this height.)
# - mounts (engine → chassis) in local axes u, v, w = vehicle x, y, z unless angled; dynamic
#   rates at idle amplitude. The paper's soft engine modes (5.7–8.4 Hz with six mounts) force
#   low rates: most auxiliary rates sit at the bottom of the small-car range (26 N/mm).
#   Six mounts (the paper's count): two upper mounts at the ends of the powertrain on the side
#   members (engine side right, transaxle side left, near the torque-roll axis), a lower
#   transaxle mount on the subframe, a front and a rear torque rod (roll restrictors, rate
#   along the rod u), and a lower engine-side mount on the subframe (the sixth, a small
#   auxiliary mount under the engine end). The engine-side upper mount is stiff fore-aft
#   (178 N/mm): with the powertrain's length along y it is the yaw restraint that puts engine
#   yaw at 13 Hz while keeping fore-aft at 6.8 Hz.
# - the paper's lowest engine mode is "pitch", rotation about vehicle y = the crank axis: the
#   torque-roll mode of a transverse engine.
name: paper_16dof_release_design
description: >-
  The paper's 3-cylinder small car, 16 DOF, six engine mounts, stated for release: the √2
  isolation rule, every rubber mount's rates within 10:1, every load case inside the linear
  small-angle model (the 1st-gear torque, a snubber case, left to a nonlinear model). Idle
  850 rpm ± 50, 1st order 14.17 Hz.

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
    rates_n_per_mm: [24.252424, 20.000024, 20]
  trans_mount_LH:                  # upper, transaxle side, left side member
    body: engine
    to: chassis
    point_mm: [110, 330, 620]      # CG + (−10, +360, +100)
    rates_n_per_mm: [27.030113, 35.171745, 20]
  gearbox_mount:                   # lower transaxle mount on the subframe
    body: engine
    to: chassis
    point_mm: [0, 190, 420]        # CG + (−120, +220, −100)
    rates_n_per_mm: [20.000008, 20.000005, 73.766355]
  torque_rod_front:                # lower front roll restrictor to the front crossmember
    body: engine
    to: chassis
    point_mm: [300, -70, 410]      # CG + (+180, −40, −110)
    rates_n_per_mm: [20.000008, 20.000003, 152.294896]   # u along the rod
    angles_deg: [0, 10, 0]         # rod runs forward and 10° down
  torque_rod_rear:                 # lower rear torque rod to the subframe rear crossmember
    body: engine
    to: chassis
    point_mm: [-80, -10, 400]      # CG + (−200, +20, −120)
    rates_n_per_mm: [39.501296, 20.000003, 107.161224]   # u along the rod
    angles_deg: [0, -10, 0]        # rod runs rearward and 10° down
  engine_mount_lower:              # sixth mount: small lower engine-side mount on the subframe
    body: engine
    to: chassis
    point_mm: [210, -290, 400]     # CG + (+90, −260, −120)
    rates_n_per_mm: [20.000004, 20.000003, 20]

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
    # torque_1st_gear: not a linear-model case (see the top of the file)
  # Limits (ASSUMED: free travel before the snubbers) per mount and local axis:
  # u, v 12 mm in every case but the torque reaction; w 10 mm in the 1 g based cases; w 20 mm
  # in bump_2.5g: with the paper's soft vertical mode (8.4 Hz) the CG alone sinks
  # 2.5·g/(0.7·ω²) ≈ 12.6 mm, so no 10 mm limit can hold there in a linear model.
  # (the paper file's torque_1st_gear case is left out here: see the top of the file)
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

# Design problem (issue 4): the paper's goal, "all engine frequencies away from 14 Hz", as the
# √2 isolation rule of datasets.md: against 850 rpm × order 1 = 14.17 Hz every engine mode
# must lie below 10.02 Hz or above 20.03 Hz. The baseline (Table II) has engine roll at 10.43
# Hz and yaw at 13.0 Hz inside that band. All 18 mount rates may move within the small-car
# range of datasets.md (26-480 N/mm; ASSUMED floor 20 N/mm to leave the softest mounts room),
# the load-case limits above hold, and the objective is the DSR acceleration at idle.
design:
  variables:
    - {element: engine_mount_RH, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 24.252424}
    - {element: engine_mount_RH, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000024}
    - {element: engine_mount_RH, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20}
    - {element: trans_mount_LH, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 27.030113}
    - {element: trans_mount_LH, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 35.171745}
    - {element: trans_mount_LH, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20}
    - {element: gearbox_mount, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000008}
    - {element: gearbox_mount, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000005}
    - {element: gearbox_mount, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 73.766355}
    - {element: torque_rod_front, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000008}
    - {element: torque_rod_front, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000003}
    - {element: torque_rod_front, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 152.294896}
    - {element: torque_rod_rear, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 39.501296}
    - {element: torque_rod_rear, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000003}
    - {element: torque_rod_rear, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 107.161224}
    - {element: engine_mount_lower, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000004}
    - {element: engine_mount_lower, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20.000003}
    - {element: engine_mount_lower, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 480, start_n_per_mm: 20}
  constraints:
    isolation: {ratio: 1.4142135623730951}
    rate_ratio: {max: 10}          # every rubber mount: max/min of its three rates <= 10
    linear_range: true             # every load case: bodies <= 5°, mounts <= 15 mm per axis
  # the worst DSR over the idle band 800-900 rpm (tolerances.idle_rpm_band), not at exactly
  # 850 rpm: held by the solvers on a 5-rpm grid, reported on a 1-rpm grid refined at its peak
  objective: {dsr_band: 1.0}

tolerances:
  idle_rpm_band: 50                # idle drifts 800-900 rpm: respond resolves and reports it
  rates_percent: 5                 # rubber rates ±5 % part to part: `robust` samples them, and
                                   # design.robust (solve --robust) holds the limits over them
