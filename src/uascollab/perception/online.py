"""Online perception of many humans and the human part of the heat map (Eq. 22).

:class:`HumanPerception` is what the closed loop calls at every discrete step ``k``
(Algorithm 2, lines 14-15): it keeps, for each human, its current leg (origin,
candidate destinations and their desired paths), the last ``N_p`` values of ``log δ``
(Eqs. 16-17) and the visit counts ``b_h`` of the last ``n_p`` steps (Eq. 15), and
produces the predicted occupancy

``heat[τ - 1, x, y] = Σ_h Σ_{p'} Pr(p'|p) α_h((x, y) | r̄_{h,p,p'}(k+τ), v̄)``,
``τ = 1..n_τ``

(Eq. 22 without ``c0``). Following docs/paper-readings.md, the future terms use the probabilities
estimated at ``k``. Every human contributes total mass 1 to each layer where its MNS
lies inside the grid (mass falling off the grid is dropped; mass on obstacle cells is
kept, the planner charges ``c_obs`` there anyway).

Per update the cost is ``O(n_h · C · N_p)`` for the Eq. 17 models and
``O(n_p · n_h · C)`` for the visit counts (``C`` the largest number of candidates);
both are array operations over all humans. The Boltzmann model is evaluated per human
on its history since departure.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from uascollab.config import DEFAULTS, FIDELITY_PRESETS
from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception.banks import bank_of
from uascollab.perception.distraction import VisitCounts, mns_offsets, prior_histogram
from uascollab.perception.factory import INTENTION_MODELS, make_intention_model
from uascollab.perception.intention import IntentionModel, _normalise_log, _WindowedDelta
from uascollab.perception.paths import DesiredPath, PathCache, _speed_class, stack_paths
from uascollab.resources import check_memory
from uascollab.workplace import Grid

_UNSET, _LEG, _IDLE = 0, 1, 2


def _keywords(factory: object) -> set[str]:
    """Keyword parameters a factory accepts (empty if it cannot be inspected)."""
    try:
        sig = inspect.signature(factory)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return set()
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return set()  # **params: pass nothing it did not ask for by name
    return {n for n, p in sig.parameters.items()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of :class:`HumanPerception` (none is given by the paper).

    Parameters
    ----------
    d : int
        Degree of the MNS (Eq. 14), cells.
    n_p : int
        Window of the visit counts ``b_h`` (Eq. 15), steps.
    N_p : int
        Window of Eq. 17, steps (passed as ``window`` to the Eq. 17 models).
    prior : {"gaussian", "uniform"}
        Prior ``π`` of ``α`` (see :mod:`uascollab.perception.distraction`).
    prior_sigma : float
        Standard deviation of the Gaussian prior, cells.
    prior_weight : float
        Pseudo-count ``w`` of the prior; 0 gives Eq. 15 exactly once visits exist
        (fidelity ``paper``); default 2 (fidelity ``corrected``).
    window : {"current", "printed"}
        Which ``N_p`` steps Eq. 17 sums at step ``k`` (Eq. 17 models): ``"current"``
        ``k - N_p + 1 .. k`` (the estimate uses the observation of ``k``; fidelity
        ``corrected``) or ``"printed"`` ``k - N_p .. k - 1`` (Eq. 17 as printed: uniform
        at departure, the observation of ``k`` counts from ``k + 1``).
    outside : {"clip", "drop"}
        A visit outside the MNS is clipped to its border or not counted.
    missing : {"raise", "skip"}
        An observation that is NaN or off the grid raises
        :class:`~uascollab.errors.ObservationError`, or (``"skip"``) is treated as
        missing for that step: that human's estimates are not updated.
    """

    d: int = DEFAULTS["perception"]["d"]
    n_p: int = DEFAULTS["perception"]["n_p"]
    N_p: int = DEFAULTS["perception"]["N_p"]
    prior: Literal["gaussian", "uniform"] = "gaussian"
    prior_sigma: float = 1.0
    prior_weight: float = FIDELITY_PRESETS["corrected"]["prior_weight"]
    outside: Literal["clip", "drop"] = "clip"
    missing: Literal["raise", "skip"] = "raise"
    window: Literal["current", "printed"] = FIDELITY_PRESETS["corrected"]["intention_window"]

    def __post_init__(self) -> None:
        for name in ("d", "n_p", "N_p"):  # N_p = 2.5 changed the probabilities silently
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise PerceptionError(f"{name} must be an integer, got {v!r}")
        if self.d < 0 or self.n_p < 1 or self.N_p < 1:
            raise PerceptionError(
                f"need d >= 0, n_p >= 1, N_p >= 1; got d={self.d}, n_p={self.n_p}, "
                f"N_p={self.N_p}"
            )
        if not 0 <= self.prior_weight < np.inf:  # inf made alpha inf/inf: a NaN heat map
            raise PerceptionError(f"prior_weight must be finite and >= 0, got "
                                  f"{self.prior_weight}")
        if self.window not in ("current", "printed"):
            raise PerceptionError(f"window must be 'current' or 'printed', got {self.window!r}")
        if self.missing not in ("raise", "skip"):
            raise PerceptionError(f"missing must be 'raise' or 'skip', got {self.missing!r}")
        # the MNS histograms are (2d+1)^2 per human and speed class; the heat map's
        # intermediates hold several such blocks per layer (uascollab.resources)
        check_memory(float(2 * self.d + 1) ** 2 * 64.0 + float(self.N_p) * 16.0,
                     f"perception with an MNS of degree d={self.d} and N_p={self.N_p}")
        prior_histogram(self.d, self.prior, self.prior_sigma)  # validates prior, sigma
        VisitCounts(self.d, self.n_p, self.outside)  # validates outside


