"""Time-dependent A* over the time-expanded graph of the same MDP (the paper's future work).

Nodes are states ``(r̄, t)`` (``t = τ − 1``); the edges are the deterministic transitions of
Algorithm 1. The objective is *identical* to the MDP's, so on deterministic transitions
both find the same optimal cost ``V(r̄, 1)``:

``J = Σ_{t=0}^{n_τ−2} γ^t C(r̄_t, t) + γ^{n_τ−1} C(r̄_{n_τ−1}, n_τ−1) / (1 − γ)``,

the last term being the discounted tail of the absorbing last layer. Every complete path
crosses all ``n_τ`` layers, so adding a constant ``M`` to every cost adds ``M / (1 − γ)``
to every path: with ``M = −min C`` all edge weights are ``>= 0`` (``c_g < 0`` no longer
breaks a best-first search), and the optimal path is unchanged.

Heuristic (consistent): from ``(r̄, t)`` with Chebyshev distance ``D`` to the goal, the
UAS is at distance ``>= D − s`` after ``s`` more steps, so the remaining cost is at least
``Σ_s w_{t+s} L(t + s, D − s)`` with ``L(t, m)`` the least shifted cost of layer ``t`` over
the states at Chebyshev distance ``>= m`` from the goal (computed from the cost array
itself, so it holds for any cost).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from itertools import count

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError
from uascollab.planning.solve import check_gamma
from uascollab.planning.transitions import STAY
from uascollab.workplace.grid import ACTION_DELTAS

FloatArray = NDArray[np.floating]


# eq=False, as every result holding arrays: the generated == compared the arrays
# element-wise and raised numpy's 'truth value of an array is ambiguous'
@dataclass(frozen=True, eq=False)
class TDAStarResult:
    """Outcome of :func:`td_astar`.

    Attributes
    ----------
    cost : float
        Optimal discounted cost of the objective above (cost units).
    cells : ndarray of int64, shape (n_tau, 2)
        Cell at each layer, in the arrays' coordinates.
    first_action : int
        Index into :data:`ACTIONS` of the first move (``O`` if the UAS stays).
    expanded : int
        Nodes expanded.
    """

    cost: float
    cells: NDArray[np.int64]
    first_action: int
    expanded: int


def layer_weights(n_tau: int, gamma: float) -> NDArray[np.float64]:
    """``w_t = γ^t`` for ``t < n_τ − 1`` and ``γ^{n_τ−1} / (1 − γ)`` for the last layer."""
    w = float(gamma) ** np.arange(n_tau, dtype=np.float64)
    w[-1] /= 1.0 - float(gamma)
    return w


def _heuristic_table(
    shifted: NDArray[np.float64], states: NDArray[np.bool_], goal: tuple[int, int],
    w: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    n_tau, nx, ny = shifted.shape
    ix = np.arange(nx)[:, None]
    iy = np.arange(ny)[None, :]
    dist = np.maximum(np.abs(ix - goal[0]), np.abs(iy - goal[1])).astype(np.int64)
    dmax = int(dist.max())
    ring = np.full((n_tau, dmax + 1), np.inf)
    lab = (np.arange(n_tau)[:, None] * (dmax + 1) + dist[states][None, :]).ravel()
    np.minimum.at(ring.ravel(), lab, shifted[:, states].ravel())
    low = np.minimum.accumulate(ring[:, ::-1], axis=1)[:, ::-1]  # L(t, m), m >= ...
    low = np.where(np.isfinite(low), low, 0.0)
    h = np.empty((n_tau, dmax + 1))
    h[-1] = w[-1] * low[-1]
    shift_d = np.maximum(np.arange(dmax + 1) - 1, 0)
    for t in range(n_tau - 2, -1, -1):  # n_tau vectorised steps over D
        h[t] = w[t] * low[t] + h[t + 1][shift_d]
    return h, dist


def td_astar(
    cost: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    start: tuple[int, int],
    goal: tuple[int, int],
    forbidden_first: NDArray[np.bool_] | None = None,
) -> TDAStarResult:
    """Optimal path over the time-expanded graph by A* with a consistent heuristic.

    Parameters
    ----------
    cost : ndarray, shape (n_tau, n_x, n_y)
        Eq. 23 (finite on the states).
    allowed : ndarray of bool, shape (9, n_x, n_y)
        Move masks (Algorithm 1).
    gamma : float
        Discount in [0, 1).
    start, goal : tuple of int
        Cells in the arrays' coordinates; ``start`` is a state, ``goal`` steers the
        heuristic only.
    forbidden_first : ndarray of bool, shape (n_x, n_y), optional
        Cells the first move must not enter (staying is always allowed).

    Returns
    -------
    TDAStarResult
    """
    g = check_gamma(gamma)
    n_tau, nx, ny = cost.shape
    states = allowed[STAY]
    sx, sy = int(start[0]), int(start[1])
    if not (0 <= sx < nx and 0 <= sy < ny and states[sx, sy]):
        raise PlanningError(f"start cell {(sx, sy)} is not a state of the set")
    c = cost.astype(np.float64)
    cmin = float(c[:, states].min())
    shifted = c - cmin
    w = layer_weights(n_tau, g)
    h, dist = _heuristic_table(shifted, states, (int(goal[0]), int(goal[1])), w)
    deltas = [(int(dx), int(dy)) for dx, dy in ACTION_DELTAS]
    tie = count()
    # entries: (f, tie, g, t, x, y); t == n_tau marks a terminal entry
    heap: list[tuple[float, int, float, int, int, int]] = [
        (float(h[0, dist[sx, sy]]), next(tie), 0.0, 0, sx, sy)
    ]
    best: dict[tuple[int, int, int], float] = {(0, sx, sy): 0.0}
    parent: dict[tuple[int, int, int], tuple[int, int, int] | None] = {(0, sx, sy): None}
    closed: set[tuple[int, int, int]] = set()
    expanded = 0
    while heap:
        _, _, gc, t, x, y = heapq.heappop(heap)
        if t == n_tau:  # terminal: the last layer's tail was added
            path = [(x, y)]
            node = parent[(n_tau - 1, x, y)]
            while node is not None:
                path.append((node[1], node[2]))
                node = parent[node]
            cells = np.array(path[::-1], dtype=np.int64)
            step = tuple(cells[1] - cells[0]) if n_tau > 1 else (0, 0)
            first = deltas.index((int(step[0]), int(step[1])))
            return TDAStarResult(gc + cmin / (1.0 - g), cells, first, expanded)
        key = (t, x, y)
        if key in closed:
            continue
        closed.add(key)
        expanded += 1
        step_cost = gc + w[t] * shifted[t, x, y]
        if t == n_tau - 1:
            heapq.heappush(heap, (step_cost, next(tie), step_cost, n_tau, x, y))
            continue
        seen = set()
        for a, (dx, dy) in enumerate(deltas):
            tx, ty = (x + dx, y + dy) if allowed[a, x, y] else (x, y)
            if (tx, ty) in seen:
                continue
            seen.add((tx, ty))
            if t == 0 and forbidden_first is not None and a != STAY and (tx, ty) != (x, y):
                if forbidden_first[tx, ty]:
                    continue
            nk = (t + 1, tx, ty)
            if nk in closed or step_cost >= best.get(nk, np.inf):
                continue
            best[nk] = step_cost
            parent[nk] = key
            heapq.heappush(
                heap, (step_cost + float(h[t + 1, dist[tx, ty]]), next(tie), step_cost, *nk)
            )
    raise PlanningError(f"time-dependent A* found no path from cell {(sx, sy)}")  # unreachable
