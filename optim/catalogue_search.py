"""Branch-and-bound over catalogue parts (`design.catalogue`, model.catalogue).

Each element of design.variables picks one part. A node fixes the parts of the first d
elements (in the catalogue's element order); the others are relaxed to continuous rates within
the box hull of their remaining candidate parts. Three valid statements make a node's bound
and its pruning, so a tree searched to the end proves its answer:

- Objective bound. The declared objective is Σ w_t·term_t/ref_t (every weight and every term
  ≥ 0) plus cost_weight × total cost. rate_deviation, the mean of ((k − k_baseline)/k_baseline)²
  over the variables, and the cost are sums over elements, so their least value over the node
  is the sum over free elements of the least value among its candidates (exact over the parts;
  at least the box hull's minimum). Every other term is bounded below by 0. Hence
  bound(node) ≤ objective of every leaf below it. With only separable terms the bound of a
  leaf is its objective exactly.
- Infeasibility. The eigenvalue screen (`optim.cases.screen_box`) of the node's box hull: the
  sorted frequencies are monotone in every rate (Weyl), so the box corners bound every design
  in the box; a screen that rules out every case is a proof that no part choice below the node
  meets the windows and bands (within the verification tolerance). The budget prunes a node
  whose fixed cost plus the cheapest candidates of the free elements exceeds it.
- The convex relaxation (`optim.convex.relax` on the node's box, at the nodes with at most
  `relaxation_depth` parts fixed; default the root only): where it is rigorous (one body on a
  rigid base), a certified infeasibility prunes the node and its certified rate_deviation bound
  (`rate_deviation_bound`, plus the cheapest cost) may raise the node's bound. Its statements
  are widened by the verification tolerance, and each free element takes its candidates'
  largest static ratio, so the set holds every leaf the verification accepts. A raised bound
  is inherited by the children as it is (only the separable bound is updated per part).

Leaves (all parts fixed) are evaluated with the plain numpy model, each element carrying its
part's rates, static ratio and loss factor (`optim.verify.verify`, `optim.objective`). Search is
best-first on the bound; it stops when the least open bound reaches the incumbent (then the
incumbent is optimal: gap 0) or at max_nodes (status limit, the gap reported).
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np
from mountopt.model import units
from mountopt.model.catalogue import Catalogue, Part
from mountopt.optim.constraints import Band, Window
from mountopt.optim.design import DesignProblem
from mountopt.optim.result import Status

SEPARABLE = ("rate_deviation",)  # objective terms that are sums over elements


@dataclass
class CatalogueResult:
    """The answer of `search`: the part per element, objective, cost, status and the tree."""

    status: Status
    parts: dict[str, str]  # element → part id (empty without a design)
    rates: dict[str, float]  # "<element>.<axis>" → N/mm of the chosen parts
    objective: float | None
    terms: dict[str, float]
    cost: float | None
    budget: float | None
    bound: float | None  # least lower bound over the tree left (objective when proven)
    gap: float | None  # objective − bound (0 when optimal)
    bound_note: str
    nodes_explored: int  # nodes taken from the queue and processed (internal or leaf)
    nodes_created: int
    leaves_evaluated: int  # leaves evaluated with the numpy model
    leaves_total: int  # the enumeration's count: product of candidates per element
    pruned: dict[str, int]  # reason → nodes
    verified: bool
    checks: list[dict] = field(default_factory=list)  # the numpy verification's margins
    part_details: dict[str, dict] = field(default_factory=dict)
    wall_time_s: float = 0.0
    message: str = ""
    k: np.ndarray | None = field(default=None, repr=False)  # N/m, aligned with dp.variables

    @property
    def optimal(self) -> bool:
        return self.status is Status.OPTIMAL

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "k"}
        out["status"] = str(self.status)
        out["kind"] = "catalogue"
        return out


@dataclass(frozen=True)
class _Leaf:
    objective: float
    terms: dict
    cost: float
    verification: object
    choice: tuple[int, ...]


class _Tree:
    """The catalogue, the design problem and the per-candidate values the bound uses."""

    def __init__(self, dp: DesignProblem, cat: Catalogue):
        from mountopt.optim.objective import objective_refs

        self.dp, self.cat = dp, cat
        self.elements = list(cat.elements)
        self.cands = [list(cat.candidates[e]) for e in self.elements]
        self.columns = {e: [None, None, None] for e in self.elements}
        for j, v in enumerate(dp.variables):
            self.columns[v.element][v.axis] = j
        self.weights = dp.spec.weights
        self.refs = objective_refs(dp)
        nv = len(dp.variables)
        w_rd = self.weights.get("rate_deviation", 0.0) / self.refs.get("rate_deviation", 1.0)
        base = dp.baseline
        # separable value and cost of each candidate of each element
        self.sep, self.costs = [], []
        for e, cands in zip(self.elements, self.cands, strict=True):
            cols = self.columns[e]
            sep = [w_rd * sum(((cat.parts[p].rates[a] - base[cols[a]]) / base[cols[a]]) ** 2
                              for a in range(3)) / nv + cat.cost_weight * cat.parts[p].cost
                   for p in cands]
            self.sep.append(np.array(sep))
            self.costs.append(np.array([cat.parts[p].cost for p in cands]))
        self.min_sep = [float(s.min()) for s in self.sep]
        self.min_cost = [float(c.min()) for c in self.costs]
        self.hull_lo = [np.min([cat.parts[p].rates for p in c], axis=0) for c in self.cands]
        self.hull_hi = [np.max([cat.parts[p].rates for p in c], axis=0) for c in self.cands]
        self.problems: dict = {}
        from mountopt.optim.constraints import declared_constraints

        self.constraints = declared_constraints(dp)
        # the modal ones: what the screen reads, and what a leaf is checked on first (modes
        # alone, without the parts' static ratios: a leaf failing them is infeasible anyway)
        self.modal = [c for c in self.constraints if isinstance(c, (Window, Band))]

    def parts_of(self, choice) -> list[Part]:
        return [self.cat.parts[self.cands[i][c]] for i, c in enumerate(choice)]

    def k_of(self, choice) -> np.ndarray:
        k = np.empty(len(self.dp.variables))
        for e, part in zip(self.elements, self.parts_of(choice), strict=True):
            for a, j in enumerate(self.columns[e]):
                k[j] = part.rates[a]
        return k

    def box(self, choice) -> tuple[np.ndarray, np.ndarray]:
        """The node's rate box (N/m, aligned with dp.variables): fixed parts' rates, the free
        elements' candidate hulls."""
        lo, hi = np.empty(len(self.dp.variables)), np.empty(len(self.dp.variables))
        for i, e in enumerate(self.elements):
            if i < len(choice):
                r = np.asarray(self.cat.parts[self.cands[i][choice[i]]].rates)
                a_lo, a_hi = r, r
            else:
                a_lo, a_hi = self.hull_lo[i], self.hull_hi[i]
            for a, j in enumerate(self.columns[e]):
                lo[j], hi[j] = a_lo[a], a_hi[a]
        return lo, hi

    def dp_with(self, parts: list[Part]) -> DesignProblem:
        """The design problem whose elements carry the parts' static ratio and loss factor."""
        key = tuple((p.static_ratio, p.loss_factor) for p in parts)
        if key not in self.problems:
            self.problems[key] = with_part_properties(self.dp, dict(zip(self.elements, parts,
                                                                        strict=True)))
        return self.problems[key]

    def relaxed(self, choice) -> tuple[bool, float | None, str]:
        """The convex relaxation of the node's box: (certified infeasible, a certified lower
        bound of the objective or None, what happened). Each element whose part is not fixed
        takes the largest static ratio of its candidates: the stiffest static model, so the
        compliance statements stay a relaxation (compliance falls as the rates rise)."""
        from mountopt.optim.constraints import declared_constraints, within_tolerance
        from mountopt.optim.convex import rate_deviation_bound, relax

        lo, hi = self.box(choice)
        variables = tuple(dataclasses.replace(v, lower=float(a), upper=float(b),
                                              start=float(np.clip(v.start, a, b)))
                          for v, a, b in zip(self.dp.variables, lo, hi, strict=True))
        props = {}
        for i, e in enumerate(self.elements):
            cands = [self.cands[i][choice[i]]] if i < len(choice) else self.cands[i]
            stiffest = max((self.cat.parts[p] for p in cands), key=lambda p: p.static_ratio)
            props[e] = stiffest
        dpn = dataclasses.replace(with_part_properties(self.dp, props), variables=variables)
        # widened by the verification tolerance: the set then holds every design the leaf
        # verification accepts, so neither its infeasibility nor its bound cuts one off
        r = relax(dpn, constraints=within_tolerance(declared_constraints(dpn),
                                                    dpn.spec.solver.verify_tol))
        if not r.rigorous:
            return False, None, "not rigorous (coupled model): not used"
        if r.feasible is False:
            return bool(r.certified_infeasible), None, r.verdict
        rd = rate_deviation_bound(dpn, r)
        if rd is None:
            return False, None, r.verdict
        w_rd = self.weights.get("rate_deviation", 0.0) / self.refs.get("rate_deviation", 1.0)
        d = len(choice)
        cost = sum(self.costs[i][c] for i, c in enumerate(choice)) + sum(self.min_cost[d:])
        return False, w_rd * rd + self.cat.cost_weight * cost, r.verdict

    def evaluate(self, choice) -> _Leaf:
        from mountopt.optim.objective import objective_terms, weighted_objective
        from mountopt.optim.verify import verify

        parts = self.parts_of(choice)
        k = self.k_of(choice)
        cost = float(sum(p.cost for p in parts))
        if self.modal and len(self.modal) < len(self.constraints):
            first = verify(self.dp, k, constraints=self.modal)
            if not first.satisfied:
                return _Leaf(math.inf, {}, cost, first, tuple(choice))
        dp = self.dp_with(parts)
        ver = verify(dp, k, constraints=self.constraints)
        terms = objective_terms(dp, k, modes=ver.modes)
        obj = weighted_objective(dp, terms, self.refs) + self.cat.cost_weight * cost
        return _Leaf(obj, terms, cost, ver, tuple(choice))


