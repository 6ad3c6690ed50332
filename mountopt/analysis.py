"""The analyses of one design: `load`, `modes`, `respond`, `check` of the public API.

Each does what its command does and returns the typed result whose `to_dict()` is the
command's `--json` payload; the commands (mountopt/cmd_*.py) call these and only print and
write files. Nothing here prints: warnings a command shows on stderr are returned (e.g.
`unit_warnings`, each load case's `linear_range_warnings`).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from mountopt import report
from mountopt.cli import EXIT_INFEASIBLE, EXIT_NOT_MET, EXIT_OK
from mountopt.model.problem import Problem, from_dict, load_problem, parse_yaml
from mountopt.results import CheckResult, ModesResult, ResponseResult, RobustResult, plain


def load(source, file: str | None = None, variant: str | None = None) -> Problem:
    """A problem, validated whole (its `design:` section too), from a path (str or Path), the
    YAML text of a problem file, or the same data as a dict. `file` names the source in error
    messages when it is text or a dict; `variant` picks one of a file with `variants:`
    (`load_variants` gives them all). Invalid input raises `ProblemError` (or
    `ProblemErrors`), whose message names the file, the key, the value and what was expected."""
    if isinstance(source, dict):
        problem = from_dict(source, file or "<dict>", variant)
    elif isinstance(source, str) and _is_text(source):
        problem = from_dict(parse_yaml(source, file or "<text>"), file or "<text>", variant)
    elif isinstance(source, (str, Path)):
        problem = load_problem(source, variant)
    else:
        raise TypeError(f"mountopt.load: {type(source).__name__} given; expected the path of "
                        "a problem file (str or Path), its YAML text, or the same as a dict")
    if problem.variant is not None:
        _check_design_section(problem, str(problem.path), f"variant {problem.variant}")
    elif problem.spec.design is not None:
        from mountopt.optim.constraints import declared_constraints
        from mountopt.optim.design import design_problem

        declared_constraints(design_problem(problem, validate_only=True))
    return problem


def load_variants(source, file: str | None = None):
    """Every variant of a file with `variants:` (`model.variants.VariantSet`), each validated
    whole as `load` validates a problem (its `design:` section too): a path, YAML text or a
    dict, as `load` takes."""
    from mountopt.model.problem import STDIN, read_yaml, source_label
    from mountopt.model.variants import load_variants as variants_of

    if isinstance(source, dict):
        data, file, path = source, file or "<dict>", Path(file or "<dict>")
    elif isinstance(source, str) and _is_text(source):
        file = file or "<text>"
        data, path = parse_yaml(source, file), Path(file)
    elif isinstance(source, (str, Path)):
        path = Path(source)
        data, file = read_yaml(path), source_label(path)
    else:
        raise TypeError(f"mountopt.load_variants: {type(source).__name__} given; expected a "
                        "path, YAML text or a dict")
    if "variants" not in data:
        from mountopt.model.problem import ProblemError

        raise ProblemError(file, "variants", "(missing)",
                           "expected a `variants:` list (this file declares one problem)")
    variants = variants_of(data, file, path if str(path) != STDIN else Path(STDIN))
    for i, v in enumerate(variants.variants):
        _check_design_section(v.problem, file, f"variants[{i}] ({v.name})")
    return variants


def _check_design_section(problem: Problem, file: str, where: str) -> None:
    from mountopt.model.problem import ProblemError, ProblemErrors

    if problem.spec.design is None:
        return
    from mountopt.optim.constraints import declared_constraints
    from mountopt.optim.design import design_problem

    try:
        declared_constraints(design_problem(problem, validate_only=True))
    except ProblemErrors as exc:
        raise ProblemErrors([_named(e, file, where) for e in exc.errors]) from None
    except ProblemError as exc:
        raise _named(exc, file, where) from None


def _named(e, file: str, where: str):
    from mountopt.model.problem import ProblemError

    return ProblemError(file, f"{where}: {e.path}", e.value, e.expected)


def as_problem(problem) -> Problem:
    """A Problem as given, else `load(problem)`: every function of the API takes either."""
    return problem if isinstance(problem, Problem) else load(problem)


def _is_text(source: str) -> bool:
    """YAML text rather than a path: more than one line, or a mapping on its one line."""
    return "\n" in source or (":" in source and not Path(source).exists())


def unit_warnings(problem: Problem) -> list[str]:
    """Values that validate but look like a unit slip (metres for mm, kN/mm, radians)."""
    from mountopt.model.plausibility import unit_warnings as warnings

    return list(warnings(problem))


# ------------------------------------------------------------------------------- modes


def excited_body(problem: Problem) -> str | None:
    """The body whose modes get figures and axes: the excited body, else `engine`."""
    ex = problem.spec.excitation
    names = [b.name for b in problem.system.bodies]
    body = ex.body if ex is not None else "engine"
    return body if body in names else None


def modes(problem: Problem) -> ModesResult:
    """Natural frequencies, mode names, KEF, energy per body, mode shapes, the torque-roll
    and elastic axes of the excited body (`mountopt modes`)."""
    from mountopt.model.dynamic_modes import self_consistent_modes
    from mountopt.model.dynamic_rates import has_dynamic
    from mountopt.model.modal import solve_modes

    problem = as_problem(problem)
    ratio, source = report.isolation_ratio(problem.spec)
    body = excited_body(problem)
    nominal_hz = None
    if has_dynamic(problem.system):  # each mode at its own frequency's rates, nominal beside
        sc = self_consistent_modes(problem.system)
        found, nominal_hz = sc.modes, sc.nominal_frequencies_hz
    else:
        found = solve_modes(problem.system)
    rep = report.modes_dict(problem.system, found, problem.excitation_hz,
                            ratio, body or "engine", report.verify_tol(problem.spec),
                            shapes=True, axes_body=body, nominal_hz=nominal_hz)
    rep["isolation_ratio_source"] = source
    return ModesResult.from_dict(plain(rep))


# ----------------------------------------------------------------------------- respond

PARTS = ("harmonic", "load_cases")


class Response(NamedTuple):
    """The result and the full arrays behind it (per-axis forces for the CSV and plots)."""

    result: ResponseResult
    harmonic: tuple | None  # (idle, sweep, resonances) as model.response returns them
    missing: dict[str, str]  # part → why it did not run


def missing_parts(spec) -> dict[str, str]:
    """part → why the file does not support it (the sections it lacks)."""
    out = {}
    if spec.excitation is None or (spec.excitation.engine is None
                                   and not spec.excitation.harmonics):
        what = ("no `excitation` section" if spec.excitation is None else
                "`excitation` declares no forces (no `engine`, no `harmonics`)")
        out["harmonic"] = (f"{what}: the harmonic response needs the engine's excitation "
                           "forces; a `dsr` point adds the seat-rail acceleration")
    if spec.load_cases is None or not spec.load_cases.cases:
        out["load_cases"] = "no `load_cases` declared"
    return out


def respond(problem: Problem, method: str | None = None) -> ResponseResult:
    """The harmonic response at idle (DSR acceleration, mount forces, rpm sweep) and the static
    load cases, the parts the problem supports (`mountopt respond`). `method` overrides
    damping.method ('auto', 'modal', 'direct')."""
    return response(as_problem(problem), method).result


def response(problem: Problem, method: str | None = None) -> Response:
    """`respond`, with the arrays the command's CSV files and plots need."""
    missing = required_parts(problem)
    # every key present whichever parts run: a part not run has null (harmonic) or [] (load
    # cases, as for a file without them before)
    payload = {"problem": problem.name, "dofs": problem.system.n,
               "parts": {part: part not in missing for part in PARTS},
               "idle": None, "sweep": None, "resonances": None, "load_cases": [], "limits": []}
    harmonic = None
    if "harmonic" not in missing:
        harmonic = _run_harmonic(problem, method)
        payload.update(_harmonic_payload(*harmonic))
    if "load_cases" not in missing:
        from mountopt.model.loads import evaluate_limits, load_case_report

        payload.update(load_cases=load_case_report(problem), limits=evaluate_limits(problem))
    payload["notes"] = ((_harmonic_notes(harmonic[0]) if harmonic else [])
                        + [f"{part} part not run: {why}" for part, why in missing.items()])
    return Response(ResponseResult.from_dict(plain(payload)), harmonic, missing)


