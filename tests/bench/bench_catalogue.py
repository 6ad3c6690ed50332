"""Benchmark: catalogue branch-and-bound against exhaustive enumeration, in the same run.

    python tests/bench/bench_catalogue.py                 # problems/catalogue_4mount.yaml
    python tests/bench/bench_catalogue.py FILE [REPEATS]

The problem: 20 parts × 4 positions, every part a candidate everywhere: 20⁴ = 160 000 leaves.
Branch-and-bound (`optim.catalogue_search.search`) evaluates its leaves one by one with the
numpy model (`optim.verify.verify`). The enumeration evaluates every leaf, vectorised with the
batch modules: `model.batch.BatchModal` (frequencies, KEF), the maximum-KEF mode identity over
all 720 DOF-to-mode pairings at once (as `optim.design.identify`, one to one), and
`model.batch_static.BatchStatic` (each part's static ratio applied by scaling its rates); the
windows and deflection limits are checked as the verification accepts them (widened by the
verification tolerance, `optim.constraints.within_tolerance`). Its optimum is then re-verified
with `verify`, and a random sample of leaves is checked both ways (the count of disagreements
is printed: it must be 0). Objective: the declared one must be separable (rate_deviation) plus
cost_weight × cost, so the enumeration computes it exactly in numpy.

Printed: the optimum of each (must be equal), nodes explored vs the enumeration's count, wall
times and their ratio per repeat, the load average. Not collected by pytest.
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np
from mountopt.model.batch import BatchModal
from mountopt.model.batch_static import BatchStatic
from mountopt.model.problem import load_problem
from mountopt.optim.catalogue_search import _Tree, search
from mountopt.optim.constraints import Deflection, Window, within_tolerance
from mountopt.optim.design import design_problem

ROOT = Path(__file__).resolve().parents[2]
PROBLEM = ROOT / "problems" / "catalogue_4mount.yaml"
CHUNK = 20_000
SAMPLE = 300


def _loads() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


class Enumeration:
    """Every leaf of the tree, vectorised (module docstring)."""

    def __init__(self, dp, cat):
        self.dp, self.tree = dp, _Tree(dp, cat)
        tree = self.tree
        if set(dp.spec.weights) - {"rate_deviation"}:
            raise SystemExit("the enumeration needs a separable objective (rate_deviation)")
        cons = within_tolerance(tree.constraints, dp.spec.solver.verify_tol)
        self.windows = [c for c in cons if isinstance(c, Window)]
        self.deflections = [c for c in cons if isinstance(c, Deflection)]
        if len(self.windows) + len(self.deflections) != len(cons):
            raise SystemExit("the enumeration checks windows and deflection limits only")
        system = dp.system
        self.names = [e.name for e in system.elements]
        self.labels = list(system.dof_labels)
        self.perms = np.array(list(itertools.permutations(range(system.n))))  # (n!, n)
        self.modal = BatchModal(system)
        self.static = BatchStatic(dp.problem)
        self.file_ratio = self.static.static_ratio.reshape(-1, 3)  # (E, 3): the file's

    def leaves(self, rows: np.ndarray):
        """Rates (N/m, all elements), static-scaled rates, objective and cost of leaf rows
        (indices into the candidate lists, one column per catalogue element)."""
        tree, parts = self.tree, self.tree.cat.parts
        n = len(rows)
        rates = np.tile(np.asarray(self.dp.rate_vector(np.zeros(len(self.dp.variables)))),
                        (n, 1))
        ratio = np.tile(self.file_ratio, (n, 1, 1))
        obj, cost = np.zeros(n), np.zeros(n)
        for i, e in enumerate(tree.elements):
            el = self.names.index(e)
            cand = np.array(tree.cands[i])[rows[:, i]]
            rates[:, 3 * el:3 * el + 3] = np.array([p.rates for p in parts])[cand]
            ratio[:, el, :] = np.array([p.static_ratio for p in parts])[cand][:, None]
            obj += tree.sep[i][rows[:, i]]
            cost += tree.costs[i][rows[:, i]]
        static = rates * (ratio.reshape(n, -1) / self.static.static_ratio)
        return rates, static, obj, cost

    def feasible(self, rates, static) -> np.ndarray:
        modes = self.modal.modes(rates)
        kef = modes.kef  # [design, DOF, mode]
        n_dof = kef.shape[1]
        assign = np.empty((len(rates), n_dof), dtype=int)  # DOF i → mode assign[:, i]
        for s in range(0, len(rates), 1000):  # (1000, n!, n) scores at a time
            score = kef[s:s + 1000, np.arange(n_dof)[None, :], self.perms].sum(axis=2)
            assign[s:s + 1000] = self.perms[np.argmax(score, axis=1)]
        ok = np.ones(len(rates), dtype=bool)
        for w in self.windows:
            i = self.labels.index(w.label)
            f = modes.frequencies_hz[np.arange(len(rates)), assign[:, i]]
            ok &= (f >= w.lo_hz) & (f <= w.hi_hz)
        if self.deflections:
            u = self.static.displacements(static)
            d = self.static.deflections(u).reshape(len(rates), len(self.static.cases), -1, 3)
            for c in self.deflections:
                j = self.static.cases.index(c.load_case)
                el = self.names.index(c.element)
                ok &= np.abs(d[:, j, el, c.axis]) <= c.limit_m
        return ok

    def run(self):
        counts = [len(c) for c in self.tree.cands]
        total = int(np.prod(counts))
        best_obj, best_row, n_feasible = np.inf, None, 0
        for start in range(0, total, CHUNK):
            idx = np.arange(start, min(start + CHUNK, total))
            rows = np.stack(np.unravel_index(idx, counts), axis=1)
            rates, static, obj, cost = self.leaves(rows)
            ok = self.feasible(rates, static)
            if self.tree.cat.budget is not None:
                ok &= cost <= self.tree.cat.budget * (1 + 1e-12)
            n_feasible += int(ok.sum())
            if ok.any():
                j = int(np.argmin(np.where(ok, obj, np.inf)))
                if obj[j] < best_obj:
                    best_obj, best_row = float(obj[j]), tuple(int(x) for x in rows[j])
        return best_obj, best_row, total, n_feasible


def _verify_leaf(tree, row) -> tuple[bool, float]:
    leaf = tree.evaluate(row)
    return leaf.verification.satisfied, leaf.objective


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else PROBLEM
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    problem = load_problem(path)
    dp = design_problem(problem)
    cat = problem.catalogue
    print(f"{path.name}: {len(cat.parts)} parts, {len(cat.elements)} positions; "
          f"{os.cpu_count()} CPUs; load average {_loads()} (1, 5, 15 min) at start")
    enum = Enumeration(dp, cat)
    rng = np.random.default_rng(0)
    counts = [len(c) for c in enum.tree.cands]
    sample = np.stack([rng.integers(0, c, SAMPLE) for c in counts], axis=1)
    rates, static, obj, _ = enum.leaves(sample)
    fast = enum.feasible(rates, static)
    slow = [_verify_leaf(enum.tree, tuple(int(x) for x in r)) for r in sample]
    disagree = sum(bool(a) != s for a, (s, _) in zip(fast, slow, strict=True))
    obj_err = max((abs(o - s) for o, (ok, s) in zip(obj, slow, strict=True) if ok), default=0.0)
    print(f"vectorised leaf check vs verify on {SAMPLE} random leaves: {disagree} disagree "
          f"({int(fast.sum())} feasible), objective max |diff| {obj_err:.2e} (feasible leaves)")
    ratios = []
    for rep in range(repeats):
        t0 = time.perf_counter()
        bb = search(dp, cat)
        t_bb = time.perf_counter() - t0
        t0 = time.perf_counter()
        e_obj, e_row, total, n_feas = enum.run()
        t_en = time.perf_counter() - t0
        ok, v_obj = _verify_leaf(enum.tree, e_row)
        e_parts = {e: cat.parts[enum.tree.cands[i][c]].part_id
                   for i, (e, c) in enumerate(zip(enum.tree.elements, e_row, strict=True))}
        ratios.append(t_en / t_bb)
        print(f"\nrepeat {rep + 1}: load average {_loads()}")
        print(f"  branch-and-bound: {bb.status}, objective {bb.objective!r}, parts {bb.parts}, "
              f"gap {bb.gap}")
        print(f"    nodes explored {bb.nodes_explored} ({bb.nodes_explored / total:.2%} of the "
              f"enumeration's {total} leaves; created {bb.nodes_created}), leaves evaluated "
              f"{bb.leaves_evaluated} ({bb.leaves_evaluated / total:.2%}), pruned {bb.pruned}; "
              f"{t_bb:.2f} s")
        print(f"  enumeration: objective {e_obj!r}, parts {e_parts}; {n_feas} feasible leaves "
              f"of {total}; re-verified {ok} (objective {v_obj!r}); {t_en:.2f} s")
        print(f"  optimum equal: {abs(bb.objective - e_obj) <= 1e-12 * max(1, abs(e_obj))} "
              f"(|diff| {abs(bb.objective - e_obj):.2e}); time enumeration / B&B "
              f"{t_en / t_bb:.2f}")
    print(f"\ntime ratio enumeration / B&B over {repeats} repeats: "
          f"{min(ratios):.2f}-{max(ratios):.2f}; load average at end {_loads()}")


if __name__ == "__main__":
    main()
