"""The joint-state optimum of two UAS, to check prioritized planning on small instances.

Exact backward induction (Eq. 24 with γ) over the *product* time-expanded space
``(r̄_a, r̄_b, τ)`` of two UAS, with each UAS's own cost (Eq. 23, its own goal), the same
moves (Algorithm 1, absorbing last layer) and the same conflict rule as
:mod:`~uascollab.planning.fleet`: at every layer ``τ >= 2`` the two cells are more than
``separation`` cells apart (Chebyshev). The joint value is the sum of the two UAS's
discounted costs, minimised jointly::

    V(p, q, τ) = C_a(p, τ) + C_b(q, τ) + γ min_{p' ∈ F_a(p), q' ∈ F_b(q)} V(p', q', τ + 1)

and, since the moves are independent, the inner minimum is taken as two successive
minima over the nine successors of each UAS (one array operation each). Sizes: 2 UAS on
up to 12 × 12 cells and ``n_τ <= 10`` is ``144² · 10`` states.

Prioritized planning never beats it when it returns a conflict-free plan (its plans
are feasible for the joint problem); :func:`compare` measures by how much it loses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError
from uascollab.planning.fleet import FleetParams, FleetPlanner, UASSpec, path_conflicts
from uascollab.planning.fleet_mdp import IntArray, MaskedMDP, path_value
from uascollab.planning.planner import Cell, PlannerParams
from uascollab.workplace.grid import ACTION_DELTAS, Grid

#: Largest product space (cells_a · cells_b · n_tau) :func:`joint_optimum` accepts.
MAX_JOINT_STATES = 4_000_000


@dataclass(frozen=True)
class JointResult:
    """Optimal joint plan of two UAS.

    Attributes
    ----------
    value : float
        ``V(r̄_a, r̄_b, 1)``, cost units; ``+inf`` when no conflict-free joint plan exists.
    path_a, path_b : ndarray of int64, shape (n_tau, 2), or None
        Grid cells of the optimal joint plan (``None`` when infeasible).
    """

    value: float
    path_a: IntArray | None
    path_b: IntArray | None


def _tables(m: MaskedMDP) -> tuple[NDArray[np.bool_], IntArray, IntArray]:
    """States, successor table (N, 9) and grid cells (N, 2) of a UAS's box, flat."""
    reg = m.region
    bx, by = reg.shape
    states = reg.mask.ravel()
    gx, gy = np.meshgrid(np.arange(bx), np.arange(by), indexing="ij")
    xs, ys = gx.ravel(), gy.ravel()
    ok = m.allowed.reshape(9, -1).T  # (N, 9)
    tx = np.where(ok, xs[:, None] + ACTION_DELTAS[None, :, 0], xs[:, None])
    ty = np.where(ok, ys[:, None] + ACTION_DELTAS[None, :, 1], ys[:, None])
    succ = (tx * by + ty).astype(np.int64)
    cells = np.stack([xs + reg.x0, ys + reg.y0], axis=1).astype(np.int64)
    return states, succ, cells