def required_parts(problem: Problem) -> dict[str, str]:
    """`missing_parts`, refusing a problem that supports neither part."""
    missing = missing_parts(problem.spec)
    if len(missing) == len(PARTS):
        raise _nothing_to_run(problem)
    return missing


def _nothing_to_run(problem):
    """The error for a file that supports neither part."""
    ex = problem.spec.excitation
    return problem.error("excitation", "(missing)" if ex is None else "(no forces)",
                         "respond needs an `excitation` section with its forces (`engine` or "
                         "`harmonics`; a `dsr` point adds the seat-rail acceleration) or a "
                         "`load_cases` section (the static load cases); this file declares "
                         "neither")


def _run_harmonic(problem, method):
    from mountopt.model.dynamic_modes import system_modes
    from mountopt.model.response import (
        band_resolved_rpm,
        declared_rpm_bands,
        dsr_idle,
        resonances,
        sweep,
    )

    idle = dsr_idle(problem, method=method)
    sw = sweep(problem, rpm=band_resolved_rpm(problem), method=method)
    sw["bands"] = [_band_worst(b, sw) for b in declared_rpm_bands(problem)]
    sw["band_worst"] = _conditions_worst(problem)
    return idle, sw, resonances(problem, system_modes(problem.system))


def _conditions_worst(problem) -> dict | None:
    """The band-worst DSR of the operating conditions (model.conditions), each with its own
    forces: with a `dsr` point and conditions or a dsr_band objective."""
    design = problem.spec.design
    wanted = problem.inputs.conditions or (design is not None and "dsr_band" in design.objective)
    if problem.spec.dsr is None or not wanted:
        return None
    from mountopt.model.conditions import band_worst

    return band_worst(problem).to_dict()


