"""Exact solution of the discounted Bellman equation (Eq. 24, with γ per docs/paper-readings.md).

``V(s) = C(s) + γ min_a V(F(s, a))``: the cost is that of the current state, the action
only chooses the successor. Because every move advances ``τ -> τ + 1`` and the last
layer is absorbing (Algorithm 1, line 30: ``s⁺ = s`` for every action, so the UAS cannot
move on it), the equation is solved exactly in one backward pass:

* last layer, closed form: ``V(r̄, n_τ) = C(r̄, n_τ) / (1 − γ)`` (the geometric tail of
  staying forever);
* ``τ = n_τ − 1, …, 1``: ``V(·, τ) = C(·, τ) + γ min_a V(F(·, a), τ + 1)``, one vectorised
  operation per layer over the nine shifted views of ``V(·, τ + 1)``; a move that is not
  allowed leaves the UAS in place, which is the ``O`` view, so it is simply masked out.

Cells that are not states hold ``+inf``. ``γ`` must lie in ``[0, 1)``: with ``γ = 1`` the
absorbing tail diverges (docs/paper-readings.md, Eq. 24).

:func:`value_iteration` is the plain reference: Jacobi sweeps of the same equation over
all of ``S_{i,g}`` from ``V = 0`` until the sup-norm change guarantees the tolerance.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uascollab.arrays import integer, real_number, require_finite
from uascollab.errors import PlanningError
from uascollab.planning import _kernels
from uascollab.planning.transitions import STAY, move_slices
from uascollab.workplace.grid import ACTION_DELTAS

FloatArray = NDArray[np.floating]


def check_gamma(gamma: float) -> float:
    """Return ``gamma`` as float after checking ``0 <= gamma < 1``.

    ``γ = 1`` would make the absorbing last layer's value ``C / (1 - γ)`` infinite;
    ``γ = 0`` is the greedy one-step planner (every action ties on the current cell).
    """
    g = real_number(gamma, "gamma", PlanningError)
    if not 0.0 <= g < 1.0:
        raise PlanningError(f"gamma must lie in [0, 1) with an absorbing last layer, got {gamma}")
    return g


def check_cost_allowed(cost: FloatArray, allowed: NDArray[np.bool_]) -> None:
    """The structure of ``cost`` and ``allowed`` (types, dtypes, shapes), O(1)."""
    if not isinstance(cost, np.ndarray) or cost.dtype not in (np.float32, np.float64):
        raise PlanningError("cost must be a float32 or float64 ndarray of shape (n_tau, n_x, "
                            f"n_y), got {_described(cost)}")
    if not isinstance(allowed, np.ndarray) or allowed.dtype != np.bool_:
        raise PlanningError("allowed must be a bool ndarray of shape (9, n_x, n_y) (from "
                            f"allowed_moves), got {_described(allowed)}")
    if cost.ndim != 3 or allowed.shape != (9, *cost.shape[1:]):
        raise PlanningError(
            f"cost must be (n_tau, n_x, n_y) and allowed (9, n_x, n_y); got "
            f"{cost.shape} and {allowed.shape}"
        )
    if cost.shape[0] < 1:
        raise PlanningError(f"n_tau must be >= 1, got {cost.shape[0]}")


def _described(value: object) -> str:
    """``value``'s type, and dtype and shape for an array, for a message."""
    if isinstance(value, np.ndarray):
        return f"{value.dtype} array of shape {value.shape}"
    return type(value).__name__


def _check_values(values: FloatArray, cost: FloatArray) -> None:
    if not isinstance(values, np.ndarray) or values.dtype.kind != "f" \
            or values.shape != cost.shape:
        raise PlanningError(f"values must be a float array of the cost's shape {cost.shape} "
                            f"(from backward_induction), got {_described(values)}")


