"""Where will a straight walker stop? Goal posterior from the extrapolated ray (``"ray-voronoi"``).

Model
-----
The straight-line baseline picks the goal nearest the extrapolated path; this model
makes it probabilistic and lets the map decide. After observing ``x_0 … x_e`` (cells)
the walker is assumed to keep its heading ``θ_e`` (of ``x_e - x_{e-s}``, ``s =
smooth``), up to a Gaussian heading error of ``sigma`` radians, and to stop after a
remaining distance ``ρ`` it does not tell. Its goal is the region it stops in: the
Voronoi cell (nearest centre) among the origin and the candidates, on the grid (off
the grid the walker cannot stop, so those points are dropped; stopping in the origin's
cell is dropped too, since the walker left it):

``P(g | ξ) ∝ ∫∫ N(δ; 0, sigma²) p(ρ) [x_e + ρ (cos(θ_e + δ), sin(θ_e + δ)) ∈ Vor(g)] dδ dρ``,

mixed with ``eps`` of the uniform (a walker may still turn). The heading error is
integrated by Gauss-Hermite quadrature (``n_dir`` nodes), the distance on ``n_dist``
midpoints of ``[0, L]`` with ``L`` the grid diagonal. Two priors ``p(ρ)``:

* ``"uniform"``: any stopping distance on the grid alike (``P(g)`` ∝ the length of the
  ray inside ``Vor(g)``);
* ``"scale-free"``: ``p(ρ) = a / (a + ρ)²`` with ``a`` the distance walked so far
  (+1 cell): the remaining distance is as likely shorter as longer than the distance
  already walked (Gott's "Copernican" prior, the scale-free ignorance prior for a
  duration already under way). It favours near regions late in a walk.
* ``"exit"``: the walk ends where the ray leaves the grid or meets the first wall
  (``ρ_exit(δ)``, the walker leaves the view or reaches the wall it walks to) with
  probability ``w`` (``exit_weight``, default 1/2, the even choice between the two
  kinds of end), or anywhere before it, uniformly: ``p(ρ | δ) = (1 - w) U(0, ρ_exit)
  + w δ(ρ - ρ_exit)``, every heading direction with its own quadrature weight. The
  uniform prior instead stops at a point drawn uniformly on the whole diagonal, so it
  gives a region near the edge of the view only the short stretch of ray inside its
  cell and prefers the regions the ray crosses on the way; ``"exit"`` is the early-walk
  member of the three (``"ray-exit"``).

The distance prior matters (near vs far regions along the ray): ``"uniform"`` is
better early in a walk, ``"scale-free"`` late; :mod:`uascollab.perception.logit` lets
data weigh both. The Voronoi cells use Euclidean distance; on a grid with obstacles the
ray stops at the first obstacle cell (a walker does not walk through walls).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PerceptionError
from uascollab.perception.motion import MIN_STEP, _PrefixModel
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.perception.banks import RayVoronoiBank

Remaining = Literal["uniform", "scale-free", "exit"]

#: The distance priors of :func:`stop_mass` (the names of :data:`Remaining`).
REMAINING: tuple[Remaining, ...] = get_args(Remaining)


@lru_cache(maxsize=8)
def _hermite_nodes(n_dir: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Hermite nodes and normalised weights for a standard normal (cached)."""
    z, wz = np.polynomial.hermite_e.hermegauss(n_dir)
    z.flags.writeable = False
    w = wz / wz.sum()
    w.flags.writeable = False
    return z, w


