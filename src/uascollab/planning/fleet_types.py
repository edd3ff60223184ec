"""Data types and helpers of fleet planning (:mod:`uascollab.planning.fleet`).

:class:`UASSpec` (one vehicle), :class:`FleetParams` (coordination parameters),
:class:`UASPlan` and :class:`FleetStep` (the decisions of one step), and two helpers:
:func:`moves_to_goal` (the distance of the priority rule) and :func:`path_conflicts`
(the conflict rule, for checks).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import shortest_path

from uascollab.errors import PlanningError
from uascollab.planning.fleet_mdp import IntArray
from uascollab.planning.planner import Cell
from uascollab.planning.states import StateRegion
from uascollab.planning.transitions import allowed_moves, successor_index
from uascollab.workplace.grid import Grid

Status = Literal["planned", "truncated", "conflict", "arrived", "independent"]


@dataclass(frozen=True)
class UASSpec:
    """One vehicle of the fleet.

    Attributes
    ----------
    name : str
    start, goal : tuple of int
        0-based cells; the MDP's state set joins them (``PlannerParams.region``).
    priority : int, optional
        Explicit priority for ``FleetParams.priority = "fixed"`` (smaller is higher).
    departure : int
        First step at which the UAS is in the air (used by simulation drivers).
    """

    name: str
    start: Cell
    goal: Cell
    priority: int | None = None
    departure: int = 0


@dataclass(frozen=True)
class FleetParams:
    """Coordination parameters (see the module docstring).

    Attributes
    ----------
    coordination : {"prioritized", "independent"}
    separation : int
        Minimum separation, cells (Chebyshev): two UAS at the same layer must be more
        than ``separation`` cells apart. >= 1.
    priority : {"nearest", "farthest", "fixed"}
    patience : int
        Consecutive steps blocked by the fleet before a promotion, >= 1.
    deadlock_after : int, optional
        Consecutive steps without any move (with a UAS blocked by the fleet) before
        ``deadlock``; default ``patience · (n + 1)``.
    """

    coordination: Literal["prioritized", "independent"] = "prioritized"
    separation: int = 1
    priority: Literal["nearest", "farthest", "fixed"] = "nearest"
    patience: int = 3
    deadlock_after: int | None = None

    def __post_init__(self) -> None:
        if self.coordination not in ("prioritized", "independent"):
            raise PlanningError(
                f"coordination must be 'prioritized' or 'independent', got {self.coordination!r}"
            )
        if int(self.separation) < 1:
            raise PlanningError(
                f"separation must be >= 1 cell (swap conflicts are then excluded by the "
                f"per-layer rule), got {self.separation}"
            )
        if self.priority not in ("nearest", "farthest", "fixed"):
            raise PlanningError(
                f"priority must be 'nearest', 'farthest' or 'fixed', got {self.priority!r}"
            )
        if int(self.patience) < 1:
            raise PlanningError(f"patience must be >= 1, got {self.patience}")
        if self.deadlock_after is not None and int(self.deadlock_after) < 1:
            raise PlanningError(f"deadlock_after must be >= 1, got {self.deadlock_after}")


@dataclass(frozen=True)
class UASPlan:
    """One UAS's decision at one step.

    Attributes
    ----------
    name : str
    action : int
        Index into :data:`~uascollab.workplace.grid.ACTIONS`.
    action_name : str
    next_cell : tuple of int
    path : ndarray of int64, shape (n_tau, 2)
        Predicted cells at layers ``τ = 1 .. n_τ`` (greedy rollout), ``path[0]`` the
        current cell, ``path[1] = next_cell``.
    value : float
        ``V(r̄_U(k), 1)`` of the solve the action comes from, cost units.
    status : {"planned", "truncated", "conflict", "arrived", "independent"}
        ``planned``: conflict-free over the whole horizon; ``truncated``: over the first
        ``depth`` layers only; ``conflict``: no conflict-free next step.
    depth : int
        Layers (after the current one) over which the path is conflict-free.
    rank : int
        Position in the priority order (0 is the highest).
    fleet_blocked : bool
        Hovers though its independent plan would move.
    solve_ms : float
        Wall time of this UAS's solves and rollout, milliseconds.
    yielding : bool
        The plan also avoids the *wanted* paths of higher-priority UAS held back by this
        UAS's zone (it clears the way).
    """

    name: str
    action: int
    action_name: str
    next_cell: Cell
    path: IntArray
    value: float
    status: Status
    depth: int
    rank: int
    fleet_blocked: bool
    solve_ms: float
    yielding: bool = False


@dataclass(frozen=True)
class FleetStep:
    """The fleet's decision at step ``k``.

    Attributes
    ----------
    k : int
    plans : dict of str to UASPlan
    order : tuple of str
        Priority order used, highest first.
    deadlock : bool
        The deadlock rule fired (module docstring).
    stalled : tuple of str
        UAS blocked by the fleet at this step.
    promoted : tuple of str
        UAS promoted at this step (effective from the next step).
    plan_ms : float
        Wall time of the whole step, milliseconds.
    """

    k: int
    plans: dict[str, UASPlan]
    order: tuple[str, ...]
    deadlock: bool
    stalled: tuple[str, ...]
    promoted: tuple[str, ...]
    plan_ms: float

    @property
    def actions(self) -> dict[str, int]:
        """Action index per UAS."""
        return {n: p.action for n, p in self.plans.items()}

    @property
    def next_cells(self) -> dict[str, Cell]:
        """Cell reached by each UAS's action."""
        return {n: p.next_cell for n, p in self.plans.items()}


def moves_to_goal(grid: Grid, region: StateRegion, goal: Cell) -> NDArray[np.float64]:
    """Fewest moves (Algorithm 1) from every box cell to ``goal``, shape ``region.shape``.

    ``+inf`` off the state set. Breadth-first search on the move graph, which is
    symmetric (see :func:`~uascollab.planning.states.reachable`).
    """
    allowed = allowed_moves(region.mask, region.crop(grid.obstacles))
    n = region.mask.size
    rows, cols = [], []
    for a in range(8):
        src = np.flatnonzero(allowed[a])
        rows.append(src)
        cols.append(successor_index(src, a, region.shape))
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))
    gi = int(np.ravel_multi_index(region.to_box(goal), region.shape))
    d = shortest_path(graph, directed=True, unweighted=True, indices=gi)
    out: NDArray[np.float64] = np.asarray(d, dtype=np.float64).reshape(region.shape)
    return out


def path_conflicts(paths: Mapping[str, IntArray], separation: int = 1,
                   first_layer: int = 1) -> list[tuple[str, str, int]]:
    """Pairs of paths closer than ``separation + 1`` cells (Chebyshev) at some layer.

    Parameters
    ----------
    paths : mapping of str to ndarray of int, shape (n_tau, 2)
        One cell per layer; all the same length.
    separation : int
    first_layer : int
        First layer checked (``0`` also checks the current cells).

    Returns
    -------
    list of (str, str, int)
        ``(a, b, t)`` for each conflicting pair and layer, ``a < b`` in name order.
    """
    names = sorted(paths)
    out: list[tuple[str, str, int]] = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            d = np.abs(paths[a] - paths[b]).max(axis=1)
            for t in np.flatnonzero(d[first_layer:] <= separation):
                out.append((a, b, int(t) + first_layer))
    return out