def with_part_properties(dp: DesignProblem, parts: dict[str, Part]) -> DesignProblem:
    """dp whose elements (by name) carry their part's static ratio and loss factor (the rates
    are the design variables' values)."""
    problem = dp.problem
    spec_elements = dict(problem.spec.elements)
    for name, part in parts.items():
        spec_elements[name] = spec_elements[name].model_copy(
            update={"static_ratio": part.static_ratio, "loss_factor": part.loss_factor})
    spec = problem.spec.model_copy(update={"elements": spec_elements})
    elements = [dataclasses.replace(e, loss_factor=parts[e.name].loss_factor)
                if e.name in parts else e for e in problem.system.elements]
    system = problem.system.replace_elements(elements)
    new = dataclasses.replace(problem, spec=spec, system=system, inputs=None)
    return dataclasses.replace(dp, problem=new)


def search(dp: DesignProblem, cat: Catalogue, *, max_nodes: int | None = None,
           progress=None) -> CatalogueResult:
    """Best-first branch-and-bound over the catalogue (module docstring)."""
    from mountopt.optim.cases import screen_box

    t0 = time.perf_counter()
    max_nodes = cat.max_nodes if max_nodes is None else max_nodes
    tree = _Tree(dp, cat)
    n = len(tree.elements)
    budget = cat.budget
    pruned = {"bound": 0, "screen (infeasible)": 0, "convex (certified infeasible)": 0,
              "budget": 0, "leaf infeasible": 0}
    depth = cat.relaxation_depth
    convex = {"solved": 0, "raised_bound": 0, "verdicts": {}}

    def relaxed_bound(choice, bound):
        """bound raised by the convex relaxation, or None when it proves the node empty."""
        if depth is None or len(choice) > depth or len(choice) == n:
            return bound
        infeasible, lower, verdict = tree.relaxed(choice)
        convex["solved"] += 1
        convex["verdicts"][verdict] = convex["verdicts"].get(verdict, 0) + 1
        if infeasible:
            pruned["convex (certified infeasible)"] += 1
            return None
        if lower is not None and lower > bound:
            convex["raised_bound"] += 1
            return lower
        return bound

    # heap entries: (bound, order, choice, separable bound); the separable bound is kept apart
    # because only it is additive (a child's = its parent's with one minimum replaced by the
    # chosen part's value); a relaxation's bound of a parent holds for its children as it is
    root_sep = float(sum(tree.min_sep))
    root_bound = relaxed_bound((), root_sep)
    heap = [] if root_bound is None else [(root_bound, 0, (), root_sep)]
    created, explored, leaves, seq = 1, 0, 0, 1
    best: _Leaf | None = None
    limit_hit = False
    while heap:
        bound, _, choice, sep = heap[0]
        if best is not None and bound >= best.objective:
            break  # best-first: every open node is at least the incumbent
        if explored >= max_nodes:
            limit_hit = True
            break
        heapq.heappop(heap)
        explored += 1
        if len(choice) == n:
            leaves += 1
            leaf = tree.evaluate(choice)
            if not leaf.verification.satisfied:
                pruned["leaf infeasible"] += 1
            elif best is None or leaf.objective < best.objective:
                best = leaf
            if progress:
                progress(leaves)
            continue
        d = len(choice)
        fixed_cost = sum(tree.costs[i][c] for i, c in enumerate(choice))
        rest_cost = sum(tree.min_cost[d + 1:])
        for c in range(len(tree.cands[d])):
            child = (*choice, c)
            created += 1
            child_sep = sep - tree.min_sep[d] + float(tree.sep[d][c])
            child_bound = max(child_sep, bound)
            if budget is not None and fixed_cost + tree.costs[d][c] + rest_cost > budget * (
                    1 + 1e-12):
                pruned["budget"] += 1
                continue
            if best is not None and child_bound >= best.objective:
                pruned["bound"] += 1
                continue
            if len(child) < n and tree.modal and \
                    screen_box(dp, tree.modal, *tree.box(child)).infeasible:
                pruned["screen (infeasible)"] += 1
                continue
            child_bound = relaxed_bound(child, child_bound)
            if child_bound is None:
                continue
            heapq.heappush(heap, (child_bound, seq, child, child_sep))
            seq += 1
    open_bound = heap[0][0] if heap else None
    return _result(dp, tree, best, open_bound, limit_hit, explored, created, leaves, pruned,
                   time.perf_counter() - t0, convex)