class _Plan:
    """Index tables for the numpy backward induction (built once per move-mask array)."""

    def __init__(self, allowed: NDArray[np.bool_]) -> None:
        states = allowed[STAY]
        shape = states.shape
        self.shape = shape
        self.slices = [st for a, st in enumerate(move_slices(shape)) if a != STAY]
        self.off_states = np.flatnonzero(~states)
        # Cells where a plain shifted minimum would be wrong: a diagonal whose target is a
        # state (finite value) but whose corner is blocked. Handled by an exact gather.
        wrong = np.zeros(shape, dtype=bool)
        for a, (src, tgt) in enumerate(move_slices(shape)):
            dx, dy = ACTION_DELTAS[a]
            if dx and dy:
                wrong[src] |= states[src] & states[tgt] & ~allowed[a][src]
        self.fix = np.flatnonzero(wrong)
        fx, fy = np.unravel_index(self.fix, shape)
        ok = allowed[:, fx, fy]  # (9, m)
        tx = np.where(ok, fx[None, :] + ACTION_DELTAS[:, 0:1], fx[None, :])
        ty = np.where(ok, fy[None, :] + ACTION_DELTAS[:, 1:2], fy[None, :])
        self.fix_succ = np.ravel_multi_index((tx, ty), shape)
        self.flags: NDArray[np.uint16] | None = None


_PLAN_CACHE: dict[int, tuple[NDArray[np.bool_], _Plan]] = {}


def _plan_for(allowed: NDArray[np.bool_]) -> _Plan:
    hit = _PLAN_CACHE.get(id(allowed))
    if hit is not None and hit[0] is allowed:
        return hit[1]
    plan = _Plan(allowed)
    if len(_PLAN_CACHE) > 16:
        _PLAN_CACHE.clear()
    _PLAN_CACHE[id(allowed)] = (allowed, plan)
    return plan


def backward_induction(
    cost: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    out: FloatArray | None = None,
    backend: str = "auto",
) -> FloatArray:
    """Optimal values over the whole horizon by one backward pass.

    Parameters
    ----------
    cost : ndarray, shape (n_tau, n_x, n_y), float32 or float64
        ``C(r̄, τ)`` of Eq. 23 (layer ``t`` is ``τ = t + 1``).
    allowed : ndarray of bool, shape (9, n_x, n_y)
        Move masks from :func:`~uascollab.planning.transitions.allowed_moves`; the ``O``
        entry is the state set itself. Index tables derived from it are cached per
        array object, so pass the same (read-only) array between replans.
    gamma : float
        Discount factor in [0, 1).
    out : ndarray, shape (n_tau, n_x, n_y), optional
        C-contiguous buffer for the result, same dtype as ``cost`` (reuse it between
        replans).
    backend : {"auto", "numpy", "numba"}
        ``"numba"`` runs the kernel of :mod:`uascollab.planning._kernels` (numba must be
        installed; multi-threaded on large layers, bit-identical to numpy); ``"auto"``
        uses it when available.

    Returns
    -------
    ndarray, shape (n_tau, n_x, n_y), dtype of ``cost``
        ``V(r̄, τ)`` on states, ``+inf`` elsewhere.

    Raises
    ------
    PlanningError
        If ``cost`` or ``allowed`` is not an array of the dtype and shape above, ``cost``
        holds a NaN or ``-inf`` (``+inf``, a cell never to be entered, is allowed),
        ``gamma`` is not a number in [0, 1) or ``out`` does not fit.
    """
    check_cost_allowed(cost, allowed)
    require_finite(cost, "cost", PlanningError, allow_posinf=True)
    return solve_values(cost, allowed, gamma, out, backend)