def _band_worst(band, sw) -> dict:
    """A declared band with its sweep points and, with a DSR point, the worst DSR in it."""
    import numpy as np

    rpm = np.asarray(sw["rpm"])
    inside = (rpm >= band.lo) & (rpm <= band.hi)
    out = band.to_dict() | {"points": int(inside.sum())}
    dsr = sw["dsr_acceleration_mm_s2"]
    if dsr is not None and inside.any():
        j = int(np.flatnonzero(inside)[np.argmax(np.asarray(dsr)[inside])])
        out.update(worst_dsr_mm_s2=float(dsr[j]), worst_rpm=float(rpm[j]))
    return out


def order_key(order: float) -> str:
    return f"{order:g}"


def _harmonic_payload(idle, sw, res) -> dict:
    if idle["dsr"] is not None:
        idle = {**idle, "iso2631": iso2631_idle(idle)}
    return {
        "idle": idle,
        "sweep": {
            "rpm": sw["rpm"],
            "orders": sw["orders"],
            "method": sw["method"],
            "dsr_acceleration_mm_s2": sw["dsr_acceleration_mm_s2"],
            "per_order": {order_key(o): v for o, v in sw["per_order"].items()},
            **({"direct_dsr_acceleration_mm_s2": sw["direct_dsr_acceleration_mm_s2"]}
               if "direct_dsr_acceleration_mm_s2" in sw else {}),
            **({"iso2631_weighted_m_s2": iso2631_sweep(sw, idle["dsr"]["direction"])}
               if idle["dsr"] is not None else {}),
            "mount_force_n": {m: (v**2).sum(axis=1) ** 0.5
                              for m, v in sw["mount_force_n"].items()},
            "mount_force_note": "magnitude: root-sum-square over local axes and orders (N)",
            "bands": sw["bands"],
        },
        "band_worst": sw.get("band_worst"),
        "resonances": res,
    }


def iso2631_idle(idle: dict) -> dict:
    """The DSR at idle as ISO 2631-1 weighted r.m.s. acceleration (W_k vertical, W_d
    horizontal), with the comfort reaction it falls in (model.iso2631)."""
    from mountopt.model import iso2631

    name = iso2631.axis_weighting(idle["dsr"]["direction"])
    orders = idle["per_order"]
    amplitude = [reference_order_mm_s2(e) for e in orders]
    frequency = [e["frequency_hz"] for e in orders]
    a_w = float(iso2631.weighted_rms_m_s2(amplitude, frequency, name))
    return {"weighting": name, "weighted_rms_m_s2": a_w, "comfort": iso2631.comfort(a_w),
            "per_order": [{"order": e["order"], "frequency_hz": f,
                           "weighting_factor": float(iso2631.weighting(f, name))}
                          for e, f in zip(orders, frequency, strict=True)],
            "definition": "r.m.s. of the seat-rail acceleration weighted by ISO 2631-1 "
                          f"{name} ({'vertical' if name == 'W_k' else 'horizontal'}): "
                          "√Σ (W(f)·A/√2)² over the orders, A each order's amplitude"}