def _result(dp, tree: _Tree, best: _Leaf | None, open_bound, limit_hit, explored, created,
            leaves, pruned, wall, convex) -> CatalogueResult:
    from mountopt.optim.verify import verify

    total = math.prod(len(c) for c in tree.cands)
    depth = tree.cat.relaxation_depth
    note = ("valid lower bounds: the separable terms (rate_deviation, cost) at their least over "
            "each free element's candidates, every other term ≥ 0; infeasible subtrees pruned "
            "by the eigenvalue screen (a proof, Weyl monotonicity)")
    note += ("; the convex relaxation not used (relaxation_depth: null)" if depth is None else
             f"; the convex relaxation (certified infeasibility and rate_deviation bound, where "
             f"rigorous) at the nodes with at most {depth} parts fixed: {convex['solved']} "
             f"solved, {convex['raised_bound']} raised the bound, verdicts "
             f"{convex['verdicts']}")
    common = dict(budget=tree.cat.budget, bound_note=note, nodes_explored=explored,
                  nodes_created=created, leaves_evaluated=leaves, leaves_total=total,
                  pruned=pruned, wall_time_s=wall)
    if best is None:
        status = Status.LIMIT if limit_hit else Status.INFEASIBLE
        msg = (f"node limit ({explored} nodes) reached before any part choice met the "
               "constraints" if limit_hit else
               "no part choice meets the constraints (and the budget): every subtree was "
               "ruled out by the screen, the budget or the numpy verification of its leaves")
        return CatalogueResult(status, {}, {}, None, {}, None, bound=open_bound, gap=None,
                               verified=False, message=msg, **common)
    parts = tree.parts_of(best.choice)
    k = tree.k_of(best.choice)
    # the returned design re-verified from scratch with the numpy model
    ver = verify(tree.dp_with(parts), k)
    bound = best.objective if not limit_hit else min(best.objective, open_bound)
    gap = max(best.objective - bound, 0.0)
    if not ver.satisfied:
        status, msg = Status.ERROR, "the chosen design failed the final numpy verification"
    elif limit_hit and gap > 0:
        status = Status.LIMIT
        msg = (f"node limit reached: the best design found is within {gap:.6g} of the "
               f"optimum (least open bound {bound:.6g})")
    else:
        status, msg = Status.OPTIMAL, "optimal: the tree was searched to the end (gap 0)"
    rates = {v.name: float(units.to_n_per_mm(x)) for v, x in zip(dp.variables, k, strict=True)}
    return CatalogueResult(
        status, {e: p.part_id for e, p in zip(tree.elements, parts, strict=True)}, rates,
        best.objective, best.terms, best.cost, bound=bound, gap=gap, verified=ver.satisfied,
        checks=ver.to_dict(), part_details={e: p.to_dict() for e, p in
                                            zip(tree.elements, parts, strict=True)},
        message=msg, k=k, **common)


