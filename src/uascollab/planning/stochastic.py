"""The MDP with slip transitions (the paper's future work), solved by backward induction.

Slip model (a choice, documented in docs/planning.md): a move action ``a`` (E ... SE)
reaches its own target with probability ``1 − slip`` and the target of each of the two
neighbouring headings (``a ± 45°``) with probability ``slip / 2``; each outcome follows the
deterministic rule of Algorithm 1 (an illegal move leaves the UAS in place). ``O``
(hovering) does not slip. ``slip = 0`` gives back the deterministic MDP exactly.

Bellman equation, per layer and vectorised over the states:
``V(s) = C(s) + γ min_a Σ_j W[a, j] V(F(s, j))`` with ``W`` the 9×9 outcome matrix,
``V = C / (1 − γ)`` on the absorbing last layer.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uascollab.arrays import real_number
from uascollab.errors import PlanningError
from uascollab.planning.solve import check_cost_allowed, check_gamma
from uascollab.planning.transitions import STAY
from uascollab.workplace.grid import ACTION_DELTAS

FloatArray = NDArray[np.floating]


def slip_matrix(slip: float) -> NDArray[np.float64]:
    """Outcome probabilities ``W[a, j]``: action ``a`` executes as action ``j``.

    Parameters
    ----------
    slip : float
        Probability in [0, 1] that a move slips to one of its two neighbouring headings.

    Returns
    -------
    ndarray, shape (9, 9)
        Row-stochastic; the ``O`` row is the unit vector of ``O``.
    """
    p = real_number(slip, "slip", PlanningError, low=0.0, high=1.0)
    w = np.zeros((9, 9))
    for a in range(8):
        w[a, a] += 1.0 - p
        w[a, (a + 1) % 8] += p / 2.0
        w[a, (a - 1) % 8] += p / 2.0
    w[STAY, STAY] = 1.0
    return w


def successor_table(allowed: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Flat indices of the state cells and of their nine deterministic successors.

    Returns
    -------
    states : ndarray of intp, shape (m,)
        Flat (C-order) indices of the state cells.
    succ : ndarray of intp, shape (9, m)
        Flat index each action leads to (the cell itself when the move is not allowed).
    """
    shape = allowed.shape[1:]
    states = np.flatnonzero(allowed[STAY])
    sx, sy = np.unravel_index(states, shape)
    ok = allowed[:, sx, sy]
    tx = np.where(ok, sx[None, :] + ACTION_DELTAS[:, 0:1], sx[None, :])
    ty = np.where(ok, sy[None, :] + ACTION_DELTAS[:, 1:2], sy[None, :])
    return states, np.ravel_multi_index((tx, ty), shape)


def stochastic_backward_induction(
    cost: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    slip: float,
    table: tuple[NDArray[np.intp], NDArray[np.intp]] | None = None,
    out: FloatArray | None = None,
) -> FloatArray:
    """Optimal expected values of the slip MDP over the whole horizon.

    Parameters
    ----------
    cost : ndarray, shape (n_tau, n_x, n_y)
        Eq. 23.
    allowed : ndarray of bool, shape (9, n_x, n_y)
        Move masks.
    gamma : float
        Discount in [0, 1).
    slip : float
        Slip probability in [0, 1].
    table : tuple, optional
        :func:`successor_table` of ``allowed`` (pass it to avoid rebuilding it).
    out : ndarray, shape (n_tau, n_x, n_y), optional
        Result buffer.

    Returns
    -------
    ndarray, shape (n_tau, n_x, n_y)
        ``+inf`` off the state set.
    """
    check_cost_allowed(cost, allowed)
    g = check_gamma(gamma)
    w = slip_matrix(slip).astype(cost.dtype)
    states, succ = table if table is not None else successor_table(allowed)
    n_tau = cost.shape[0]
    if out is None:
        out = np.empty_like(cost)
    out.fill(np.inf)
    flat_c = cost.reshape(n_tau, -1)
    flat_v = out.reshape(n_tau, -1)
    flat_v[-1, states] = flat_c[-1, states] / cost.dtype.type(1.0 - g)
    gam = cost.dtype.type(g)
    for t in range(n_tau - 2, -1, -1):
        outcomes = flat_v[t + 1][succ]  # (9, m), finite: successors are states
        q = w @ outcomes
        flat_v[t, states] = flat_c[t, states] + gam * q.min(axis=0)
    return out


def stochastic_q_values(
    cost: FloatArray,
    values: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    slip: float,
    cell: tuple[int, int],
) -> NDArray[np.float64]:
    """Expected ``Q(s, a)`` of the nine actions at ``(cell, τ = 1)``; shape (9,)."""
    x, y = int(cell[0]), int(cell[1])
    ok = allowed[:, x, y]
    tx = np.where(ok, x + ACTION_DELTAS[:, 0], x)
    ty = np.where(ok, y + ACTION_DELTAS[:, 1], y)
    nxt = values[1, tx, ty].astype(np.float64)
    return float(cost[0, x, y]) + float(gamma) * (slip_matrix(slip) @ nxt)