def joint_optimum(a: MaskedMDP, b: MaskedMDP, cell_a: Cell, cell_b: Cell,
                  heat: NDArray[np.floating] | None, separation: int = 1) -> JointResult:
    """Exact joint optimum of two UAS from their current cells (module docstring).

    Parameters
    ----------
    a, b : MaskedMDP
        The two UAS's MDPs (same ``n_tau`` and ``gamma``); their state sets and costs.
    cell_a, cell_b : tuple of int
        Current grid cells, more than ``separation`` apart.
    heat : ndarray, shape (n_tau, n_x, n_y), or None
    separation : int

    Returns
    -------
    JointResult

    Raises
    ------
    PlanningError
        If the product space exceeds :data:`MAX_JOINT_STATES` or the MDPs disagree.
    """
    pa, pb = a.params, b.params
    if pa.n_tau != pb.n_tau or pa.gamma != pb.gamma:
        raise PlanningError("joint optimum needs the same n_tau and gamma for both UAS")
    n_tau, g = pa.n_tau, float(pa.gamma)
    sa, succ_a, ga = _tables(a)
    sb, succ_b, gb = _tables(b)
    if sa.size * sb.size * n_tau > MAX_JOINT_STATES:
        raise PlanningError(f"joint space {sa.size} x {sb.size} x {n_tau} is too large")
    ca = a.cost_model.build(heat).astype(np.float64).reshape(n_tau, -1)
    cb = b.cost_model.build(heat).astype(np.float64).reshape(n_tau, -1)
    cheb = np.maximum(np.abs(ga[:, None, 0] - gb[None, :, 0]),
                      np.abs(ga[:, None, 1] - gb[None, :, 1]))
    conflict = cheb <= int(separation)
    invalid = ~sa[:, None] | ~sb[None, :]
    v = np.empty((n_tau, sa.size, sb.size))
    v[-1] = (ca[-1][:, None] + cb[-1][None, :]) / (1.0 - g)
    v[-1][invalid | conflict] = np.inf
    for t in range(n_tau - 2, -1, -1):
        w = v[t + 1][:, succ_b].min(axis=2)  # (Na, Nb): best move of b
        u = w[succ_a].min(axis=1)  # (Na, Nb): then of a
        v[t] = ca[t][:, None] + cb[t][None, :] + g * u
        v[t][invalid] = np.inf
        if t >= 1:
            v[t][conflict] = np.inf
    ia = _flat(a, cell_a)
    ib = _flat(b, cell_b)
    value = float(v[0, ia, ib])
    if not np.isfinite(value):
        return JointResult(value, None, None)
    path_a, path_b = [ia], [ib]
    for t in range(n_tau - 1):
        cand = v[t + 1][np.ix_(succ_a[ia], succ_b[ib])]  # (9, 9)
        k = int(np.argmin(cand))
        ia, ib = int(succ_a[ia, k // 9]), int(succ_b[ib, k % 9])
        path_a.append(ia)
        path_b.append(ib)
    return JointResult(value, ga[path_a], gb[path_b])


def _flat(m: MaskedMDP, cell: Cell) -> int:
    bx, by = m.region.to_box(cell)
    if not m.region.contains(cell):
        raise PlanningError(f"cell {cell} is not in the UAS's state set")
    return int(bx * m.region.shape[1] + by)


def box_path(m: MaskedMDP, path: IntArray) -> IntArray:
    """Grid path -> the UAS's box coordinates."""
    return path - np.array([m.region.x0, m.region.y0], dtype=np.int64)


@dataclass(frozen=True)
class Comparison:
    """Prioritized planning vs the joint optimum on one two-UAS instance.

    Attributes
    ----------
    joint : float
        Joint optimum (``+inf``: no conflict-free joint plan).
    prioritized : float
        Sum of the two prioritized paths' discounted costs (:func:`path_value`);
        ``+inf`` when prioritized planning did not find a conflict-free plan over the
        whole horizon for both (status other than ``"planned"``).
    independent : float
        Sum of the two single-UAS optima ignoring each other (a lower bound).
    conflict_free : bool
        The prioritized paths have no conflict at any layer ``τ >= 2``.
    statuses : tuple of str
    interacting : bool
        The independent plans conflict (so coordination had work to do).
    reversed_order : float
        ``prioritized`` with the two priorities swapped (``+inf`` likewise).
    """

    joint: float
    prioritized: float
    independent: float
    conflict_free: bool
    statuses: tuple[str, ...]
    interacting: bool
    reversed_order: float = np.inf

    @property
    def gap(self) -> float:
        """``prioritized - joint`` (cost units; ``+inf`` if prioritized failed)."""
        if not np.isfinite(self.joint):
            return np.nan
        return self.prioritized - self.joint


def compare(grid: Grid, specs: tuple[UASSpec, UASSpec], params: PlannerParams,
            heat: NDArray[np.floating] | None, separation: int = 1,
            priority: Literal["nearest", "farthest"] = "nearest") -> Comparison:
    """Plan one step from the specs' start cells, prioritized, and compare (see above)."""
    fleet = FleetPlanner(grid, specs, params,
                         FleetParams(separation=separation, priority=priority))
    cells = {s.name: s.start for s in specs}
    na, nb = specs[0].name, specs[1].name
    ma, mb = fleet.mdps[na], fleet.mdps[nb]
    joint = joint_optimum(ma, mb, cells[na], cells[nb], heat, separation)
    prioritized, conflict_free, statuses = _prioritized(fleet, cells, heat, separation)
    # the other order, by fixed priorities, for the "best of both orders" figure
    order = fleet.order(cells)
    flipped = tuple(replace(s, priority=order.index(s.name) * -1) for s in specs)
    other = FleetPlanner(grid, flipped, params, FleetParams(separation=separation,
                                                            priority="fixed"))
    reverse, _, _ = _prioritized(other, cells, heat, separation)
    alone = FleetPlanner(grid, specs, params, FleetParams("independent", separation))
    free = alone.plan(0, cells, heat)
    independent = sum(free.plans[n].value for n in (na, nb))
    interacting = bool(path_conflicts({n: free.plans[n].path for n in (na, nb)}, separation))
    return Comparison(float(joint.value), float(prioritized), float(independent),
                      conflict_free, statuses, interacting, float(reverse))


def _prioritized(fleet: FleetPlanner, cells: dict[str, Cell],
                 heat: NDArray[np.floating] | None,
                 separation: int) -> tuple[float, bool, tuple[str, ...]]:
    """Total discounted cost of one prioritized step's paths (``inf`` unless every plan
    is ``"planned"``), whether they are conflict-free, and the statuses."""
    step = fleet.plan(0, cells, heat)
    names = list(cells)
    paths = {n: step.plans[n].path for n in names}
    statuses = tuple(step.plans[n].status for n in names)
    total = 0.0
    for n in names:
        m = fleet.mdps[n]
        total += path_value(m.cost_model.build(heat), box_path(m, paths[n]),
                            fleet.params.gamma)
    ok = all(s in ("planned", "arrived") for s in statuses)
    return (total if ok else np.inf), not path_conflicts(paths, separation), statuses


def random_instance(rng: np.random.Generator, sizes: tuple[int, int] = (5, 12),
                    horizons: tuple[int, int] = (4, 10), obstacles: float = 0.1,
                    heat_prob: float = 0.5,
                    ) -> tuple[Grid, tuple[UASSpec, UASSpec], PlannerParams,
                               NDArray[np.float64] | None] | None:
    """A random two-UAS instance for :func:`optimality_study` (``None``: rejected draw).

    An ``n × n`` grid (``n`` uniform in ``sizes``, inclusive) with ``obstacles`` of its
    cells blocked, ``n_τ`` uniform in ``horizons``, four distinct free cells (starts
    more than one cell apart), the full state set, and with probability ``heat_prob``
    the heat map of one human moving at a random constant velocity (σ = 1 cell).
    """
    n = int(rng.integers(sizes[0], sizes[1] + 1))
    n_tau = int(rng.integers(horizons[0], horizons[1] + 1))
    obs = rng.random((n, n)) < obstacles
    free = np.argwhere(~obs)
    if len(free) < 4:
        return None
    c = [(int(free[i][0]), int(free[i][1])) for i in rng.choice(len(free), 4, replace=False)]
    if max(abs(c[0][0] - c[1][0]), abs(c[0][1] - c[1][1])) < 2:
        return None
    heat = None
    if rng.random() < heat_prob:
        t = np.arange(n_tau)[:, None, None]
        x, y = np.arange(n)[None, :, None], np.arange(n)[None, None, :]
        hx, hy = rng.uniform(0, n, 2)
        vx, vy = rng.uniform(-0.5, 0.5, 2)
        heat = np.exp(-((x - hx - vx * t) ** 2 + (y - hy - vy * t) ** 2) / 2.0)
    specs = (UASSpec("a", c[0], c[2]), UASSpec("b", c[1], c[3]))
    return Grid(n, n, obstacles=obs), specs, PlannerParams(n_tau=n_tau, region="full"), heat


def optimality_study(n_instances: int, seed: int = 0, sizes: tuple[int, int] = (5, 12),
                     horizons: tuple[int, int] = (4, 10),
                     priority: Literal["nearest", "farthest"] = "nearest") -> dict[str, float]:
    """How often and by how much prioritized planning is suboptimal (2 UAS, one plan).

    Draws :func:`random_instance` until ``n_instances`` were compared (draws whose goal
    is walled off are skipped) and summarises, over the *interacting* instances (the
    independent plans conflict, so coordination matters):

    Returns
    -------
    dict
        ``instances``, ``interacting``; ``joint_feasible`` (a conflict-free joint plan
        exists); ``prioritized_failed`` (joint feasible but prioritized found no
        conflict-free plan over the whole horizon); ``optimal`` and ``suboptimal`` (of
        the instances both solved, gap ``<= 1e-9 |J|`` or not); ``gap_median``,
        ``gap_p90``, ``gap_max`` (cost units, over the suboptimal ones) and
        ``rel_gap_median``, ``rel_gap_max`` (``gap / |J|``); ``violations``: instances
        where prioritized beat the joint optimum or returned conflicting "planned"
        paths (must be 0); ``best_order_optimal``, ``best_order_suboptimal`` and
        ``best_order_gap_median``: the same for the better of the two priority orders
        (how much of the loss is the ordering).
    """
    rng = np.random.default_rng(seed)
    done = inter = feasible = failed = optimal = violations = 0
    gaps: list[float] = []
    rel: list[float] = []
    best_gaps: list[float] = []
    best_optimal = 0
    while done < n_instances:
        case = random_instance(rng, sizes, horizons)
        if case is None:
            continue
        grid, specs, params, heat = case
        try:
            cmp = compare(grid, specs, params, heat, priority=priority)
        except PlanningError:
            continue
        done += 1
        tol = 1e-9 * max(1.0, abs(cmp.joint))
        planned = all(s == "planned" for s in cmp.statuses)
        if planned and (not cmp.conflict_free or cmp.prioritized < cmp.joint - tol):
            violations += 1
        if not cmp.interacting:
            continue
        inter += 1
        if not np.isfinite(cmp.joint):
            continue
        feasible += 1
        best = min(cmp.prioritized, cmp.reversed_order)
        if np.isfinite(best):
            if best - cmp.joint <= tol:
                best_optimal += 1
            else:
                best_gaps.append(best - cmp.joint)
        if not np.isfinite(cmp.prioritized):
            failed += 1
        elif cmp.gap <= tol:
            optimal += 1
        else:
            gaps.append(cmp.gap)
            rel.append(cmp.gap / max(abs(cmp.joint), 1e-12))

    def q(v: list[float], p: float) -> float:
        return float(np.percentile(v, p)) if v else 0.0

    return {
        "instances": float(done), "interacting": float(inter), "joint_feasible": float(feasible),
        "prioritized_failed": float(failed), "optimal": float(optimal),
        "suboptimal": float(len(gaps)), "gap_median": q(gaps, 50), "gap_p90": q(gaps, 90),
        "gap_max": q(gaps, 100), "rel_gap_median": q(rel, 50), "rel_gap_max": q(rel, 100),
        "violations": float(violations),
        "best_order_optimal": float(best_optimal),
        "best_order_suboptimal": float(len(best_gaps)),
        "best_order_gap_median": q(best_gaps, 50),
    }