def stop_mass(
    grid: Grid,
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    walked: NDArray[np.float64],
    centres: NDArray[np.float64],
    *,
    sigma: float = 0.15,
    remaining: Sequence[Remaining] = ("uniform",),
    n_dir: int = 7,
    n_dist: int = 64,
    exit_weight: float = 0.5,
    share: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Where the straight walk of each of ``n`` independent rows stops (module docstring).

    The one implementation of the model: :func:`ray_voronoi` calls it with one row per
    prefix of a track, :class:`RayVoronoiBank` with one row per human.

    Parameters
    ----------
    grid : Grid
    position : ndarray, shape (n, 2)
        Last position ``x_e`` of each row, cells.
    heading : ndarray, shape (n, 2)
        Heading vector ``x_e - x_{e-s}`` (cells; only its direction matters).
    walked : ndarray, shape (n,)
        Distance walked so far, cells (scale-free prior only).
    centres : ndarray, shape (n, 1 + n_g, 2)
        Origin then candidate centres, cells; a padded candidate placed very far away
        (e.g. ``1e9``) never gets mass.
    sigma : float, default 0.15
        Heading error, radians.
    remaining : sequence of {"uniform", "scale-free", "exit"}
        The distance priors to compute, one mass each.
    n_dir, n_dist : int
        Quadrature nodes of the heading error and of the distance (``n_dist`` midpoints
        of the grid diagonal; the ray's exit is the last of them on the grid).
    exit_weight : float, default 0.5
        ``w`` of the ``"exit"`` prior, in [0, 1].
    share : bool, default False
        Compute the mass of every prior of :data:`REMAINING` and keep it for the next
        call with ``share`` on the same grid (the same object) and the same inputs and
        parameters, whatever its ``remaining``: ``ray-voronoi``, ``ray-voronoi-near``,
        ``ray-exit`` and ``logit`` scored one after the other on a walker's prefixes
        (:func:`ray_voronoi`, :func:`~uascollab.perception.logit.logit_features`) walk
        their rays once instead of four times. The results are the same bits: each
        prior's mass is summed on its own.

    Any of ``position``, ``heading``, ``walked`` and ``centres`` may have one row
    instead of ``n``: it is used for every row.

    Returns
    -------
    mass : ndarray, shape (len(remaining), n, n_g)
        Probability mass of stopping in each candidate's Voronoi cell (before ``eps``).
    informative : ndarray of bool, shape (n,)
        False where the row has no heading, has a NaN, or the ray never stops in a
        candidate's cell.

    Raises
    ------
    PerceptionError
        For an unknown or empty ``remaining``, ``n_dir`` or ``n_dist`` below 1, or
        arrays whose shapes or numbers of rows do not fit together.
    """
    if isinstance(remaining, str) or len(remaining) == 0:
        raise PerceptionError(
            f"remaining must be a sequence of one or more of {', '.join(REMAINING)}, got "
            f"{remaining!r}"
        )
    codes = []
    for prior in remaining:
        if prior not in REMAINING:
            raise PerceptionError(
                f"remaining must be one of {', '.join(REMAINING)}, got {prior!r}"
            )
        codes.append(REMAINING.index(prior))
    if int(n_dir) < 1 or int(n_dist) < 1:
        raise PerceptionError(f"n_dir and n_dist must be >= 1, got {n_dir}, {n_dist}")
    position, heading, walked, centres = _rows(position, heading, walked, centres)
    params = (float(sigma), int(n_dir), int(n_dist), float(exit_weight))
    if share:
        key = (params, position.shape, centres.shape, position.tobytes(), heading.tobytes(),
               walked.tobytes(), centres.tobytes())  # fmt: skip
        memo = _LAST_STOPS[0]
        if memo is not None and memo[0] is grid and memo[1] == key:
            every, usable = memo[2], memo[3]
        else:
            every, usable = _stop_mass_rows(grid, position, heading, walked, centres,
                                            list(range(len(REMAINING))), *params)  # fmt: skip
            _LAST_STOPS[0] = (grid, key, every, usable)
        mass = every[codes]  # a copy: the memo is never handed out
    else:
        mass, usable = _stop_mass_rows(grid, position, heading, walked, centres, codes,
                                       *params)  # fmt: skip
    informative = usable & (mass.sum(axis=2) > 0).all(axis=0)
    return mass, informative


#: The last ``(grid, inputs, mass of every prior, moving and known rows)`` of
#: :func:`stop_mass` with ``share``.
_LAST_STOPS: list[
    tuple[Grid, tuple[Any, ...], NDArray[np.float64], NDArray[np.bool_]] | None
] = [None]


def _stop_mass_rows(
    grid: Grid,
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    walked: NDArray[np.float64],
    centres: NDArray[np.float64],
    codes: Sequence[int],
    sigma: float,
    n_dir: int,
    n_dist: int,
    exit_weight: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`stop_mass` of the priors ``codes`` (indices into :data:`REMAINING`) on rows
    checked by :func:`_rows`: the mass, and which rows move and hold no NaN."""
    z, wz = _hermite_nodes(n_dir)
    diag = float(np.hypot(*grid.shape))
    rho = (np.arange(n_dist) + 0.5) / n_dist * diag  # (S,)
    n = position.shape[0]
    mass = np.zeros((len(codes), n, centres.shape[1] - 1))
    obstacles = np.ascontiguousarray(grid.obstacles, dtype=np.bool_).view()
    obstacles.flags.writeable = False  # a grid's mask is read-only or not: one kernel
    _stop_mass_kernel()(
        position, heading, walked, centres, obstacles, bool(np.any(obstacles)), z, wz, rho,
        sigma, np.asarray(codes, dtype=np.int64), exit_weight, mass,
    )  # fmt: skip
    moving = np.linalg.norm(heading, axis=1) > MIN_STEP
    # A NaN anywhere in a row leaves it uninformative (uniform), as the sums over NaN did.
    known = ~(np.isnan(position).any(axis=1) | np.isnan(heading).any(axis=1)
              | np.isnan(centres).any(axis=(1, 2)))  # fmt: skip
    return mass, moving & known


def _rows(
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    walked: NDArray[np.float64],
    centres: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`stop_mass`'s inputs as read-only C-contiguous float64 arrays with the same
    number of rows (one row of any of them is repeated for all, as numpy broadcasting
    would).

    Always read-only: numba compiles (or loads from its cache, 0.1-0.2 s each) one
    kernel per combination of writeable and read-only arguments, and the rows of
    :func:`ray_voronoi` and of the ``logit`` features differed in one."""
    arrays = [np.asarray(a, dtype=np.float64) for a in (position, heading, walked, centres)]
    trailing = ((2,), (2,), (), (None, 2))
    names = ("position", "heading", "walked", "centres")
    for name, a, tail in zip(names, arrays, trailing, strict=True):
        if a.ndim != 1 + len(tail) or any(t is not None and a.shape[1 + i] != t
                                          for i, t in enumerate(tail)):  # fmt: skip
            want = "(n, " + ", ".join("1 + n_g" if t is None else str(t) for t in tail) + ")"
            raise PerceptionError(f"stop_mass: {name} must have shape {want if tail else '(n,)'}"
                                  f", got {a.shape}")  # fmt: skip
    try:
        n = np.broadcast_shapes(*[(a.shape[0],) for a in arrays])[0]
    except ValueError:
        raise PerceptionError(
            "stop_mass: position, heading, walked and centres must have the same number of "
            f"rows (or one), got {', '.join(str(a.shape) for a in arrays)}"
        ) from None
    if arrays[3].shape[1] < 1:
        raise PerceptionError(f"stop_mass: centres must hold the origin, got {arrays[3].shape}")
    p, h, w, c = (np.ascontiguousarray(np.broadcast_to(a, (n, *a.shape[1:]))) for a in arrays)
    for a in (p, h, w, c):
        a.flags.writeable = False  # a view of the caller's array, or our own copy
    return p, h, w, c


def _stop_mass_loops(
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    walked: NDArray[np.float64],
    centres: NDArray[np.float64],
    obstacles: NDArray[np.bool_],
    walls: bool,
    z: NDArray[np.float64],
    wz: NDArray[np.float64],
    rho: NDArray[np.float64],
    sigma: float,
    priors: NDArray[np.int64],
    exit_weight: float,
    mass: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled by numba (tested through stop_mass)
    """:func:`stop_mass`'s quadrature, adding into ``mass`` (P, n, n_g) in place.

    For each row ``t``, heading node ``k`` (angle ``θ_t + sigma z_k``) and distance node
    ``s`` (``rho_s``): the point ``x_t + rho_s (cos, sin)`` counts where it rounds to a
    cell on the grid (``walls``: and no wall or edge came before it on the ray); it goes
    to the nearest of the row's centres (origin first; a tie within a relative ``1e-12``
    is shared equally) with weight ``wz_k`` times the prior ``priors[p]`` (0 uniform: 1;
    1 scale-free: ``a / (a + rho_s)²``, ``a = walked_t + 1``; 2 exit: ``(1 - w) / m + w
    [s = last]`` over the ``m`` counted nodes of the direction, ``last`` the furthest).
    Mass that goes to the origin is dropped.
    """
    n, n_c = centres.shape[0], centres.shape[1]
    n_x, n_y = obstacles.shape[0], obstacles.shape[1]
    n_s = rho.shape[0]
    counted = np.zeros(n_s, dtype=np.bool_)
    nearest = np.zeros(n_c, dtype=np.bool_)
    share = np.zeros(priors.shape[0])
    for t in range(n):
        theta = math.atan2(heading[t, 1], heading[t, 0])
        a = walked[t] + 1.0
        for k in range(z.shape[0]):
            cos_k = math.cos(theta + sigma * z[k])
            sin_k = math.sin(theta + sigma * z[k])
            m = 0
            last = -1
            stopped = False
            for s in range(n_s):
                ix = np.rint(position[t, 0] + rho[s] * cos_k)
                iy = np.rint(position[t, 1] + rho[s] * sin_k)
                on_grid = ix >= 0 and ix < n_x and iy >= 0 and iy < n_y
                if walls:  # the ray stops at the first wall (or edge)
                    if stopped or not on_grid or obstacles[int(ix), int(iy)]:
                        stopped = True
                        on_grid = False
                counted[s] = on_grid
                if on_grid:
                    m += 1
                    last = s
            for s in range(n_s):
                if not counted[s]:
                    continue
                px = position[t, 0] + rho[s] * cos_k
                py = position[t, 1] + rho[s] * sin_k
                d_min = np.inf
                for j in range(n_c):
                    d_min = min(d_min, (px - centres[t, j, 0]) ** 2 + (py - centres[t, j, 1]) ** 2)
                bound = d_min * (1.0 + 1e-12) + 1e-12
                ties = 0
                for j in range(n_c):
                    d2 = (px - centres[t, j, 0]) ** 2 + (py - centres[t, j, 1]) ** 2
                    nearest[j] = d2 <= bound
                    ties += nearest[j]
                if ties == 0:  # NaN centres (the row is reported uninformative)
                    continue
                for p in range(priors.shape[0]):
                    if priors[p] == 0:
                        w = 1.0
                    elif priors[p] == 1:
                        w = a / (a + rho[s]) ** 2
                    else:
                        w = (1.0 - exit_weight) / m + (exit_weight if s == last else 0.0)
                    share[p] = wz[k] * w / ties
                for j in range(1, n_c):
                    if nearest[j]:
                        for p in range(priors.shape[0]):
                            mass[p, t, j - 1] += share[p]


@lru_cache(maxsize=1)
def _stop_mass_kernel() -> Any:
    """:func:`_stop_mass_loops` compiled by numba (imported on first use; cached on disk).

    Measured against the vectorised numpy form this replaced (the same sums over a
    ``(1 + n_g, n, K, S)`` array): 0.20 ms against 2.3 ms for 60 rows and 4 candidates,
    equal to 2e-13; that form is kept in the tests as the reference.
    """
    import numba

    # numpy's error model: a division by zero gives inf or NaN (as the numpy form did)
    # instead of raising.
    return numba.njit(cache=True, nogil=True, error_model="numpy")(_stop_mass_loops)


def ray_voronoi(
    grid: Grid,
    track: NDArray[np.float64],
    origin: NDArray[np.int64],
    goals: NDArray[np.int64],
    *,
    sigma: float = 0.15,
    smooth: int = 1,
    remaining: Sequence[Remaining] = ("uniform",),
    n_dir: int = 7,
    n_dist: int = 64,
    exit_weight: float = 0.5,
    last_only: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Unnormalised ``P(g | x_0 … x_e)`` of every prefix, per distance prior (module doc).

    With ``last_only`` only the last prefix (the whole track) is computed: ``T`` below
    is then 1. Each prefix is one row of :func:`stop_mass`; every prefix's rows are
    shared (``share``) with the next call on the same track (another prior, or the
    ``logit`` features).

    Returns
    -------
    mass : ndarray, shape (len(remaining), T, n_g)
        Probability mass of stopping in each candidate's Voronoi cell (before ``eps``).
    informative : ndarray of bool, shape (T,)
        False where the walker has not moved or the ray never stops in a candidate's
        cell (then the posterior is uniform).
    """
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    back = track[np.maximum(np.arange(track.shape[0]) - int(smooth), 0)]
    if last_only:
        track, back, walked = track[-1:], back[-1:], walked[-1:]
    centres = np.concatenate([np.asarray(origin, np.float64)[None], goals.astype(np.float64)])
    rows = np.broadcast_to(centres, (track.shape[0], *centres.shape))
    return stop_mass(grid, track, track - back, walked, rows, sigma=sigma,
                     remaining=remaining, n_dir=n_dir, n_dist=n_dist,
                     exit_weight=exit_weight, share=not last_only)  # fmt: skip


def stop_probabilities(
    mass: NDArray[np.float64],
    informative: NDArray[np.bool_],
    eps: float,
    valid: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Normalise a :func:`stop_mass` mass (n, n_g) and mix in ``eps`` of the uniform.

    ``valid`` (n, n_g) marks each row's real candidates (padding gets 0); default all.
    """
    ok = np.ones(mass.shape, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    n_g = np.sum(ok, axis=-1, keepdims=True).astype(np.float64)
    m = np.where(ok, mass, 0.0)
    p = m / np.where(informative, m.sum(axis=-1), 1.0)[:, None]
    p = np.where(informative[:, None], p, 1.0 / n_g)
    return np.asarray(np.where(ok, (1.0 - eps) * p + eps / n_g, 0.0))


class RayVoronoiIntention(_PrefixModel):
    """Goal = the region where the extrapolated walk stops (module docstring).

    Parameters
    ----------
    grid : Grid
        The workplace (its bounds and obstacles limit the ray).
    sigma : float, default 0.15
        Heading error, radians.
    smooth : int, default 1
        Heading from ``x_e - x_{e - smooth}``.
    remaining : {"uniform", "scale-free", "exit"}, default "uniform"
        Prior of the remaining distance.
    eps : float, default 0.02
        Weight of the uniform mixed in, in [0, 1].
    n_dir, n_dist : int
        Quadrature nodes of the heading error and of the distance.
    exit_weight : float, default 0.5
        Probability that the walk ends where the ray leaves the grid or meets a wall
        (``"exit"`` prior only), in [0, 1].
    """

    name = "ray-voronoi"

    def __init__(
        self,
        grid: Grid,
        sigma: float = 0.15,
        smooth: int = 1,
        remaining: Remaining = "uniform",
        eps: float = 0.02,
        n_dir: int = 7,
        n_dist: int = 64,
        exit_weight: float = 0.5,
    ) -> None:
        super().__init__(grid)
        if not float(sigma) >= 0 or int(smooth) < 1 or not 0.0 <= float(eps) <= 1.0:
            raise PerceptionError(
                f"need sigma >= 0, smooth >= 1, 0 <= eps <= 1; got {sigma}, {smooth}, {eps}"
            )
        if int(n_dir) < 1 or int(n_dist) < 1:
            raise PerceptionError(f"n_dir and n_dist must be >= 1, got {n_dir}, {n_dist}")
        if remaining not in REMAINING:
            raise PerceptionError(
                f"remaining must be one of {', '.join(REMAINING)}, got {remaining!r}"
            )
        if not 0.0 <= float(exit_weight) <= 1.0:
            raise PerceptionError(f"need 0 <= exit_weight <= 1, got {exit_weight}")
        self.sigma = float(sigma)
        self.smooth = int(smooth)
        self.remaining: Remaining = remaining
        self.eps = float(eps)
        self.n_dir = int(n_dir)
        self.n_dist = int(n_dist)
        self.exit_weight = float(exit_weight)

    def bank(self, n_humans: int, n_candidates: int) -> RayVoronoiBank:
        """An online :class:`~uascollab.perception.banks.RayVoronoiBank` of this model."""
        from uascollab.perception.banks import RayVoronoiBank

        return RayVoronoiBank(self, n_humans, n_candidates)

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` after the whole track only, shape (n_g,)."""
        mass, ok = ray_voronoi(
            self.grid, track, origin, goals, sigma=self.sigma, smooth=self.smooth,
            remaining=(self.remaining,), n_dir=self.n_dir, n_dist=self.n_dist,
            exit_weight=self.exit_weight, last_only=True,
        )  # fmt: skip
        return stop_probabilities(mass[0], ok, self.eps)[0]

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` for every prefix, shape (T, n_g)."""
        mass, ok = ray_voronoi(
            self.grid, track, origin, goals, sigma=self.sigma, smooth=self.smooth,
            remaining=(self.remaining,), n_dir=self.n_dir, n_dist=self.n_dist,
            exit_weight=self.exit_weight,
        )  # fmt: skip
        return stop_probabilities(mass[0], ok, self.eps)


class RayVoronoiNearIntention(RayVoronoiIntention):
    """``"ray-voronoi-near"``: :class:`RayVoronoiIntention` with the scale-free prior.

    The remaining distance follows Gott's prior ``p(ρ) = a / (a + ρ)²`` (``a`` the
    distance walked so far): a walker is as likely to be before as after the middle of
    its walk, so near regions along the ray gain weight as the walk goes on. It is the
    late-walk member of the pair (``"ray-voronoi"``'s uniform prior is the early one);
    the parameters (keywords) are those of :class:`RayVoronoiIntention`, with
    ``remaining="scale-free"`` by default.
    """

    name = "ray-voronoi-near"

    def __init__(self, grid: Grid, **params: Any) -> None:
        params.setdefault("remaining", "scale-free")
        super().__init__(grid, **params)


class RayExitIntention(RayVoronoiIntention):
    """``"ray-exit"``: :class:`RayVoronoiIntention` with the ``"exit"`` distance prior.

    The walk ends, with probability ``exit_weight`` (1/2), where the ray leaves the grid
    or meets the first wall, else uniformly before it (module docstring): a walker
    crossing a view usually leaves it, and one walking to a wall stops there, so the
    region at the end of the ray gains weight over those the ray crosses on the way. It
    is the early-walk member of the three (``"ray-voronoi-near"`` the late one); the
    parameters (keywords) are those of :class:`RayVoronoiIntention`, with
    ``remaining="exit"`` by default. No parameter is fitted.
    """

    name = "ray-exit"

    def __init__(self, grid: Grid, **params: Any) -> None:
        params.setdefault("remaining", "exit")
        super().__init__(grid, **params)
