"""Bayesian goal inference for a Boltzmann-rational walker (a second intention model).

A walker heading for goal ``g`` is modelled as noisily rational with rationality
(confidence) ``β``: trajectories that waste distance are exponentially less likely.
With the cost-to-go ``V_g`` (cells; chosen by the map, ``metric="auto"``: the
Euclidean distance to ``g`` on a grid without obstacles, the shortest 8-connected
distance over free cells when there are walls) and the hard-min (Bellman)
approximation of the normaliser, the goal posterior after observing
``ξ = x_0 … x_T`` is

``P(g | ξ, β) ∝ P(g) · exp(-β (C(ξ) + V_g(x_T) - V_g(x_0)))``,

where ``C(ξ)`` is the cost so far. ``C(ξ)`` is the same for every goal and cancels, so
it is not computed; what remains is how much closer to each goal the walker got.

**β inferred online** (Fisac et al., RSS 2018, "Probabilistically safe robot planning
with confidence-based human predictions"): ``β`` ranges over a grid with a prior, and
the observed path, resampled into a chain of 8-connected cell moves ``u_i`` from cells
``x_i``, is scored by the exactly normalised per-move likelihood
``P(u | x, g, β) = exp(-β Q_g(x, u)) / Σ_{u'} exp(-β Q_g(x, u'))`` with
``Q_g(x, u) = ‖u‖ + V_g(x + u)`` over the in-grid neighbours. The joint posterior over
``(g, β)`` is marginalised to give ``P(g | ξ)``; :meth:`BoltzmannIntention.beta_belief`
returns the confidence over ``β``. (The normaliser matters here: without it, the
approximate likelihood always prefers ``β → 0``.)

Geodesic cost-to-go fields come from :func:`scipy.sparse.csgraph.dijkstra` on the grid
graph (no corner cutting, as in ``docs/CONVENTIONS.md``) and are cached per grid and
goal (the 8-connected distance is octagonal, up to 8 % longer than the straight line in
open space, which is why open maps use the Euclidean one). At a real-valued position
the geodesic field is interpolated bilinearly (exact at cell centres);
positions off the grid are clipped to it and pay the distance clipped; obstacle
cells take the value of their nearest free cell plus the distance to it, and cells not
connected to the goal a finite penalty (largest finite value + ``n_x + n_y``).
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from uascollab.errors import PerceptionError
from uascollab.perception.intention import (
    _normalise_log,
    check_goals,
    check_observed,
    checked_goal_inputs,
)
from uascollab.workplace import ACTION_DELTAS, Grid

if TYPE_CHECKING:
    from scipy import sparse

_MOVES = ACTION_DELTAS[:8]
_MOVE_COST = np.hypot(_MOVES[:, 0], _MOVES[:, 1]).astype(np.float64)
#: Positions are clipped to this many cells around the grid before any arithmetic.
_FAR = 1.0e6


#: How the desired-path distance is measured: ``"auto"`` (chosen by the map, see
#: :func:`resolve_metric`), ``"euclidean"`` or ``"geodesic"`` (8-connected, around walls).
Metric = Literal["auto", "euclidean", "geodesic"]


def resolve_metric(grid: Grid, metric: str) -> Literal["euclidean", "geodesic"]:
    """``"auto"`` → ``"euclidean"`` on an obstacle-free grid, else ``"geodesic"``.

    The one rule by which every desired-path model (``boltzmann``, ``heading``, the
    logits) chooses its distance.
    """
    if metric == "auto":
        return "geodesic" if bool(np.any(grid.obstacles)) else "euclidean"
    if metric not in ("euclidean", "geodesic"):
        raise PerceptionError(f"metric must be 'auto', 'euclidean' or 'geodesic', got {metric!r}")
    return metric  # type: ignore[return-value]


def grid_graph(grid: Grid) -> sparse.csr_matrix:
    """The 8-connected move graph of ``grid`` (weights 1 and √2, no corner cutting).

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n_x n_y, n_x n_y)
        ``G[i, j]`` is the cost of the move from flat cell ``i = ix * n_y + iy`` to ``j``.
    """
    from scipy import sparse  # lazily: only walled maps need it (0.1-0.3 s to import)

    nx, ny = grid.shape
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    cells = np.stack([ix.ravel(), iy.ravel()], axis=-1)
    rows, cols, vals = [], [], []
    for d, c in zip(_MOVES, _MOVE_COST, strict=True):  # 8 moves, each vectorised
        ok = grid.move_allowed(cells, d)
        src = cells[ok]
        dst = src + d
        rows.append(src[:, 0] * ny + src[:, 1])
        cols.append(dst[:, 0] * ny + dst[:, 1])
        vals.append(np.full(src.shape[0], c))
    n = nx * ny
    return sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )


#: Largest rationality β accepted: ``β · cost`` stays far from float64's overflow for any
#: grid's costs (1e308 validated and then overflowed at run time).
MAX_BETA = 1.0e6

class DistanceFields:
    """Cost-to-go fields ``V_g`` (cells) per grid and goal, computed once and cached."""

    def __init__(self) -> None:
        self._clear()

    def _clear(self) -> None:
        self._graphs: weakref.WeakKeyDictionary[Grid, sparse.csr_matrix] = (
            weakref.WeakKeyDictionary()
        )
        self._fields: weakref.WeakKeyDictionary[
            Grid, dict[tuple[int, int], NDArray[np.float64]]
        ] = weakref.WeakKeyDictionary()
        self._euclid: weakref.WeakKeyDictionary[
            Grid, dict[tuple[int, int], NDArray[np.float64]]
        ] = weakref.WeakKeyDictionary()

    def __getstate__(self) -> dict[str, object]:
        # Weak references cannot be pickled (a Boltzmann, heading or logit model, and a
        # Gymnasium environment or closed loop using one, could not be sent to a worker
        # process); the fields are a cache, rebuilt on demand, as PathCache's paths.
        # (Not an empty dict: pickle skips __setstate__ for a false state.)
        return {"cache": "rebuilt on demand"}

    def __setstate__(self, state: dict[str, object]) -> None:
        self._clear()

    def raw(self, grid: Grid, goal: ArrayLike) -> NDArray[np.float64]:
        """Shortest-path distance to ``goal`` from every cell, ``inf`` if unreachable.

        Returns
        -------
        ndarray, shape (n_x, n_y)
            Cells; ``inf`` on obstacles and cells not connected to ``goal``.
        """
        g = np.asarray(goal, dtype=np.int64).reshape(2)
        if not (bool(grid.in_bounds(g)) and bool(grid.is_free(g))):
            raise PerceptionError(f"goal cell {g.tolist()} is off the grid or an obstacle")
        graph = self._graphs.get(grid)
        if graph is None:
            graph = grid_graph(grid)
            self._graphs[grid] = graph
        from scipy.sparse import csgraph  # lazily, as in grid_graph

        # Moves are symmetric, so the distance *from* g equals the cost-to-go *to* g.
        dist = csgraph.dijkstra(graph, directed=True, indices=int(g[0] * grid.n_y + g[1]))
        return np.asarray(dist, dtype=np.float64).reshape(grid.shape)

    def filled(self, grid: Grid, goal: ArrayLike) -> NDArray[np.float64]:
        """Finite cost-to-go field (obstacles and unreachable cells filled, see module)."""
        g = np.asarray(goal, dtype=np.int64).reshape(2)
        key = (int(g[0]), int(g[1]))
        table = self._fields.setdefault(grid, {})
        out = table.get(key)
        if out is None:
            raw = self.raw(grid, g)
            finite = np.isfinite(raw)
            penalty = float(raw[finite].max()) + grid.n_x + grid.n_y
            free = grid.free
            reach = np.where(free, np.where(finite, raw, penalty), 0.0)
            from scipy import ndimage  # lazily: scipy.ndimage imports scipy.stats (~0.5 s)

            dist, (jx, jy) = ndimage.distance_transform_edt(~free, return_indices=True)
            out = np.where(free, reach, reach[jx, jy] + dist)
            out.setflags(write=False)
            table[key] = out
        return out


    def euclidean(self, grid: Grid, goal: ArrayLike) -> NDArray[np.float64]:
        """Euclidean distance from every cell centre to ``goal``, cells (cached).

        Returns
        -------
        ndarray, shape (n_x, n_y)
        """
        g = np.asarray(goal, dtype=np.int64).reshape(2)
        key = (int(g[0]), int(g[1]))
        table = self._euclid.setdefault(grid, {})
        out = table.get(key)
        if out is None:
            ix, iy = np.meshgrid(np.arange(grid.n_x), np.arange(grid.n_y), indexing="ij")
            out = np.hypot(ix - g[0], iy - g[1]).astype(np.float64)
            out.setflags(write=False)
            table[key] = out
        return out


def field_at(field: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cost-to-go at real-valued positions: bilinear interpolation of the cell values.

    Parameters
    ----------
    field : ndarray, shape (n_x, n_y)
        Finite field (see :meth:`DistanceFields.filled`).
    points : ndarray, shape (..., 2)
        Positions, cells.

    Returns
    -------
    ndarray, shape (...,)
        Cells; exact at cell centres; off-grid points are clipped to the grid and add
        the (Euclidean) distance clipped.
    """
    nx, ny = field.shape
    p = np.clip(points, -_FAR, _FAR)
    hi = np.array([nx - 1, ny - 1], dtype=np.float64)
    c = np.clip(p, 0.0, hi)
    extra = np.hypot(*np.moveaxis(p - c, -1, 0))
    x0 = np.minimum(np.floor(c[..., 0]).astype(np.int64), max(nx - 2, 0))
    y0 = np.minimum(np.floor(c[..., 1]).astype(np.int64), max(ny - 2, 0))
    x1 = np.minimum(x0 + 1, nx - 1)
    y1 = np.minimum(y0 + 1, ny - 1)
    fx = c[..., 0] - x0
    fy = c[..., 1] - y0
    val = (
        field[x0, y0] * (1 - fx) * (1 - fy)
        + field[x1, y0] * fx * (1 - fy)
        + field[x0, y1] * (1 - fx) * fy
        + field[x1, y1] * fx * fy
    )
    return np.asarray(val + extra)


