"""The independent yardstick that judges `mountopt solve`: a plain multistart SLSQP.

    python tests/bench/yardstick.py problems/paper_16dof.yaml [--release] [--starts 30]
                                    [--seed 0] [--json OUT]

What it is (issues 23 and 28), and on purpose nothing more:
- variables: the log of the declared design rates (N/m), nothing else. Geometry variables
  (design.positions / design.angles), when a problem has them, stay at their baseline.
- starts: the declared start, then N − 1 points uniform in the log box (numpy
  `default_rng(seed)`).
- each start: scipy.optimize.minimize(method="SLSQP") with scipy's finite-difference
  gradients, the rate box as bounds, every constraint margin as an inequality (≥ 0), each
  margin divided by max(|limit|, 1) as the verification tolerance scales it.
- objective and constraints: the package's numpy evaluation only (`optim.objective`,
  `optim.verify`), never its solvers (no CasADi, IPOPT, relaxation or multistart code).
- every start's end point (clipped to the box) is re-verified: the declared constraints by
  `optim.verify.verify(dp, k).satisfied`, the box by `optim.verify.bound_checks`; the best
  verified design is returned.

`--release` solves the release statement of issue 28 with its own evaluator written here
(independent of the package's future band objective): objective = the band-worst DSR over
800–900 rpm on a 1-rpm grid (RSS over orders, `model.response.sweep`), divided by the
baseline's band-worst; constraints = the file's declared ones, plus every rubber mount's
(element kind `mount`) rate ratio max/min over its three axes ≤ 10, every static load case's
(torque_1st_gear left out) deflection of every mount axis ≤ 15 mm and rotation of every body
≤ 5°. The verified objective of each end point is the band-worst on a 0.1-rpm grid.

Not collected by pytest (tests/bench is ignored). The machine is shared: timings are noisy.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the CLI: small matrices, no BLAS threads

import numpy as np  # noqa: E402  (after the BLAS thread settings)

DEFAULT_STARTS = 30
DEFAULT_SEED = 0
SLSQP_OPTIONS = {"maxiter": 200, "ftol": 1e-10}
BAND_PAD_MARGIN = 1.0  # a body mode that is no longer the body's: no band check (as verify)
FAILED_MARGIN = -1.0  # an unidentified mode (NaN value) or a failed evaluation

# the release statement (issue 28)
RELEASE_RPM = (800.0, 900.0)
RELEASE_GRID_RPM = 1.0  # search grid
RELEASE_VERIFY_GRID_RPM = 0.1  # the grid the reported band-worst is taken on
RATE_RATIO_MAX = 10.0
DEFLECTION_MAX_MM = 15.0
ROTATION_MAX_DEG = 5.0
RELEASE_EXCLUDED_CASES = ("torque_1st_gear",)


# ------------------------------------------------------------------------------ results


@dataclass
class StartResult:
    index: int
    objective: float | None  # verified objective of the end point, None if not verified
    raw_objective: float  # the search objective at the end point
    max_violation: float  # largest scaled violation at the end point (0 when feasible)
    slsqp_status: int
    slsqp_message: str
    iterations: int

    @property
    def verified(self) -> bool:
        return self.objective is not None


@dataclass
class YardstickResult:
    problem: str
    statement: str  # "declared" | "release"
    objective: float | None  # best verified objective (None: no start ended verified)
    rates_n_per_mm: dict[str, float]  # of the best verified design, by 'element.axis'
    feasible_starts: int
    starts: int
    start_objectives: list[float | None]
    wall_s: float
    cpu_s: float  # process CPU time (less sensitive to the other load on a shared machine)
    evaluations: int  # distinct model evaluations (the finite differences included)
    calls: int  # objective + constraint calls SLSQP made (cached by point)
    seed: int
    details: dict = field(default_factory=dict)
    k: np.ndarray | None = field(default=None, repr=False)  # best design, N/m

    @property
    def found(self) -> bool:
        return self.objective is not None

    def to_dict(self) -> dict:
        out = asdict(self)
        out["k"] = None if self.k is None else [float(x) for x in self.k]
        return out


# -------------------------------------------------------------------------- evaluation


@dataclass
class Point:
    """One design evaluated: the search objective, the scaled margins (≥ 0 met) and whether
    the numpy verification accepts it."""

    objective: float
    margins: np.ndarray
    satisfied: bool


def scaled(check) -> float:
    """A check's margin relative to its limit, as the verification tolerance scales it."""
    m = check.margin / max(abs(check.limit), 1.0)
    return FAILED_MARGIN if not math.isfinite(m) else float(m)


