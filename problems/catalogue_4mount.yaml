# Catalogue example: four mounts chosen from a supplier's parts list (issue 29, item 5).
# The engine of Dataset A (hojjatkarami/NVHteam, InputParameters.m, as in nvhteam_6dof.yaml:
# mass, CG, inertia and the three mount points) on a rigid base, with a fourth mount, a lower
# roll restrictor below the engine, ASSUMED (point and baseline rates chosen for this example;
# the source has three mounts). The parts in catalogue_parts.csv are SYNTHETIC (20 parts,
# made for this example: not a real supplier's list).
name: catalogue_4mount
description: Dataset A engine on four mounts, each picked from a 20-part catalogue.

bodies:
  engine:
    mass_kg: 122.922
    cg_mm: [-807.342, -153.998, 312.416]
    inertia_kg_m2:
      - [5.163, 0.301, -0.368]
      - [0.301, 3.458, 0.222]
      - [-0.368, 0.222, 4.431]
    crank_axis: [0, 1, 0]

elements:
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
  mount_4:                         # ASSUMED: a lower roll restrictor
    body: engine
    point_mm: [-700.0, -150.0, 60.0]
    rates_n_per_mm: [60, 60, 60]

damping:
  loss_factor: 0.01

excitation:
  idle_rpm: 1000
  order: 2
  harmonics:
    - order: 2
      moment_n_m: [0, 70, 0]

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
  limits:   # ASSUMED, as nvhteam_6dof.yaml's (free travel before the snubbers)
    - {element: mount_1, axis: u, limit_mm: 8}
    - {element: mount_1, axis: v, limit_mm: 8}
    - {element: mount_1, axis: w, limit_mm: 10}
    - {element: mount_2, axis: u, limit_mm: 8}
    - {element: mount_2, axis: v, limit_mm: 8}
    - {element: mount_2, axis: w, limit_mm: 10}
    - {element: mount_3, axis: u, limit_mm: 8}
    - {element: mount_3, axis: v, limit_mm: 8}
    - {element: mount_3, axis: w, limit_mm: 10}
    - {element: mount_4, axis: w, limit_mm: 10}

# Every element of design.variables picks one part of the catalogue (all three axes declared;
# a part is a candidate where its rates lie within the bounds). Objective: stay close to the
# baseline rates, plus cost_weight × the parts' total cost.
design:
  catalogue:
    file: catalogue_parts.csv
    cost_weight: 0.002
  variables:
    - {element: mount_1, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_1, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_1, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_2, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_2, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_2, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_3, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_3, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_3, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_4, axis: u, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_4, axis: v, lower_n_per_mm: 20, upper_n_per_mm: 400}
    - {element: mount_4, axis: w, lower_n_per_mm: 20, upper_n_per_mm: 400}
  constraints:
    windows:
      - {mode: engine.z, lo_hz: 9.0, hi_hz: 11.0}
      - {mode: engine.rx, lo_hz: 12.0, hi_hz: 15.0}
      - {mode: engine.rz, lo_hz: 0.0, hi_hz: 18.0}
  objective: {rate_deviation: 1.0}
