"""Argument checks of the public API (`mountopt.sweep(steps=…)`, `robust(samples=…)`, …).

A wrong type is a TypeError naming the argument (`steps=2.5` is not rounded, `samples=True`
is not 1); a value of the right type out of its range is a ProblemError (a ValueError) naming
it, reported against `source` as the command line reports its flags. The command line parses
its flags to the right types first, so only the ranges apply there.
"""

from __future__ import annotations

import math
import numbers

from mountopt.model.problem import ProblemError

API_OPTIONS = "(options)"  # the source an invalid keyword argument is reported against

# Sizes that would run for hours or exhaust memory long before they finish; the defaults are
# far below (pareto 30 points, solve 16 starts, compare 50 × 10, sweep 50 scales).
MAX_PARETO_POINTS = 200  # two IPOPT solves per point
MAX_STARTS = 256  # starts per side case, in up to 4 cases
MAX_DE_MAXITER = 10_000  # differential evolution generations
MAX_DE_POPSIZE = 200  # × the number of variables, per generation
MAX_SWEEP_STEPS = 10_000  # ~3 ms of CPU each on the paper case: 10 000 is half a minute


def whole(name: str, value, lo: int | None = None, hi: int | None = None, *,
          source: str = API_OPTIONS) -> int:
    """`value` as an int within [lo, hi]: TypeError unless it is a whole number (an int or a
    numpy integer, not a bool or a float), ProblemError when out of range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}={value!r}: expected a whole number (int), got "
                        f"{type(value).__name__}")
    value = int(value)
    _in_range(name, value, lo, hi, source, "an integer")
    return value


def real(name: str, value, lo: float | None = None, hi: float | None = None, *,
         source: str = API_OPTIONS) -> float:
    """`value` as a finite float within [lo, hi], as `whole`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}={value!r}: expected a number (int or float), got "
                        f"{type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ProblemError(source, name, value, "expected a finite number")
    _in_range(name, value, lo, hi, source, "a number")
    return value


def flag(name: str, value) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"{name}={value!r}: expected True or False, got "
                        f"{type(value).__name__}")
    return value


def names(name: str, value) -> str | None:
    """A comma list of names (`sweep(rates=…)`): None, a str, or a list/tuple of str."""
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return ",".join(value)
    raise TypeError(f"{name}={value!r}: expected a comma list (str) or a list of str, got "
                    f"{type(value).__name__}")


def _in_range(name, value, lo, hi, source, kind) -> None:
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        expected = (f"expected {kind} from {lo} to {hi}" if lo is not None and hi is not None
                    else f"expected {kind} >= {lo}" if lo is not None
                    else f"expected {kind} <= {hi}")
        raise ProblemError(source, name, value, expected)