def solve_values(
    cost: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    out: FloatArray | None = None,
    backend: str = "auto",
) -> FloatArray:
    """:func:`backward_induction` without the scan of ``cost`` for NaN (O(1) checks only).

    For the planners, which call it every replan on a cost built from a heat map they
    have checked already.
    """
    check_cost_allowed(cost, allowed)
    g = check_gamma(gamma)
    if backend not in ("auto", "numpy", "numba"):
        raise PlanningError(f"backend must be 'auto', 'numpy' or 'numba', got {backend!r}")
    cost = np.ascontiguousarray(cost)
    if out is None:
        out = np.empty_like(cost)
    if out.shape != cost.shape or out.dtype != cost.dtype or not out.flags.c_contiguous:
        raise PlanningError(
            f"out must be C-contiguous {cost.dtype} of shape {cost.shape}, "
            f"got {out.dtype} {out.shape}"
        )
    plan = _plan_for(allowed)
    use_numba = backend == "numba" or (backend == "auto" and _kernels.HAVE_NUMBA)
    if use_numba:
        if plan.flags is None:
            plan.flags = _kernels.pack_flags(allowed)
        return _kernels.backward_induction_numba(cost, plan.flags, g, out)
    kind = cost.dtype.type
    np.multiply(cost[-1], kind(1.0 / (1.0 - g)), out=out[-1])
    out[-1].ravel()[plan.off_states] = np.inf
    gam = kind(g)
    with np.errstate(invalid="ignore"):  # γ = 0: 0 · inf off the set, overwritten below
        _numpy_layers(cost, out, plan, gam)
    return out


def _numpy_layers(cost: FloatArray, out: FloatArray, plan: _Plan, gam: np.floating) -> None:
    n_tau = cost.shape[0]
    for t in range(n_tau - 2, -1, -1):
        nxt = out[t + 1]
        acc = out[t]
        np.copyto(acc, nxt)  # the O action (and every move that stays)
        for src, tgt in plan.slices:  # moves into non-states read +inf: harmless
            np.minimum(acc[src], nxt[tgt], out=acc[src])
        if plan.fix.size:
            acc.ravel()[plan.fix] = nxt.ravel()[plan.fix_succ].min(axis=0)
        np.multiply(acc, gam, out=acc)
        np.add(acc, cost[t], out=acc)
        acc.ravel()[plan.off_states] = np.inf  # after: with γ = 0, 0 · inf would be nan


def q_values(
    cost: FloatArray,
    values: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    cell: tuple[int, int],
    layer: int = 0,
) -> NDArray[np.float64]:
    """``Q(s, a) = C(s) + γ V(F(s, a))`` for the nine actions at one state (Eq. 25).

    Parameters
    ----------
    cost, values : ndarray, shape (n_tau, n_x, n_y)
    allowed : ndarray of bool, shape (9, n_x, n_y)
    gamma : float
    cell : tuple of int
        State cell in the arrays' coordinates.
    layer : int
        0-based layer ``t`` (``τ = t + 1``).

    Returns
    -------
    ndarray of float64, shape (9,)
        In :data:`ACTIONS` order; on the last layer all equal ``V`` (absorbing).

    Raises
    ------
    PlanningError
        If the arrays are not those of :func:`backward_induction`, ``gamma`` is not in
        [0, 1), ``cell`` is not two integers inside the grid or ``layer`` not an integer
        in ``0..n_tau - 1``.
    """
    check_cost_allowed(cost, allowed)
    _check_values(values, cost)
    g = check_gamma(gamma)
    n_tau, nx, ny = cost.shape
    try:
        cx, cy = cell
    except (TypeError, ValueError):
        raise PlanningError(f"cell must be two integers (ix, iy), got {cell!r}") from None
    x = integer(cx, "cell[0]", PlanningError, low=0, high=nx - 1)
    y = integer(cy, "cell[1]", PlanningError, low=0, high=ny - 1)
    layer = integer(layer, "layer", PlanningError, low=0, high=n_tau - 1)
    return _q_values(cost, values, allowed, g, (x, y), layer)


def _q_values(cost: FloatArray, values: FloatArray, allowed: NDArray[np.bool_], gamma: float,
              cell: tuple[int, int], layer: int) -> NDArray[np.float64]:
    """:func:`q_values` unchecked, for the planners' own arrays every step."""
    x, y = cell
    if layer == cost.shape[0] - 1:
        return np.full(9, float(values[layer, x, y]))
    ok = allowed[:, x, y]
    tx = np.where(ok, x + ACTION_DELTAS[:, 0], x)
    ty = np.where(ok, y + ACTION_DELTAS[:, 1], y)
    return float(cost[layer, x, y]) + float(gamma) * values[layer + 1, tx, ty].astype(np.float64)