class Evaluator:
    """Objective and constraints of one statement at a design, cached by the point (SLSQP asks
    for the objective and the constraints at the same points)."""

    def __init__(self, dp, statement: str = "declared"):
        from mountopt.optim.constraints import Band, declared_constraints
        from mountopt.optim.objective import objective_refs

        self.dp, self.statement = dp, statement
        constraints = declared_constraints(dp)
        self.bands = [c for c in constraints if isinstance(c, Band)]
        self.others = [c for c in constraints if not isinstance(c, Band)]
        self.n_modes = dp.system.n
        self.tol = dp.spec.solver.verify_tol
        self.cache: dict[bytes, Point] = {}
        self.calls = 0
        self.n_other = None
        if statement == "declared":
            self.refs = objective_refs(dp)
        elif statement == "release":
            self.release = ReleaseStatement(dp)
        else:
            raise ValueError(f"statement {statement!r}: expected 'declared' or 'release'")

    @property
    def evaluations(self) -> int:
        return len(self.cache)

    def rates(self, x) -> np.ndarray:
        lo, hi = self.dp.lower, self.dp.upper
        return np.clip(np.exp(np.asarray(x, dtype=float)), lo, hi)

    def point(self, x) -> Point:
        self.calls += 1
        key = np.asarray(x, dtype=float).tobytes()
        p = self.cache.get(key)
        if p is None:
            p = self.cache[key] = self._evaluate(self.rates(x))
        return p

    def objective(self, x) -> float:
        return self.point(x).objective

    def margins(self, x) -> np.ndarray:
        return self.point(x).margins

    def _evaluate(self, k) -> Point:
        from mountopt.optim.verify import verify

        others = verify(self.dp, k, constraints=self.others)
        bands = verify(self.dp, k, constraints=self.bands, modes=others.modes)
        margins = [scaled(c) for c in others.checks]
        if self.n_other is None:
            self.n_other = len(margins)
        if len(margins) != self.n_other:
            raise RuntimeError(f"the declared constraints gave {len(margins)} checks here and "
                               f"{self.n_other} at the first point: the yardstick needs one "
                               "check per non-band constraint")
        margins += self._band_margins(bands)
        satisfied = others.satisfied and bands.satisfied
        if self.statement == "declared":
            from mountopt.optim.objective import objective_terms, weighted_objective

            value = weighted_objective(self.dp, objective_terms(self.dp, k), self.refs)
        else:
            extra = self.release.constraints(k)
            margins += [m for m, _ in extra]
            satisfied = satisfied and all(ok for _, ok in extra)
            value = self.release.objective(k)
        return Point(float(value), np.array(margins), bool(satisfied))

    def _band_margins(self, verification) -> list[float]:
        """Per band, one margin per mode index (modes sorted by frequency): the band's check
        for a mode of the body, BAND_PAD_MARGIN for any other mode (verify checks only the
        body's modes). A fixed length, whichever modes are the body's at this design."""
        from mountopt.optim.design import body_modes

        js = body_modes(verification.modes, self.dp.body)
        checks, n = verification.checks, self.n_modes
        if len(checks) != len(js) * len(self.bands):
            raise RuntimeError(f"{len(checks)} band checks for {len(js)} body modes and "
                               f"{len(self.bands)} bands: expected one per body mode and band")
        out = []
        for b in range(len(self.bands)):
            row = [BAND_PAD_MARGIN] * n
            for j, c in zip(js, checks[b * len(js):(b + 1) * len(js)], strict=True):
                row[j] = scaled(c)
            out += row
        return out

    def verified_objective(self, k) -> float | None:
        """The end point judged from scratch: every declared constraint by `verify` (all at
        once, as `check` does), the box, and (release) the extra limits; its objective (the
        release band-worst on the fine grid)."""
        from mountopt.optim.objective import objective_terms, weighted_objective
        from mountopt.optim.verify import bound_checks, verify

        ok = verify(self.dp, k).satisfied and all(c.satisfied for c in bound_checks(self.dp, k))
        if self.statement == "declared":
            return weighted_objective(self.dp, objective_terms(self.dp, k), self.refs) \
                if ok else None
        ok = ok and all(good for _, good in self.release.constraints(k))
        return self.release.objective(k, fine=True) if ok else None