def dp_for_rates(dp: DesignProblem, cat: Catalogue, k) -> DesignProblem:
    """dp with each catalogue element carrying the static ratio and loss factor of the part
    whose rates its design rates k (N/m) are: how `check` evaluates a catalogue design (a
    design.yaml holds the rates only). An element whose rates are no part's keeps the file's
    values; rates shared by parts of different properties are refused (which part is meant?)."""
    chosen = {}
    for e, same in _matching_parts(dp, cat, k).items():
        props = {(p.static_ratio, p.loss_factor) for p in same}
        if len(props) > 1:
            raise dp.problem.error(
                "design.catalogue", e, "the design's rates of this element are those of parts "
                f"{', '.join(p.part_id for p in same)}, whose static ratio or loss factor "
                "differ: the catalogue must tell them apart by their rates")
        if same:
            chosen[e] = same[0]
    return with_part_properties(dp, chosen) if chosen else dp


def _matching_parts(dp: DesignProblem, cat: Catalogue, k) -> dict[str, list[Part]]:
    """element → the candidate parts whose rates its design rates k (N/m) are (to 1e-6)."""
    k = np.asarray(k, dtype=float)
    columns = {e: [None, None, None] for e in cat.elements}
    for j, v in enumerate(dp.variables):
        if v.element in columns:
            columns[v.element][v.axis] = j
    out = {}
    for e in cat.elements:
        rates = np.array([k[j] for j in columns[e]])
        out[e] = [cat.parts[i] for i in cat.candidates[e]
                  if np.allclose(cat.parts[i].rates, rates, rtol=1e-6, atol=0.0)]
    return out


def part_ids(dp: DesignProblem, cat: Catalogue, k) -> dict[str, str | None]:
    """element → the id of the part its design rates are, None where they are no part's (a
    design with such an element cannot be bought: check says so)."""
    return {e: (same[0].part_id if same else None)
            for e, same in _matching_parts(dp, cat, k).items()}