def move_chain(cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """Resample a cell sequence into a chain of 8-connected moves (repeats dropped).

    Parameters
    ----------
    cells : ndarray of int64, shape (T, 2)

    Returns
    -------
    ndarray of int64, shape (M, 2)
        ``M >= 1`` cells (for ``T >= 1``); consecutive cells differ by one move.
    """
    if cells.shape[0] == 0:
        return cells
    a = cells[:-1]
    d = np.diff(cells, axis=0)
    m = np.max(np.abs(d), axis=1)
    keep = m > 0
    a, d, m = a[keep], d[keep], m[keep]
    if m.size == 0:
        return cells[:1]
    idx = np.repeat(np.arange(m.size), m)
    i = np.arange(idx.size) - np.repeat(np.cumsum(m) - m, m) + 1  # 1..m per transition
    sub = a[idx] + np.rint(d[idx] * (i / m[idx])[:, None]).astype(np.int64)
    return np.concatenate([cells[:1], sub])


class BoltzmannIntention:
    """Goal inference for a Boltzmann-rational walker (see the module docstring).

    Parameters
    ----------
    grid : Grid
        The workplace.
    beta : float or None
        Rationality, per cell. ``None`` infers it online over ``betas``.
    betas : array_like, shape (n_β,), optional
        The β grid when inferring (default: 9 values from 0.05 to 20, geometric).
    beta_prior : array_like, shape (n_β,), optional
        Prior over ``betas`` (default uniform).
    fields : DistanceFields, optional
        Shared cost-to-go cache.
    metric : {"auto", "euclidean", "geodesic"}, default "auto"
        The cost-to-go ``V_g``: Euclidean on a grid without obstacles and geodesic
        (8-connected, around walls) with them (``"auto"``), or forced.
    """

    name = "boltzmann"

    def __init__(
        self,
        grid: Grid,
        beta: float | None = 1.0,
        betas: ArrayLike | None = None,
        beta_prior: ArrayLike | None = None,
        fields: DistanceFields | None = None,
        metric: Metric = "auto",
    ) -> None:
        self.grid = grid
        self.metric = resolve_metric(grid, metric)
        if beta is not None and not 0 <= float(beta) <= MAX_BETA:
            raise PerceptionError(f"beta must be in 0..{MAX_BETA:g} or None, got {beta} "
                                  "(a larger one overflows the likelihood)")
        self.beta = None if beta is None else float(beta)
        b = np.geomspace(0.05, 20.0, 9) if betas is None else np.asarray(betas, np.float64)
        if b.ndim != 1 or b.size == 0 or not np.all(b >= 0):
            raise PerceptionError(f"betas must be a non-empty 1-D array of values >= 0, got {b}")
        if np.any(b > MAX_BETA):
            raise PerceptionError(f"betas must be at most {MAX_BETA:g} (a larger one "
                                  f"overflows the likelihood), got {b.max()}")
        self.betas = b
        pr = np.full(b.size, 1.0 / b.size) if beta_prior is None else np.asarray(beta_prior)
        if pr.shape != b.shape or np.any(pr < 0) or not pr.sum() > 0:
            raise PerceptionError(f"beta_prior must be {b.shape} non-negative, got {pr}")
        self.beta_prior = pr / pr.sum()
        self.fields = fields if fields is not None else DistanceFields()

    def _fields(self, goals: NDArray[np.int64]) -> NDArray[np.float64]:
        """``V_g`` at every cell centre, shape (n_g, n_x, n_y), cells."""
        field = self.fields.euclidean if self.metric == "euclidean" else self.fields.filled
        return np.stack([field(self.grid, g) for g in goals])

    def cost_to_go(
        self, goals: NDArray[np.int64], points: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``V_g`` at real-valued ``points`` (shape (n, 2), cells), shape (n, n_g), cells.

        Euclidean: exact (off the grid too); geodesic: :func:`field_at` of the field.
        """
        pts = np.clip(np.asarray(points, dtype=np.float64), -_FAR, _FAR)
        if self.metric == "euclidean":
            d = pts[:, None, :] - np.asarray(goals, np.float64)[None, :, :]
            return np.asarray(np.hypot(d[..., 0], d[..., 1]))
        return np.stack([field_at(f, pts) for f in self._fields(goals)], axis=1)

    def _move_loglik(
        self, observed: NDArray[np.float64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``log P(u_0..u_M | g, β)``, shape (n_β, n_g), per-move normalised."""
        fields = self._fields(goals)
        cells = np.clip(
            np.rint(np.clip(observed, -_FAR, _FAR)), 0, np.array(self.grid.shape) - 1
        ).astype(np.int64)
        chain = move_chain(cells)
        if chain.shape[0] < 2:
            return np.zeros((self.betas.size, goals.shape[0]))
        x = chain[:-1]
        u = chain[1:] - x
        tgt = x[:, None, :] + _MOVES[None, :, :]  # (M, 8, 2)
        inside = self.grid.in_bounds(tgt)
        tx = np.clip(tgt[..., 0], 0, self.grid.n_x - 1)
        ty = np.clip(tgt[..., 1], 0, self.grid.n_y - 1)
        q = _MOVE_COST[None, None, :] + fields[:, tx, ty]  # (n_g, M, 8)
        taken = np.argmax(np.all(_MOVES[None, :, :] == u[:, None, :], axis=-1), axis=1)
        q_taken = np.take_along_axis(q, taken[None, :, None], axis=2)[..., 0]  # (n_g, M)
        bq = -self.betas[:, None, None, None] * q[None]  # (n_β, n_g, M, 8)
        bq = np.where(inside[None, None], bq, -np.inf)
        log_z = logsumexp(bq, axis=-1)  # (n_β, n_g, M)
        ll = -self.betas[:, None, None] * q_taken[None] - log_z
        return np.asarray(ll.sum(axis=-1))

    def beta_belief(
        self, observed: ArrayLike, origin: ArrayLike, goals: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Confidence over β after the observations (Fisac et al. 2018).

        Returns
        -------
        betas : ndarray, shape (n_β,)
        belief : ndarray, shape (n_β,)
            ``P(β | ξ)``, summing to 1.
        """
        obs = check_observed(observed)
        gs = check_goals(goals)
        ll = self._move_loglik(obs, gs)
        log_joint = np.log(self.beta_prior)[:, None] + ll - np.log(gs.shape[0])
        return self.betas, _normalise_log(logsumexp(log_joint, axis=1))

    def goal_probabilities(
        self,
        observed: NDArray[np.float64],
        origin: NDArray[np.int64],
        goals: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """``P(g | ξ)`` over candidate goals (see :class:`IntentionModel`).

        With a fixed ``beta``: ``∝ exp(-β (V_g(x_T) - V_g(x_0)))`` (uniform goal prior).
        With ``beta=None``: the joint ``(g, β)`` posterior marginalised over β.
        """
        obs, gs, trivial = checked_goal_inputs(observed, goals)
        if trivial is not None:
            return trivial
        if self.beta is None:
            ll = self._move_loglik(obs, gs)
            log_joint = np.log(self.beta_prior)[:, None] + ll  # (n_β, n_g)
            return _normalise_log(logsumexp(log_joint, axis=0))
        v = self.cost_to_go(gs, np.stack([obs[0], obs[-1]]))  # (2, n_g)
        return _normalise_log(-self.beta * (v[1] - v[0]))