def reference_order_mm_s2(entry: dict) -> float:
    """An order's DSR amplitude at idle: the direct solve's when both were computed."""
    return entry.get("direct_dsr_acceleration_mm_s2", entry["dsr_acceleration_mm_s2"])


def iso2631_sweep(sw: dict, direction: str):
    """ISO 2631-1 weighted r.m.s. DSR acceleration (m/s²) at each rpm of the sweep."""
    import numpy as np

    from mountopt.model import iso2631, units

    name = iso2631.axis_weighting(direction)
    per_order = sw.get("direct_per_order") or sw["per_order"]
    orders = list(per_order)
    amplitude = np.array([per_order[o] for o in orders])
    frequency = np.array([units.rpm_to_hz(sw["rpm"], o) for o in orders])
    return iso2631.weighted_rms_m_s2(amplitude, frequency, name)


def _harmonic_notes(idle) -> list[str]:
    notes = [f"dsr_acceleration_mm_s2: {idle['definition']}." if idle["dsr"] is not None else
             "No `dsr` section (an engine on a rigid base): no seat-rail acceleration; the "
             "mount forces are the force each mount transmits to the base.",
             "Mount forces: amplitudes (N) in each mount's local axes u, v, w, of the force it "
             "transmits to its `to` body; root-sum-square over orders."]
    if idle["damping"]["undamped"]:
        notes.append("No damping declared (no dampers, loss factors or modal ratio): the "
                     "response is undamped and unbounded at resonance.")
    if idle["reference_method"] != idle["method"]:
        notes.append("Damping is not proportional: the modal values are an approximation; the "
                     "direct solve (direct_*) is the reference.")
    return notes


# ------------------------------------------------------------------------------- check


class CheckInput(NamedTuple):
    """What check evaluates: the design problem and the design, read before any work."""

    dp: object  # optim.design.DesignProblem
    k: object  # rates of the variables, N/m
    geometry: dict | None  # SI
    source: str  # "baseline", "design" or the design file's path


class Checked(NamedTuple):
    """The result and the library objects behind it."""

    result: CheckResult
    dp: object  # optim.design.DesignProblem
    feasibility: object  # optim.feasibility.Feasibility


def check(problem: Problem, design=None, *, solver: str = "clarabel") -> CheckResult:
    """Every declared constraint at the baseline or at `design` (a `Design`, or the path of
    a problem file that is this problem with only its design changed, as `check --design`),
    the eigenvalue screen and the convex relaxation's verdict (`mountopt check`). The
    verdict is a proof only when `result.verdict` is `Verdict.INFEASIBLE`."""
    if not isinstance(solver, str):
        raise TypeError(f"solver={solver!r}: expected 'clarabel' or 'scs' (str), got "
                        f"{type(solver).__name__}")
    return checked(check_input(as_problem(problem), design), solver=solver).result


def check_input(problem: Problem, design=None) -> CheckInput:
    """The design problem and the design to check; a design file whose model differs from
    the problem's is refused here (ProblemError naming the first differing key)."""
    from mountopt.design import Design, design_from_file
    from mountopt.optim.design import design_problem

    dp = design_problem(problem)
    if design is None:
        return CheckInput(dp, dp.baseline, None, "baseline")
    if isinstance(design, Design):
        return _with_parts(CheckInput(dp, *design.vectors(dp), "design"))
    if isinstance(design, (str, Path)):
        return _with_parts(CheckInput(dp, *design_from_file(dp, design), str(design)))
    raise TypeError(f"mountopt.check: design is a {type(design).__name__}; expected a "
                    "mountopt.Design or the path of a design file (str or Path)")


def _with_parts(inp: CheckInput) -> CheckInput:
    """A catalogue problem's design checked with its parts' static ratios and loss factors."""
    cat = inp.dp.problem.catalogue
    if cat is None:
        return inp
    from mountopt.optim.catalogue_search import dp_for_rates

    return inp._replace(dp=dp_for_rates(inp.dp, cat, inp.k))


