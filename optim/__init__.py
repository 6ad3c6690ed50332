"""Design optimisation of mount systems. One module per formulation:

- `optim.design`: the declared design problem as typed objects (variables, links, tracked modes,
  constraints) shared by every formulation;
- `optim.verify`: independent re-evaluation of any design with the plain numpy model;
- `optim.cases`: the side cases of bands and separations and their Weyl screen (solve, check);
- `optim.ipopt`: CasADi + IPOPT (eigenpairs as variables, exact derivatives);
- `optim.convex`: cvxpy + Clarabel LMI relaxation (certified feasibility, tightest bounds).

Every formulation returns `optim.result.Result` with a status from `optim.result.Status`.
Heavy backends (casadi, cvxpy) are imported inside the functions that use them.
"""