class ReleaseStatement:
    """Issue 28's release statement, evaluated here with the plain model functions (not the
    package's band objective, so it can judge it)."""

    def __init__(self, dp):
        self.dp = dp
        self.tol = dp.spec.solver.verify_tol
        if dp.problem.spec.dsr is None or dp.problem.spec.excitation is None:
            raise SystemExit("--release needs `dsr:` and `excitation:` sections")
        self.grid = rpm_grid(RELEASE_RPM, RELEASE_GRID_RPM)
        self.fine = rpm_grid(RELEASE_RPM, RELEASE_VERIFY_GRID_RPM)
        self.mounts = [i for i, e in enumerate(dp.system.elements) if e.kind == "mount"]
        lc = dp.problem.spec.load_cases
        self.cases = [c for c in (lc.cases if lc else {}) if c not in RELEASE_EXCLUDED_CASES]
        self.base = self.band_worst(dp.baseline, self.grid)
        self.base_fine = self.band_worst(dp.baseline, self.fine)

    def problem_at(self, k):
        from mountopt.optim.verify import design_problem_at

        return design_problem_at(self.dp, k)

    def band_worst(self, k, grid) -> float:
        """Largest DSR acceleration (mm/s², RSS over orders) on the rpm grid."""
        from mountopt.model.response import sweep

        s = sweep(self.problem_at(k), rpm=grid)
        a = s.get("direct_dsr_acceleration_mm_s2", s["dsr_acceleration_mm_s2"])
        return float(np.max(a))

    def band_worst_at(self, k, grid) -> tuple[float, float]:
        from mountopt.model.response import sweep

        s = sweep(self.problem_at(k), rpm=grid)
        a = np.asarray(s.get("direct_dsr_acceleration_mm_s2", s["dsr_acceleration_mm_s2"]))
        j = int(np.argmax(a))
        return float(a[j]), float(grid[j])

    def objective(self, k, fine: bool = False) -> float:
        if fine:
            return self.band_worst(k, self.fine) / self.base_fine
        return self.band_worst(k, self.grid) / self.base

    def constraints(self, k) -> list[tuple[float, bool]]:
        """(scaled margin, met within the verification tolerance) of every extra limit."""
        out = []
        rates = self.dp.rates(k)
        for i in self.mounts:
            r = rates[self.dp.system.elements[i].name]
            for a in range(3):
                for b in range(3):
                    if a != b:  # log form: linear in the search variables
                        ratio = math.log(r[a] / r[b])
                        out.append(((math.log(RATE_RATIO_MAX) - ratio) / math.log(RATE_RATIO_MAX),
                                    r[a] / r[b] <= RATE_RATIO_MAX * (1 + self.tol)))
        defl, rot = self.static(k)
        for d in defl:
            out.append(((DEFLECTION_MAX_MM - d) / DEFLECTION_MAX_MM,
                        d <= DEFLECTION_MAX_MM * (1 + self.tol)))
        for t in rot:
            out.append(((ROTATION_MAX_DEG - t) / ROTATION_MAX_DEG,
                        t <= ROTATION_MAX_DEG * (1 + self.tol)))
        return out

    def static(self, k) -> tuple[list[float], list[float]]:
        """|deflection| (mm) of every mount axis and rotation (deg) of every body, per load
        case in the release statement."""
        from mountopt.model.loads import element_deflections, static_solve

        problem = self.problem_at(k)
        system = problem.system
        u_cases = static_solve(problem)
        names = [system.elements[i].name for i in self.mounts]
        defl, rot = [], []
        for case in self.cases:
            u = u_cases[case]
            d = element_deflections(system, u)
            defl += [1e3 * abs(float(x)) for n in names for x in d[n]]
            rot += [math.degrees(float(np.linalg.norm(g[3:] @ u)))
                    for g in system.placement.values()]
        return defl, rot

    def summary(self, k) -> dict:
        worst, at = self.band_worst_at(k, self.fine)
        base, base_at = self.band_worst_at(self.dp.baseline, self.fine)
        rates = self.dp.rates(k)
        ratios = {self.dp.system.elements[i].name:
                  float(max(rates[self.dp.system.elements[i].name])
                        / min(rates[self.dp.system.elements[i].name])) for i in self.mounts}
        defl, rot = self.static(k)
        return {"band_rpm": list(RELEASE_RPM), "band_worst_mm_s2": worst, "band_worst_rpm": at,
                "baseline_band_worst_mm_s2": base, "baseline_band_worst_rpm": base_at,
                "improvement_x": base / worst if worst > 0 else math.inf,
                "rate_ratio_max": ratios, "largest_deflection_mm": max(defl, default=0.0),
                "largest_rotation_deg": max(rot, default=0.0), "load_cases": self.cases}


