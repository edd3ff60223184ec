"""Online posteriors of many humans, one step at a time (the incremental paths).

The prefix models (:mod:`~uascollab.perception.heading`,
:mod:`~uascollab.perception.voronoi`, :mod:`~uascollab.perception.logit`) are
stateless: ``goal_probabilities`` rescans a human's whole history at every step. Their
evidence is made of running sums and the last few positions, so it can be kept per
human and updated with the newest position only. A *bank* does that for all humans
with array operations; its per-step cost does not grow with the history, and it gives
exactly the model's ``goal_probabilities`` on each human's history since departure
(``tests/perception/test_banks.py`` checks it for every model).
:class:`~uascollab.perception.online.HumanPerception` uses a model's bank
(``model.bank(n_humans, n_candidates)``) when it has one.

Every bank has the same interface: :meth:`_Bank.set_leg` (a human departs; evidence
restarts, the next position given is its departure position), :meth:`_Bank.clear` (no
leg), :meth:`_Bank.update` (positions of all humans, only those in ``mask`` taken in),
:meth:`_Bank.probabilities`, :meth:`_Bank.all_probabilities` and :meth:`_Bank.grow`
(more humans or candidates, the state kept).

* :class:`RayVoronoiBank` (``ray-voronoi``): keeps the last ``smooth + 1`` positions
  and the distance walked; per step one :func:`~uascollab.perception.voronoi.stop_mass`
  call over all humans, ``O(n_h · (C + 1) · n_dir · n_dist)``.
* :class:`LogitBank` (``logit``, ``logit-time``): keeps the last 4 positions, the
  distance walked, the distances at departure and the running heading-agreement sum;
  per step one :func:`~uascollab.perception.logit.feature_rows` call,
  ``O(n_h · C · n_dir · n_dist)`` (its stop features are the ray-voronoi ones).
* :class:`VelocityBank` (``cv-heading``, ``extrapolation``): the last two positions.
* :class:`~uascollab.perception.heading_bank.HeadingBank` (``heading``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception.heading import goal_geometry
from uascollab.perception.intention import _normalise_log
from uascollab.perception.motion import MIN_STEP, unit
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.perception.logit import LogitIntention
    from uascollab.perception.voronoi import RayVoronoiIntention

#: A padded candidate's position for the stop mass: so far away it never gets any.
FAR_CANDIDATE = 1.0e9


class _Bank:
    """Shared state of a bank: legs, candidates, growth and the update mask.

    Subclasses list their per-human arrays in ``_human_arrays`` ((name, fill value of
    new rows) pairs; axis 1 is the candidate axis for those in ``_candidate_arrays``) and
    implement ``_reset(h)``, ``_step(idx, pos)`` and ``_log_weights()``.
    """

    _human_arrays: tuple[tuple[str, float], ...] = ()
    _candidate_arrays: frozenset[str] = frozenset()

    def __init__(self, grid: Grid, n_humans: int, n_candidates: int) -> None:
        if int(n_humans) < 1 or int(n_candidates) < 1:
            raise PerceptionError(
                f"need n_humans >= 1 and n_candidates >= 1, got {n_humans}, {n_candidates}"
            )
        self.grid = grid
        n_h, c = int(n_humans), int(n_candidates)
        self._goals = np.zeros((n_h, c, 2), dtype=np.float64)
        self._origin = np.zeros((n_h, 2), dtype=np.float64)
        self._n_c = np.zeros(n_h, dtype=np.int64)
        self._alloc(n_h, c)

    def _alloc(self, n_h: int, c: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_humans, n_candidates)`` capacity."""
        return int(self._goals.shape[0]), int(self._goals.shape[1])

    def grow(self, n_humans: int, n_candidates: int) -> None:
        """Make room for at least ``n_humans`` humans and ``n_candidates`` candidates.

        The state of the humans already there is kept (new candidate slots are padding).
        """
        n_h0, c0 = self.shape
        n_h, c = max(n_h0, int(n_humans)), max(c0, int(n_candidates))
        if (n_h, c) == (n_h0, c0):
            return
        fills = {"_goals": 0.0, "_origin": 0.0, "_n_c": 0, **dict(self._human_arrays)}
        cand = {"_goals", *self._candidate_arrays}
        for name, fill in fills.items():
            old = getattr(self, name)
            shape = list(old.shape)
            shape[0] = n_h
            if name in cand:
                shape[1] = c
            new = np.full(shape, fill, dtype=old.dtype)
            new[tuple(slice(0, s) for s in old.shape)] = old
            setattr(self, name, new)

    def set_leg(self, h: int, candidates: ArrayLike, origin: ArrayLike | None = None) -> None:
        """Human ``h`` departs from ``origin`` towards one of ``candidates`` (n_c, 2) cells.

        The evidence restarts; the first :meth:`update` after this is its departure
        position. ``origin`` is required by the banks whose model uses it.
        """
        cands = np.asarray(candidates, dtype=np.float64)
        c_max = self.shape[1]
        if cands.ndim != 2 or cands.shape[1] != 2 or not 1 <= cands.shape[0] <= c_max:
            raise PerceptionError(
                f"candidates of human {h} must have shape (n_c, 2), 1 <= n_c <= {c_max}; "
                f"got {cands.shape}"
            )
        if not 0 <= h < self.shape[0]:
            raise PerceptionError(f"human {h} is outside the bank's {self.shape[0]} humans")
        if origin is None and self._needs_origin:
            raise PerceptionError(f"{type(self).__name__}.set_leg needs the origin of human {h}")
        n_c = cands.shape[0]
        self._goals[h] = cands[-1]  # padding repeats a real goal; masked out
        self._goals[h, :n_c] = cands
        self._n_c[h] = n_c
        self._origin[h] = np.zeros(2) if origin is None else np.asarray(origin, np.float64)
        self._reset(h)

    _needs_origin = True

    def clear(self, h: int) -> None:
        """Human ``h`` has no leg (idle): :meth:`all_probabilities` gives it zeros."""
        self._n_c[h] = 0
        self._reset(h)

    def _reset(self, h: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def valid(self) -> NDArray[np.bool_]:
        """Real candidates of every human, shape (n_h, C)."""
        return np.asarray(np.arange(self.shape[1])[None, :] < self._n_c[:, None])

    def update(self, positions: ArrayLike, mask: ArrayLike | None = None) -> None:
        """Take in the positions (cells, shape (n_h, 2)) of the humans in ``mask``.

        ``mask`` (n_h,) bool defaults to every human with a leg; rows outside it may
        be anything (NaN included) and are left as they were.
        """
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (self.shape[0], 2):
            raise ObservationError(
                f"positions must have shape ({self.shape[0]}, 2), got {pos.shape}"
            )
        m = self._n_c > 0 if mask is None else np.asarray(mask, dtype=bool) & (self._n_c > 0)
        idx = np.flatnonzero(m)
        if idx.size == 0:
            return
        if not np.all(np.isfinite(pos[idx])):
            h = int(idx[~np.all(np.isfinite(pos[idx]), axis=1)][0])
            raise ObservationError(f"position of human {h} is not finite: {pos[h].tolist()}")
        self._step(idx, pos[idx])

    def _step(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> None:
        raise NotImplementedError  # pragma: no cover - abstract

    def _log_weights(self) -> NDArray[np.float64]:
        raise NotImplementedError  # pragma: no cover - abstract

    def all_probabilities(self) -> NDArray[np.float64]:
        """Every human's posterior, shape (n_h, C); zero beyond each human's ``n_c``.

        A human without a leg gets a row of zeros.
        """
        valid = self.valid()
        p = _normalise_log(np.where(valid, self._log_weights(), -np.inf), axis=1)
        return np.asarray(np.where(valid, p, 0.0))

    def probabilities(self, h: int) -> NDArray[np.float64]:
        """``P(g | ξ_h)`` over human ``h``'s candidates, shape (n_c,)."""
        n_c = int(self._n_c[h])
        if n_c == 0:
            raise PerceptionError(f"human {h} has no leg")
        return self.all_probabilities()[h, :n_c]


class _BufferBank(_Bank):
    """A bank keeping the last ``n_keep`` positions (the first repeated before that)
    and the distance walked since departure."""

    n_keep = 2

    def _alloc(self, n_h: int, c: int) -> None:
        self._buf = np.zeros((n_h, self.n_keep, 2))
        self._count = np.zeros(n_h, dtype=np.int64)
        self._walked = np.zeros(n_h)

    def _reset(self, h: int) -> None:
        self._count[h] = 0
        self._walked[h] = 0.0

    def _push(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> NDArray[np.float64]:
        """Shift ``pos`` into the buffers; returns the last step ``u`` (0 at departure)."""
        first = self._count[idx] == 0
        prev = np.where(first[:, None], pos, self._buf[idx, -1])
        u = pos - prev
        buf = self._buf[idx]
        buf[:, :-1] = buf[:, 1:]
        buf[:, -1] = pos
        buf[first] = pos[first][:, None, :]
        self._buf[idx] = buf
        self._walked[idx] += np.linalg.norm(u, axis=1)
        self._count[idx] += 1
        return np.asarray(u)


class _PosteriorBank(_BufferBank):
    """A buffer bank that stores each human's log goal weights per step (``_logp``)."""

    _human_arrays = (("_buf", 0.0), ("_count", 0), ("_walked", 0.0), ("_logp", 0.0))
    _candidate_arrays = frozenset({"_logp"})

    def _alloc(self, n_h: int, c: int) -> None:
        super()._alloc(n_h, c)
        self._logp = np.zeros((n_h, c))

    def _reset(self, h: int) -> None:
        super()._reset(h)
        self._logp[h] = 0.0

    def _log_weights(self) -> NDArray[np.float64]:
        return self._logp


class RayVoronoiBank(_PosteriorBank):
    """Online ``ray-voronoi`` posteriors of many humans (module docstring).

    Parameters
    ----------
    model : RayVoronoiIntention
        Its ``sigma``, ``smooth``, ``remaining``, ``exit_weight``, ``eps`` and quadrature are
        used.
    n_humans, n_candidates : int
        Capacity (see :meth:`grow`).
    """


    def __init__(self, model: RayVoronoiIntention, n_humans: int, n_candidates: int) -> None:
        self.model = model
        self.n_keep = model.smooth + 1
        super().__init__(model.grid, n_humans, n_candidates)

    def _step(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> None:
        from uascollab.perception.voronoi import stop_mass, stop_probabilities

        self._push(idx, pos)
        m = self.model
        valid = self.valid()[idx]
        goals = np.where(valid[..., None], self._goals[idx], FAR_CANDIDATE)
        centres = np.concatenate([self._origin[idx][:, None, :], goals], axis=1)
        mass, ok = stop_mass(self.grid, pos, pos - self._buf[idx, 0], self._walked[idx],
                             centres, sigma=m.sigma, remaining=(m.remaining,),
                             n_dir=m.n_dir, n_dist=m.n_dist,
                             exit_weight=m.exit_weight)  # fmt: skip
        p = stop_probabilities(mass[0], ok, m.eps, valid)
        self._logp[idx] = np.log(np.where(valid, p, 1.0))


class LogitBank(_BufferBank):
    """Online ``logit`` / ``logit-time`` posteriors of many humans (module docstring).

    Parameters
    ----------
    model : LogitIntention
        Any :class:`~uascollab.perception.logit.LogitIntention` (or
        :class:`~uascollab.perception.logit.TimedLogitIntention`); its weights and
        metric are used.
    n_humans, n_candidates : int
    """

    _human_arrays = (("_buf", 0.0), ("_count", 0), ("_walked", 0.0), ("_dist0", 0.0),
                     ("_scale", 1.0), ("_cos_sum", 0.0), ("_n_mov", 0.0), ("_util", 0.0))
    _candidate_arrays = frozenset({"_dist0", "_cos_sum", "_util"})
    n_keep = 4  # x_{e-3} .. x_e (logit's 3-step heading)

    def __init__(self, model: LogitIntention, n_humans: int, n_candidates: int) -> None:
        self.model = model
        super().__init__(model.grid, n_humans, n_candidates)

    def _alloc(self, n_h: int, c: int) -> None:
        super()._alloc(n_h, c)
        self._dist0 = np.zeros((n_h, c))
        self._scale = np.ones(n_h)
        self._cos_sum = np.zeros((n_h, c))
        self._n_mov = np.zeros(n_h)
        self._util = np.zeros((n_h, c))

    def _geometry(
        self, idx: NDArray[np.int64], pts: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Distance and desired direction of each human's candidates at ``pts`` (n, 2)."""
        if self.model.metric == "euclidean":
            dg = self._goals[idx] - pts[:, None, :]
            return np.asarray(np.linalg.norm(dg, axis=-1)), unit(dg)
        out = [goal_geometry(self.grid, pts[i : i + 1], self._goals[h].astype(np.int64),
                             "geodesic", self.model.fields) for i, h in enumerate(idx)]  # fmt: skip
        return np.stack([d[0] for d, _ in out]), np.stack([g[0] for _, g in out])

    def _reset(self, h: int) -> None:
        super()._reset(h)
        self._cos_sum[h] = 0.0
        self._n_mov[h] = 0.0
        self._util[h] = 0.0
        n_c = int(self._n_c[h])
        if n_c:
            d_o, _ = self._geometry(np.array([h]), self._origin[h][None])
            self._scale[h] = max(1.0, float(np.mean(d_o[0, :n_c])))

    def _step(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> None:
        from uascollab.perception.logit import feature_rows

        first = self._count[idx] == 0
        prev = self._buf[idx, -1].copy()
        u = self._push(idx, pos)
        dist, _ = self._geometry(idx, pos)
        self._dist0[idx[first]] = dist[first]
        moving = ~first & (np.linalg.norm(u, axis=1) > MIN_STEP)
        if np.any(moving):
            mv = idx[moving]
            _, direction = self._geometry(mv, prev[moving])
            self._cos_sum[mv] += np.einsum("ngk,nk->ng", direction, unit(u[moving]))
            self._n_mov[mv] += 1.0
        cos_mean = self._cos_sum[idx] / np.maximum(self._n_mov[idx], 1.0)[:, None]
        f, late = feature_rows(self.grid, pos, u, pos - self._buf[idx, 0], dist,
                               self._dist0[idx], self._scale[idx], cos_mean,
                               self._walked[idx], self._origin[idx], self._goals[idx],
                               self.valid()[idx])  # fmt: skip
        if self.model.timed:
            f = np.concatenate([f, np.broadcast_to(late[:, None, None], (*f.shape[:2], 1))], -1)
        self._util[idx] = self.model.utility(f)

    def _log_weights(self) -> NDArray[np.float64]:
        return self._util


class VelocityBank(_PosteriorBank):
    """Online ``cv-heading`` / ``extrapolation`` choices of many humans (module doc).

    Keeps the last two positions; per step one vectorised score over all humans.

    Parameters
    ----------
    model : ConstantVelocityIntention or ExtrapolationIntention
    n_humans, n_candidates : int
    """

    _needs_origin = False
    n_keep = 2

    def __init__(self, model: Any, n_humans: int, n_candidates: int) -> None:
        self.model = model
        super().__init__(model.grid, n_humans, n_candidates)

    def _step(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> None:
        from uascollab.perception.motion import hard_choice

        u = self._push(idx, pos)
        valid = self.valid()[idx]
        score = np.where(valid, self.model.score(pos, self._goals[idx], u), -np.inf)
        moving = np.linalg.norm(u, axis=1) > MIN_STEP
        p = hard_choice(score, np.ones(idx.size, dtype=bool))
        p[~moving] = valid[~moving] / np.sum(valid[~moving], axis=1, keepdims=True)
        with np.errstate(divide="ignore"):
            self._logp[idx] = np.log(p)


def bank_of(model: Any, n_humans: int, n_candidates: int) -> _Bank | None:
    """``model.bank(n_humans, n_candidates)`` if the model has an online bank, else None."""
    make = getattr(model, "bank", None)
    return make(n_humans, n_candidates) if callable(make) else None


__all__ = ["FAR_CANDIDATE", "LogitBank", "RayVoronoiBank", "VelocityBank", "bank_of"]