def greedy_policy(
    cost: FloatArray, values: FloatArray, allowed: NDArray[np.bool_], gamma: float
) -> NDArray[np.int8]:
    """The argmin policy of Eq. 25 over every state (ties: first action in ACTIONS order).

    Returns
    -------
    ndarray of int8, shape (n_tau, n_x, n_y)
        Action indices; ``O`` (8) on the last layer and off the state set.

    Raises
    ------
    PlanningError
        As :func:`q_values` (``gamma`` is checked, though the argmin does not use it).
    """
    check_cost_allowed(cost, allowed)
    _check_values(values, cost)
    check_gamma(gamma)
    n_tau, nx, ny = cost.shape
    pol = np.full((n_tau, nx, ny), STAY, dtype=np.int8)
    slices = move_slices((nx, ny))
    for t in range(n_tau - 1):
        nxt = values[t + 1]
        q = np.broadcast_to(nxt, (9, nx, ny)).copy()
        for a, (src, tgt) in enumerate(slices):
            np.copyto(q[a][src], nxt[tgt], where=allowed[a][src])
        pol[t] = np.where(allowed[STAY], np.argmin(q, axis=0), STAY)
    return pol


def value_iteration(
    cost: FloatArray,
    allowed: NDArray[np.bool_],
    gamma: float,
    tol: float = 1e-9,
    max_iter: int = 100_000,
) -> tuple[FloatArray, int]:
    """Plain value iteration of Eq. 24 (with γ) over all of ``S_{i,g}``: the reference.

    Jacobi sweeps ``V ← C + γ min_a V∘F(·, a)`` over every layer at once, starting from
    ``V = 0``, stopped when ``‖ΔV‖∞ ≤ tol (1 − γ) / γ`` so that ``‖V − V*‖∞ ≤ tol``.

    Parameters
    ----------
    cost, allowed, gamma
        As in :func:`backward_induction`.
    tol : float
        Absolute tolerance on the values, cost units.
    max_iter : int
        Sweep budget.

    Returns
    -------
    values : ndarray, shape (n_tau, n_x, n_y)
        ``+inf`` off the state set.
    sweeps : int
        Sweeps performed.

    Raises
    ------
    PlanningError
        If the budget is exhausted before convergence, or an argument is unusable (as in
        :func:`backward_induction`; ``tol`` must be positive and ``max_iter`` at least 1).
    """
    check_cost_allowed(cost, allowed)
    require_finite(cost, "cost", PlanningError, allow_posinf=True)
    g = check_gamma(gamma)
    if g == 0.0:  # the stopping threshold tol (1 - γ) / γ divided by zero
        raise PlanningError("value_iteration needs gamma in (0, 1), got 0 (backward_induction "
                            "solves gamma = 0)")
    real_number(tol, "tol", PlanningError, low=0.0, low_open=True)
    max_iter = integer(max_iter, "max_iter", PlanningError, low=1)
    states = allowed[STAY]
    _, nx, ny = cost.shape
    v = np.where(states, 0.0, np.inf).astype(cost.dtype)
    v = np.broadcast_to(v, cost.shape).copy()
    slices = [(s, t, allowed[a][s]) for a, (s, t) in enumerate(move_slices((nx, ny))) if a != STAY]
    thresh = tol * (1.0 - g) / g
    best = np.empty_like(v)
    on = np.broadcast_to(states, cost.shape)
    for sweep in range(1, max_iter + 1):
        # successor layer of every layer: t + 1, and the last one itself (absorbing)
        nxt = np.concatenate([v[1:], v[-1:]], axis=0)
        np.copyto(best, nxt)
        for src, tgt, ok in slices:
            # moves exist on every layer but the last
            sub = best[:-1][(slice(None), *src)]
            np.minimum(sub, nxt[:-1][(slice(None), *tgt)], out=sub, where=ok)
        new = cost + g * best
        with np.errstate(invalid="ignore"):
            diff = float(np.max(np.abs(new - v), where=on, initial=0.0))
        v = new
        if diff <= thresh:
            return v, sweep
    raise PlanningError(f"value iteration did not converge in max_iter={max_iter} sweeps")