def checked(inp: CheckInput, *, solver: str = "clarabel") -> Checked:
    from mountopt.optim.feasibility import assess

    dp, k, geometry = inp.dp, inp.k, inp.geometry
    result = assess(dp, k, geometry, solver=solver.upper())
    parts = _catalogue_parts(dp, k)
    buyable = parts is None or None not in parts.values()
    if result.infeasible:
        code = EXIT_INFEASIBLE
    else:
        code = EXIT_OK if result.design_ok and buyable else EXIT_NOT_MET
    payload = {
        "problem": dp.problem.name,
        "file": str(dp.problem.path),
        "design_source": inp.source,
        "design": dp.variables_n_per_mm(k),
        "design_feasible": result.design_ok and buyable,
        "constraints": [c.to_dict() for c in result.checks],
        "max_violation": result.verification.max_violation,
        "verify_tol": dp.spec.solver.verify_tol,
        "verdict": result.verdict,
        "proofs": list(result.proofs),
        "internal_error": result.internal_error,
        "screen": result.screen.to_dict(),
        "relaxation": result.relaxation.to_dict(),
        "exit_code": code,
        "notes": list(result.notes),
        "catalogue_parts": parts,
    }
    return Checked(CheckResult.from_dict(plain(payload)), dp, result)


def _catalogue_parts(dp, k) -> dict | None:
    """A catalogue problem's parts per element (None: no catalogue)."""
    cat = dp.problem.catalogue
    if cat is None:
        return None
    from mountopt.optim.catalogue_search import part_ids

    return part_ids(dp, cat, k)


# ------------------------------------------------------------------------------ robust

MAX_SAMPLES = 1_000_000  # 1e6 samples: about 2 min on one process (README, benchmarks)
SEED_LIMIT = 2**63


class Robustness(NamedTuple):
    """robust's result and the per-sample arrays behind it (histograms)."""

    result: RobustResult
    dp: object  # optim.design.DesignProblem
    run: object  # optim.monte_carlo.MonteCarloRun


def robust(problem, design=None, *, samples: int = 10_000, seed: int = 0,
           half_width: float = 1.0, executor=None) -> RobustResult:
    """A Monte Carlo of the baseline or of `design` (as for `check`) over the declared
    `tolerances:` (`mountopt robust`): the yield with its 95 % Wilson interval, each
    constraint's violation probability and worst corner, the engine modes' spread and the
    elasticities. `executor` (mountopt.executor: Serial, LocalProcesses, Dask) runs the
    chunks; every executor gives the same numbers from the same seed. `half_width`
    (percentage points) sets the samples-needed estimate."""
    problem = as_problem(problem)
    check_robust_options(problem, samples, seed, half_width)
    return robustness(check_input(problem, design), samples=samples, seed=seed,
                      half_width=half_width, executor=executor).result


def check_robust_options(problem: Problem, samples, seed, half_width,
                         source: str = "(options)", name=lambda option: option) -> None:
    from mountopt import arguments
    from mountopt.model.problem import ProblemError

    for key, value in (("samples", samples), ("seed", seed)):
        arguments.whole(name(key), value)
    arguments.real(name("half_width"), half_width)
    if not 1 <= samples <= MAX_SAMPLES:
        raise ProblemError(source, name("samples"), samples,
                           f"expected a whole number from 1 to {MAX_SAMPLES:g}")
    if not 0 <= seed < SEED_LIMIT:
        raise ProblemError(source, name("seed"), seed,
                           "expected a whole number from 0 to 2^63 - 1")
    if not 0 < half_width < 50:
        raise ProblemError(source, name("half_width"), half_width,
                           "expected percentage points between 0 and 50")
    if problem.tolerances is None:
        raise problem.error("tolerances", "(missing)",
                            "expected a `tolerances:` section (rates_percent, elements, "
                            "correlation, bodies, idle_rpm_band) for `mountopt robust`")


def robustness(inp: CheckInput, *, samples: int, seed: int, half_width: float = 1.0,
               executor=None, where: str | None = None) -> Robustness:
    import time

    from mountopt.optim.monte_carlo import run_monte_carlo

    dp, k = inp.dp, inp.k
    t0 = time.perf_counter()
    mc = run_monte_carlo(dp, k, inp.geometry, samples=samples, seed=seed, executor=executor)
    wall = time.perf_counter() - t0
    result = mc.result
    needed = result.yield_estimate.samples_needed(half_width / 100)
    payload = {"problem": dp.problem.name, "file": str(dp.problem.path),
               "design_source": inp.source, "design": dp.variables_n_per_mm(k),
               "executor": where or ("serial" if executor is None else type(executor).__name__),
               "wall_time_s": wall, **result.to_dict(),
               "samples_needed": {"half_width_percent": half_width,
                                  "at_yield": result.yield_estimate.value, "samples": needed}}
    return Robustness(RobustResult.from_dict(plain(payload)), dp, mc)