def cpu_time() -> float:
    """CPU seconds of this process and its waited-for children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def rpm_grid(band: tuple[float, float], step: float) -> np.ndarray:
    n = int(math.ceil((band[1] - band[0]) / step)) + 1
    return np.linspace(band[0], band[1], n)  # spacing ≤ step, both ends included


# ------------------------------------------------------------------------------ search


def log_starts(dp, n: int, seed: int) -> np.ndarray:
    """(n, nv): the declared start, then n − 1 points uniform in the log box."""
    lo, hi = np.log(dp.lower), np.log(dp.upper)
    rng = np.random.default_rng(seed)
    rand = rng.uniform(lo, hi, size=(max(n - 1, 0), len(lo)))
    return np.vstack([np.log(dp.start)[None], rand])[:n]


def run(problem, *, starts: int = DEFAULT_STARTS, seed: int = DEFAULT_SEED,
        statement: str = "declared", name: str | None = None,
        options: dict | None = None, progress=None) -> YardstickResult:
    """Multistart SLSQP on `problem` (a Problem or anything `mountopt.load` takes).
    progress(start_result, elapsed_s, best) is called after each start."""
    from mountopt.optim.design import design_problem
    from scipy.optimize import minimize

    import mountopt

    t0, c0 = time.perf_counter(), cpu_time()
    problem = problem if isinstance(problem, mountopt.Problem) else mountopt.load(problem)
    dp = design_problem(problem)
    ev = Evaluator(dp, statement)
    lo, hi = np.log(dp.lower), np.log(dp.upper)
    bounds = list(zip(lo, hi, strict=True))
    cons = [{"type": "ineq", "fun": ev.margins}]
    per_start = []
    best_k, best = None, None
    for i, x0 in enumerate(log_starts(dp, starts, seed)):
        res = minimize(ev.objective, x0, method="SLSQP", bounds=bounds, constraints=cons,
                       options=options or SLSQP_OPTIONS)
        x = np.clip(res.x, lo, hi)
        k = ev.rates(x)
        p = ev.point(x)
        obj = ev.verified_objective(k)
        violation = float(max(0.0, -float(np.min(p.margins, initial=0.0))))
        per_start.append(StartResult(i, obj, p.objective, violation, int(res.status),
                                     str(res.message), int(res.nit)))
        if obj is not None and (best is None or obj < best):
            best, best_k = obj, k
        if progress is not None:
            progress(per_start[-1], time.perf_counter() - t0, best)
    wall, cpu = time.perf_counter() - t0, cpu_time() - c0
    details = {"geometry_variables_at_baseline": [g.name for g in dp.geometry],
               "slsqp_options": options or SLSQP_OPTIONS,
               "per_start": [asdict(s) for s in per_start]}
    if best_k is not None:
        details["modes"] = mode_sides(dp, best_k)
        if statement == "release":
            details["release"] = ev.release.summary(best_k)
    return YardstickResult(
        problem=name or problem.spec.name, statement=statement, objective=best,
        rates_n_per_mm=dp.variables_n_per_mm(best_k) if best_k is not None else {},
        feasible_starts=sum(s.verified for s in per_start), starts=len(per_start),
        start_objectives=[s.objective for s in per_start], wall_s=wall, cpu_s=cpu,
        evaluations=ev.evaluations, calls=ev.calls, seed=seed, details=details, k=best_k)


def mode_sides(dp, k) -> dict:
    """The body's modes at k (Hz) and, per declared band, how many lie below / above it."""
    from mountopt.optim.constraints import Band, declared_constraints
    from mountopt.optim.design import body_modes
    from mountopt.optim.verify import verify

    v = verify(dp, k)
    f = v.modes.frequencies_hz
    js = body_modes(v.modes, dp.body)
    out = {"body_modes": [[j + 1, v.modes.names[j], float(f[j])] for j in js], "bands": []}
    for b in (c for c in declared_constraints(dp) if isinstance(c, Band)):
        mid = 0.5 * (b.lo_hz + b.hi_hz)  # the side a mode is on (it may sit on an edge)
        out["bands"].append({"band_hz": [b.lo_hz, b.hi_hz],
                             "below": int(sum(f[j] < mid for j in js)),
                             "above": int(sum(f[j] >= mid for j in js))})
    return out


