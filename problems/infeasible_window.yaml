# A certified-infeasible design problem: dataset A's engine and mounts with a frequency window
# too narrow for its inertia spread and mount layout.
# Provenance of the model data: public repository hojjatkarami/NVHteam, file InputParameters.m
# (an early commit; Sharif University / SAIPA), as transcribed in shared/reference/datasets.md
# (Dataset A) -- the same engine and mounts as problems/nvhteam_6dof.yaml, rigid base.
# Baseline (datasets.md, computed): 7.4515, 7.9442, 9.4101, 11.9821, 16.7923, 22.5776 Hz.
#
# The design problem is made up for the test of `mountopt check`: all nine mount rates free in
# 30-400 N/mm (the datasets.md practitioner range for small-car mounts is 26-480 N/mm), and
# every engine mode asked to lie in 9-20 Hz (a ratio of 2.22). With every mode identified by
# its dominant DOF and every DOF windowed alike, "each mode in its window" is exactly "all six
# modes in [9, 20] Hz", i.e. K - a M >= 0 and b M - K >= 0, and no rates in the box achieve it:
# the rotational modes cannot be brought down to the translational ones within the box. (The
# relaxation finds the narrowest window with a 9 Hz floor to be about 9-21.9 Hz.) `mountopt
# check` reports it infeasible with a Farkas certificate checked in numpy (exit 3); `mountopt
# solve` stops on the same certificate.
name: infeasible_window
description: >-
  Dataset A engine on three mounts (rigid base) with every engine mode asked into 9-20 Hz:
  infeasible within 30-400 N/mm per rate (certified by the convex relaxation).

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

excitation:
  idle_rpm: 1000
  order: 2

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
  constraints:
    windows:
      - {mode: engine.x, lo_hz: 9, hi_hz: 20}
      - {mode: engine.y, lo_hz: 9, hi_hz: 20}
      - {mode: engine.z, lo_hz: 9, hi_hz: 20}
      - {mode: engine.rx, lo_hz: 9, hi_hz: 20}
      - {mode: engine.ry, lo_hz: 9, hi_hz: 20}
      - {mode: engine.rz, lo_hz: 9, hi_hz: 20}
  objective:
    rate_deviation: 1.0
