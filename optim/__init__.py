"""Design optimisation of mount systems. One module per formulation:

- `optim.design`: the declared design problem as typed objects (variables, links, tracked modes,
  constraints) shared by every formulation;
- `optim.verify`: independent re-evaluation of any design with the plain numpy model;
- `optim.cases`: the side cases of bands and separations, and the eigenvalue screen that proves
  a rate box infeasible (solve, check);
- `optim.feasibility`: check's verdict (a design's checks, the proofs, no contradiction);
- `optim.case_driver`: solves every side case with a backend, verifies, keeps the best;
- `optim.ipopt`: the CasADi + IPOPT formulation (eigenpairs as variables), with its closed-form
  derivatives in `optim.ipopt_derivatives`;
- `optim.scipy_nlp`: SLSQP / trust-constr backends of the same formulation;
- `optim.convex`: cvxpy + Clarabel LMI relaxation (certified feasibility, tightest bounds), on
  the rigid-base model of `optim.rigid_base`, its certificates re-checked by
  `optim.certificate`.

Every formulation returns `optim.result.Result` with a status from `optim.result.Status`.
Heavy backends (casadi, cvxpy) are imported inside the functions that use them.
"""