# --------------------------------------------------------------------------------- CLI


def print_progress(s: StartResult, elapsed: float, best: float | None) -> None:
    obj = "-" if s.objective is None else f"{s.objective:.7g}"
    print(f"  start {s.index:2}: verified objective {obj}  ({s.slsqp_message}, "
          f"{s.iterations} it)  best so far {'-' if best is None else f'{best:.7g}'}  "
          f"{elapsed:.0f} s", flush=True)


def print_result(r: YardstickResult) -> None:
    print(f"yardstick: {r.problem} ({r.statement} statement), {r.starts} SLSQP starts, "
          f"seed {r.seed}")
    if not r.found:
        print(f"  no start ended verified-feasible; wall {r.wall_s:.1f} s, "
              f"{r.evaluations} evaluations")
        return
    objs = sorted(o for o in r.start_objectives if o is not None)
    print(f"  best verified objective {r.objective:.7g}   feasible starts {r.feasible_starts}/"
          f"{r.starts}   wall {r.wall_s:.1f} s (CPU {r.cpu_s:.1f} s)   evaluations {r.evaluations} "
          f"(calls {r.calls})")
    print("  verified start objectives (sorted): " + ", ".join(f"{o:.5g}" for o in objs))
    within = sum(o <= r.objective * 1.01 for o in objs)
    print(f"  starts within 1 % of the best: {within}")
    print("  rates N/mm: " + ", ".join(f"{n} {v:.4g}" for n, v in r.rates_n_per_mm.items()))
    modes = r.details.get("modes", {})
    print("  body modes Hz: " + ", ".join(f"{j} {n} {f:.3f}"
                                         for j, n, f in modes.get("body_modes", [])))
    for b in modes.get("bands", []):
        print(f"  band ({b['band_hz'][0]:.3f}, {b['band_hz'][1]:.3f}) Hz: {b['below']} below, "
              f"{b['above']} above")
    rel = r.details.get("release")
    if rel:
        print(f"  band-worst DSR {rel['band_worst_mm_s2']:.4g} mm/s² at {rel['band_worst_rpm']:.1f}"
              f" rpm (baseline {rel['baseline_band_worst_mm_s2']:.4g} at "
              f"{rel['baseline_band_worst_rpm']:.1f} rpm; {rel['improvement_x']:.1f}× better), "
              f"0.1-rpm grid")
        print("  rate ratio max/min: " + ", ".join(f"{n} {v:.2f}"
                                                  for n, v in rel["rate_ratio_max"].items()))
        print(f"  largest deflection {rel['largest_deflection_mm']:.2f} mm, largest rotation "
              f"{rel['largest_rotation_deg']:.2f}° over {', '.join(rel['load_cases'])}")
    if r.details.get("geometry_variables_at_baseline"):
        print("  geometry variables kept at baseline: "
              + ", ".join(r.details["geometry_variables_at_baseline"]))


def write_design(file, k, out) -> None:
    """The problem file with only the rates changed to k (N/m), by the package's writer."""
    from mountopt.optim.design import design_problem

    import mountopt

    problem = mountopt.load(file)
    mountopt.Design.of(design_problem(problem), k).write(out, problem,
                                                         header="yardstick.py best design")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--release", action="store_true", help="issue 28's release statement")
    ap.add_argument("--starts", type=int, default=DEFAULT_STARTS)
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--maxiter", type=int, default=SLSQP_OPTIONS["maxiter"],
                    help="SLSQP iterations per start")
    ap.add_argument("--json", metavar="OUT", help="write the result as JSON")
    ap.add_argument("--design-out", metavar="FILE",
                    help="write the best design as a problem file (for `mountopt check "
                         "--design FILE`)")
    args = ap.parse_args(argv)
    print(f"load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min) at start")
    r = run(args.file, starts=args.starts, seed=args.seed,
            statement="release" if args.release else "declared", name=args.file,
            options={**SLSQP_OPTIONS, "maxiter": args.maxiter}, progress=print_progress)
    print_result(r)
    print(f"load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min) at end")
    if args.design_out and r.k is not None:
        write_design(args.file, r.k, args.design_out)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(r.to_dict(), fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
