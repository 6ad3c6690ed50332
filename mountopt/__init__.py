"""mountopt: the command-line application over `model` (physics) and `optim` (solvers)."""