class HumanPerception:
    """Online distraction and intention estimates for all humans (Problems 1-2).

    Parameters
    ----------
    grid : Grid
        The workplace.
    params : PerceptionParams, optional
        Defaults to ``PerceptionParams()``.
    model : str or IntentionModel
        ``"paper"`` (default), ``"nearest"``, ``"boltzmann"`` (built with
        ``window=params.N_p`` for the Eq. 17 models), or a model instance (a
        :class:`PaperIntention` or :class:`NearestPointIntention` instance keeps its own
        ``window``).
    options : mapping, optional
        Further keyword arguments of a named model's constructor (a scenario's
        ``perception.intention_options``); not with a model instance.

    Notes
    -----
    Humans are numbered ``0..n_h-1``; each must be given a leg (:meth:`set_leg`) or
    made idle (:meth:`set_idle`) before the first :meth:`update`, whose ``positions``
    row ``h`` is human ``h``. Observations are in cell units (floats allowed).
    """

    def __init__(
        self,
        grid: Grid,
        params: PerceptionParams | None = None,
        model: str | IntentionModel = "paper",
        options: Mapping[str, Any] | None = None,
    ) -> None:
        self.grid = grid
        self.params = params if params is not None else PerceptionParams()
        self.cache = PathCache()
        if isinstance(model, str):
            # A registered model gets N_p as ``window`` and the shared path cache as
            # ``cache`` when its factory takes them (the Eq. 17 models do).
            accepts = _keywords(INTENTION_MODELS.get(model))
            unknown = sorted(set(options or {}) - accepts) if accepts else []
            if unknown:
                own = sorted(accepts - {"grid", "window", "cache"})
                raise PerceptionError(
                    f"intention model {model!r} has no option {', '.join(unknown)}; its "
                    f"options: {', '.join(own) or 'none'}")
            kw = {k: v for k, v in (("window", self.params.N_p), ("cache", self.cache))
                  if k in accepts}
            self.model: IntentionModel = make_intention_model(model, grid, **kw,
                                                              **dict(options or {}))
        else:
            if options:
                raise PerceptionError("options are for a model given by name; "
                                      "configure a model instance yourself")
            self.model = model
        self._windowed = isinstance(self.model, _WindowedDelta)
        # An Eq. 17 model instance brings its own window; a name uses params.N_p.
        self._window = self.model.window if isinstance(self.model, _WindowedDelta) else 1
        p = self.params
        self._prior = prior_histogram(p.d, p.prior, p.prior_sigma)
        self._offsets = mns_offsets(p.d)
        self._visits = VisitCounts(p.d, p.n_p, p.outside)
        self._kind = np.zeros(0, dtype=np.int64)
        self._k_dep = np.zeros(0, dtype=np.int64)
        self._origin = np.zeros((0, 2), dtype=np.int64)
        self._cands: list[NDArray[np.int64]] = []
        self._legs: list[list[NDArray[np.int64]]] = []  # per human: path cells per candidate
        self._paths = np.zeros((0, 1, 1, 2), dtype=np.int64)
        self._valid = np.zeros((0, 1), dtype=bool)
        self._logd = np.zeros((0, 1, self._window))
        self._nobs = np.zeros(0, dtype=np.int64)
        self._prob = np.zeros((0, 1))
        self._history: list[list[NDArray[np.float64]]] = []
        # Models with an online bank (perception/banks.py) are updated incrementally.
        self._bank = bank_of(self.model, 1, 1)

    # ------------------------------------------------------------------ legs

    @property
    def n_humans(self) -> int:
        """Number of humans registered so far."""
        return int(self._kind.shape[0])

    def _ensure(self, h: int) -> None:
        if h < 0:
            raise PerceptionError(f"human index must be >= 0, got {h}")
        extra = h + 1 - self.n_humans
        if extra <= 0:
            return
        self._kind = np.concatenate([self._kind, np.zeros(extra, np.int64)])
        self._k_dep = np.concatenate([self._k_dep, np.zeros(extra, np.int64)])
        self._origin = np.concatenate([self._origin, np.zeros((extra, 2), np.int64)])
        self._nobs = np.concatenate([self._nobs, np.zeros(extra, np.int64)])
        for _ in range(extra):
            self._cands.append(np.zeros((0, 2), np.int64))
            self._legs.append([np.zeros((1, 2), np.int64)])
            self._history.append([])
        self._visits.grow(h + 1)

    def _rebuild(self, changed: int) -> None:
        """Re-stack every human's padded paths after human ``changed`` got a new leg."""
        n_h = self.n_humans
        c_max = max(len(legs) for legs in self._legs)
        l_max = max(len(c) for legs in self._legs for c in legs)
        paths = np.zeros((n_h, c_max, l_max, 2), dtype=np.int64)
        valid = np.zeros((n_h, c_max), dtype=bool)
        for h, legs in enumerate(self._legs):  # once per leg change, not per step
            stacked = stack_paths([DesiredPath(c) for c in legs], length=l_max)
            paths[h, : len(legs)] = stacked
            paths[h, len(legs) :] = stacked[-1]
            valid[h, : len(legs)] = True
        logd = np.full((n_h, c_max, self._window), -np.inf)
        prob = np.zeros((n_h, c_max))
        old_n, old_c = self._prob.shape
        keep = min(old_c, c_max)
        logd[:old_n, :keep] = self._logd[:, :keep]
        prob[:old_n, :keep] = self._prob[:, :keep]
        logd[changed] = -np.inf
        n_c = len(self._legs[changed])
        prob[changed] = 0.0
        prob[changed, :n_c] = 1.0 / n_c
        self._paths, self._valid, self._logd, self._prob = paths, valid, logd, prob

    def set_leg(self, h: int, k: int, origin: ArrayLike, candidates: ArrayLike) -> None:
        """Human ``h`` departs at step ``k`` from ``origin`` towards one of ``candidates``.

        Call it again when a Petri transition changes the origin or the candidates; the
        intention evidence restarts, the visit counts are kept.

        Parameters
        ----------
        h : int
            Human index.
        k : int
            Departure step (the observation of step ``k`` is ``observed[0]``; earlier
            observations count as visits but not as evidence of intention).
        origin : array_like of int, shape (2,)
            Origin cell.
        candidates : array_like of int, shape (n_c, 2)
            Candidate destination cells, ``n_c >= 1``.

        Raises
        ------
        PerceptionError
            For an empty or malformed candidate set.
        uascollab.errors.NoPathError
            If a candidate cannot be reached from the origin.
        """
        o = np.asarray(origin, dtype=np.int64).reshape(2)
        cands = np.asarray(candidates, dtype=np.int64)
        if cands.ndim != 2 or cands.shape[1] != 2 or cands.shape[0] < 1:
            raise PerceptionError(
                f"candidates of human {h} must have shape (n_c, 2), n_c >= 1; got {cands.shape}"
            )
        legs = [p.cells for p in self.cache.get_many(self.grid, o, cands)]
        self._ensure(h)
        self._kind[h] = _LEG
        self._k_dep[h] = int(k)
        self._origin[h] = o
        self._cands[h] = cands.copy()
        self._legs[h] = legs
        self._nobs[h] = 0
        self._history[h] = []
        self._rebuild(h)
        if self._bank is not None:
            self._bank.grow(self.n_humans, cands.shape[0])
            self._bank.set_leg(h, cands, o)

    def set_idle(self, h: int, cell: ArrayLike) -> None:
        """Human ``h`` dwells at a workstation cell: predicted to stay there.

        Its occupancy is ``α_h(· | cell, stay)``; it has no candidates, so
        :meth:`probabilities` returns an empty array.
        """
        c = np.asarray(cell, dtype=np.int64).reshape(2)
        if not bool(self.grid.in_bounds(c)):
            raise PerceptionError(f"idle cell {c.tolist()} of human {h} is off the grid")
        self._ensure(h)
        self._kind[h] = _IDLE
        self._k_dep[h] = 0
        self._origin[h] = c
        self._cands[h] = np.zeros((0, 2), np.int64)
        self._legs[h] = [c[None, :]]
        self._nobs[h] = 0
        self._history[h] = []
        self._rebuild(h)
        if self._bank is not None:
            self._bank.grow(self.n_humans, 1)
            self._bank.clear(h)

    # ---------------------------------------------------------------- update

    def _check(
        self, k: int, positions: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (self.n_humans, 2):
            raise ObservationError(
                f"positions at step {k} must have shape ({self.n_humans}, 2), got {pos.shape}"
            )
        unset = np.flatnonzero(self._kind == _UNSET)
        if unset.size:
            raise PerceptionError(f"human {int(unset[0])} has neither a leg nor an idle cell")
        inf = np.flatnonzero(np.isinf(pos).any(axis=1))
        if inf.size:  # never a "missing" observation: a broken one
            h = int(inf[0])
            raise ObservationError(
                f"position of human {h} at step {k} is infinite: {pos[h].tolist()}"
            )
        nan: NDArray[np.bool_] = np.asarray(np.isnan(pos).any(axis=1))
        cells = np.rint(np.where(np.isfinite(pos), pos, -1.0)).astype(np.int64)
        off = ~nan & ~self.grid.in_bounds(cells)
        bad = nan | off
        if bad.any() and self.params.missing == "raise":
            h = int(np.flatnonzero(bad)[0])
            what = "is NaN" if nan[h] else f"is off the {self.grid.n_x}x{self.grid.n_y} grid"
            raise ObservationError(f"position of human {h} at step {k} {what}: {pos[h].tolist()}")
        return pos, ~bad

    def update(self, k: int, positions: ArrayLike) -> None:
        """Take in every human's observed position at step ``k``.

        Parameters
        ----------
        k : int
            Discrete step.
        positions : array_like, shape (n_h, 2)
            Positions, cells (floats allowed); row ``h`` is human ``h``.

        Raises
        ------
        ObservationError
            For a wrong shape, an infinite position, or (with ``missing="raise"``) a NaN or
            off-grid position, naming the human, the step and the value.
        """
        pos, ok = self._check(k, positions)
        n_h = self.n_humans
        rows = np.arange(n_h)
        steps = int(k) - self._k_dep
        j = np.clip(steps, 0, self._paths.shape[2] - 1)
        okpos = np.where(ok[:, None], pos, 0.0)
        leg = ok & (self._kind == _LEG) & (steps >= 0)
        if self._windowed:
            model = self.model
            assert isinstance(model, _WindowedDelta)
            new = model.log_delta(okpos, steps, self._paths)  # (n_h, C)
            slot = self._nobs % self._window
            upd = np.flatnonzero(ok & (steps >= 0))  # evidence only from departure on
            printed = self.params.window == "printed"
            if printed:  # Eq. 17 as printed: the window ends at k - 1
                self._prob = self._window_probabilities()
            self._logd[upd, :, slot[upd]] = np.where(self._valid[upd], new[upd], -np.inf)
            self._nobs[upd] += 1
            if not printed:
                self._prob = self._window_probabilities()
        elif self._bank is not None:  # incremental: the newest position only
            self._bank.update(pos, leg)
            c_max = self._prob.shape[1]
            self._prob[leg] = self._bank.all_probabilities()[leg, :c_max]
        else:
            for h in np.flatnonzero(leg):  # per-human model (documented)
                self._history[h].append(pos[h].copy())
                n_c = self._cands[h].shape[0]
                self._prob[h, :n_c] = self.model.goal_probabilities(
                    np.array(self._history[h]), self._origin[h], self._cands[h]
                )
        desired = self._paths[rows, :, j]  # (n_h, C, 2)
        # the next index clipped on its own, as in heatmap(): before the departure both
        # are the origin, so a waiting human's visit counts as "stay" (its desired
        # velocity is 0), not as the path's first move (an audit)
        nxt = self._paths[rows, :, np.clip(steps + 1, 0, self._paths.shape[2] - 1)]
        classes = _speed_class(nxt - desired)
        weights = np.where(ok[:, None], self._prob, 0.0)
        cells = np.rint(okpos).astype(np.int64)
        self._visits.record(cells, desired, classes, weights)

    def _window_probabilities(self) -> NDArray[np.float64]:
        """Eq. 17 over the deltas in the window buffer (uniform before any)."""
        lse = logsumexp(self._logd, axis=2)
        lse = np.where(self._nobs[:, None] == 0, 0.0, lse)
        return _normalise_log(np.where(self._valid, lse, -np.inf), axis=1)

    # --------------------------------------------------------------- outputs

    def probabilities(self, h: int) -> NDArray[np.float64]:
        """``Pr(p'|p)`` of human ``h`` over its candidates (Eq. 17), shape (n_c,).

        Empty for an idle human.
        """
        if not 0 <= h < self.n_humans or self._kind[h] == _UNSET:
            raise PerceptionError(f"human {h} is not registered")
        return self._prob[h, : self._cands[h].shape[0]].copy()

    def alpha(self, h: int | None = None) -> NDArray[np.float64]:
        """``α`` (Eq. 15) of human ``h``, shape (3, 2d+1, 2d+1), or all, (n_h, 3, ., .)."""
        a = self._visits.alpha(self._prior, self.params.prior_weight)
        return a if h is None else a[h]

    def support(self, k: int, tau: int) -> NDArray[np.bool_]:
        """Cells each human may occupy in layer ``tau`` of :meth:`heatmap` (weight > 0).

        Parameters
        ----------
        k : int
            Current step, as passed to :meth:`heatmap`.
        tau : int
            Layer, ``1 <= tau``.

        Returns
        -------
        ndarray of bool, shape (n_humans, n_x, n_y)
            ``support[h]`` is where ``heatmap(k, tau)[tau - 1]`` has human ``h``'s
            weight; all ``False`` for a human not registered.
        """
        nx, ny = self.grid.shape
        out = np.zeros((self.n_humans, nx, ny), dtype=bool)
        active = np.flatnonzero(self._kind != _UNSET)
        if active.size == 0:
            return out
        paths = self._paths[active]  # (n, C, L, 2)
        last = paths.shape[2] - 1
        jj = (int(k) - self._k_dep[active]) + int(tau)  # (n,)
        j0 = np.clip(jj, 0, last)
        j1 = np.clip(jj + 1, 0, last)
        rows = np.arange(active.size)[:, None]
        cidx = np.arange(paths.shape[1])[None, :]
        centre = paths[rows, cidx, j0[:, None]]  # (n, C, 2)
        cls = _speed_class(paths[rows, cidx, j1[:, None]] - centre)  # (n, C)
        alpha = self.alpha()[active]  # (n, 3, S, S)
        kern = alpha[rows, cls] * self._prob[active][:, :, None, None]  # (n, C, S, S)
        tgt = centre[:, :, None, None, :] + self._offsets  # (n, C, S, S, 2)
        ok = self.grid.in_bounds(tgt) & (kern > 0)
        hh = np.broadcast_to(active[:, None, None, None], ok.shape)
        out[hh[ok], tgt[..., 0][ok], tgt[..., 1][ok]] = True
        return out

    def heatmap(self, k: int, n_tau: int) -> NDArray[np.float64]:
        """Predicted human occupancy over the horizon (Eq. 22 without ``c0``).

        Parameters
        ----------
        k : int
            Current step.
        n_tau : int
            Horizon length ``n_τ``.

        Returns
        -------
        ndarray, shape (n_tau, n_x, n_y)
            ``heat[τ - 1]`` for ``τ = 1..n_τ``; see the module docstring.
        """
        if n_tau < 1:
            raise PerceptionError(f"n_tau must be >= 1, got {n_tau}")
        nx, ny = self.grid.shape
        active = np.flatnonzero(self._kind != _UNSET)
        if active.size == 0:
            return np.zeros((n_tau, nx, ny))
        paths = self._paths[active]  # (n, C, L, 2)
        last = paths.shape[2] - 1
        tau = np.arange(1, n_tau + 1)
        jj = (int(k) - self._k_dep[active])[:, None] + tau[None, :]  # (n, n_tau)
        j0 = np.clip(jj, 0, last)
        j1 = np.clip(jj + 1, 0, last)
        rows = np.arange(active.size)[:, None, None]
        cidx = np.arange(paths.shape[1])[None, :, None]
        centre = paths[rows, cidx, j0[:, None, :]]  # (n, C, n_tau, 2)
        cls = _speed_class(paths[rows, cidx, j1[:, None, :]] - centre)  # (n, C, n_tau)
        alpha = self.alpha()[active]  # (n, 3, S, S)
        kern = alpha[rows, cls] * self._prob[active][:, :, None, None, None]  # (n,C,T,S,S)
        tgt = centre[:, :, :, None, None, :] + self._offsets  # (n, C, T, S, S, 2)
        inside = self.grid.in_bounds(tgt)
        t_idx = np.broadcast_to((tau - 1)[None, None, :, None, None], inside.shape)
        flat = (t_idx * nx + tgt[..., 0]) * ny + tgt[..., 1]
        heat = np.bincount(flat[inside], weights=kern[inside], minlength=n_tau * nx * ny)
        return np.asarray(heat, dtype=np.float64).reshape(n_tau, nx, ny)
