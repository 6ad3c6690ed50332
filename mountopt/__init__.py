"""mountopt: design engine-mount systems, from Python or the command line.

    import mountopt
    problem = mountopt.load("problems/paper_16dof.yaml")   # a path, YAML text or a dict
    mountopt.modes(problem).frequencies_hz
    result = mountopt.solve(problem)                       # relaxation first, then IPOPT
    result.status, result.verified, result.objective
    better = problem.with_design(result.design)            # a Problem again
    result.design.write("design.yaml", problem)            # your file, only the design changed

Each function takes a Problem or anything `load` takes, does what its command does
(`mountopt modes`, `respond`, `check`, `robust`, `solve`, `compare`, `sweep`, `pareto`,
`calibrate`), with
the same
policy and the same numpy verification, and returns a frozen dataclass whose `to_dict()` is
the command's `--json` payload and whose `from_dict` reads one back. The physics is in
`mountopt.model`, the solvers in `mountopt.optim`. Names are imported on first use, so
`mountopt --help` stays fast.
"""

from __future__ import annotations

import importlib
from pathlib import Path


def _checkout_root() -> Path | None:
    """The repository root when this package is the checkout's mountopt/ folder, else None.

    The checkout keeps model/ and optim/ beside mountopt/ (installed as mountopt.model and
    mountopt.optim via package-dir). Python run from the repository root (`python -c`, `-m`,
    the service's workers) finds this folder before the installed package, and without this
    mountopt.model would not exist. The installed package has model/ inside it, so nothing
    changes there; a folder with a stray model/ beside a mountopt/ is not a checkout unless
    its pyproject.toml names this project.
    """
    here = Path(__file__).resolve().parent
    root = here.parent
    if (here / "model").is_dir():
        return None
    if not all((root / name / "__init__.py").is_file() for name in ("model", "optim")):
        return None
    try:
        project = (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return None
    return root if 'name = "mountopt"' in project else None


_ROOT = _checkout_root()
if _ROOT is not None:
    # After this folder: mountopt.X is mountopt/X first, so only model and optim (which
    # mountopt/ does not have) resolve in the root.
    __path__.append(str(_ROOT))  # noqa: F821 - set by the import system for a package

_EXPORTS = {
    "load": "mountopt.analysis",
    "load_variants": "mountopt.analysis",
    "VariantSolveResult": "mountopt.variant_solve",
    "modes": "mountopt.analysis",
    "respond": "mountopt.analysis",
    "check": "mountopt.analysis",
    "robust": "mountopt.analysis",
    "unit_warnings": "mountopt.analysis",
    "calibrate": "mountopt.calibration",
    "solve": "mountopt.design_search",
    "compare": "mountopt.design_search",
    "sweep": "mountopt.design_search",
    "pareto": "mountopt.design_search",
    "Design": "mountopt.design",
    "Problem": "mountopt.model.problem",
    "ProblemError": "mountopt.model.problem",
    "ProblemErrors": "mountopt.model.problem",
    "Status": "mountopt.optim.result",
    "Verdict": "mountopt.optim.feasibility",
    "ModesResult": "mountopt.results",
    "ResponseResult": "mountopt.results",
    "CheckResult": "mountopt.results",
    "SolveResult": "mountopt.results",
    "CompareResult": "mountopt.results",
    "SweepResult": "mountopt.results",
    "ParetoResult": "mountopt.results",
    "RobustResult": "mountopt.results",
    "CalibrationResult": "mountopt.results",
    "CatalogueResult": "mountopt.optim.catalogue_search",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mountopt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # imported once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
