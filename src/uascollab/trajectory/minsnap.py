"""Desired UAS trajectory through consecutive waypoints (Eqs. 33-34).

On segment ``k``, ``t ∈ [t_k, t_{k+1})`` with ``t_k = t0 + k Δt``::

    r_d(t) = (1 - β(t - t_k)) r̄_U(k) + β(t - t_k) r̄_U(k+1)          (Eq. 33a)
    z_d(t) = z0                                                       (Eq. 33b)
    d^l r_d / dt^l = β^(l)(t - t_k) (r̄_U(k+1) - r̄_U(k)),  l = 1..4     (Eq. 34)

with the minimum-snap β of :mod:`uascollab.trajectory.beta`. Waypoints are in metres
(the lead converts cells with ``Grid.to_metres``); time is in seconds. Yaw is constant.
Segments are found by bisection (``np.searchsorted``). Before ``t0`` the trajectory
rests at the first waypoint and after the end at the last (all derivatives zero), so
any time, including ``inf``, is valid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import require_finite
from uascollab.errors import TrajectoryError
from uascollab.trajectory.beta import BETA_COEFFS

FloatArray = NDArray[np.float64]


# eq=False, as every result holding arrays: the generated == compared the arrays
# element-wise and raised numpy's 'truth value of an array is ambiguous'
@dataclass(frozen=True, eq=False)
class FlatOutput:
    """Desired flat outputs at one or many times.

    Attributes
    ----------
    t : ndarray, shape (...)
        Times, seconds.
    pos, vel, acc, jerk, snap : ndarray, shape (..., 3)
        ``r_d`` and its first four time derivatives: m, m/s, m/s², m/s³, m/s⁴.
    yaw, yaw_dot, yaw_ddot : ndarray, shape (...)
        ``ψ_d`` (rad) and its first two derivatives (rad/s, rad/s²).
    """

    t: FloatArray
    pos: FloatArray
    vel: FloatArray
    acc: FloatArray
    jerk: FloatArray
    snap: FloatArray
    yaw: FloatArray
    yaw_dot: FloatArray
    yaw_ddot: FloatArray

    def derivative(self, order: int) -> FloatArray:
        """``d^order r_d / dt^order`` for ``order`` in 0..4, shape (..., 3)."""
        table = (self.pos, self.vel, self.acc, self.jerk, self.snap)
        if not 0 <= order < len(table):
            raise TrajectoryError(f"derivative order must be 0..4, got {order}")
        return table[order]



#: Largest |coordinate| of a waypoint, metres (beyond, a difference can overflow).
MAX_COORDINATE_M = 1.0e12
#: Shortest segment, seconds (the snap scales as 1 / dt⁴; below it 0 / 0 appears).
MIN_SEGMENT_S = 1.0e-6

def _real_scalar(value: object, name: str) -> float:
    """``value`` as a float if it is one real number (a Python or NumPy int or float,
    or a 0-d array of one), else :class:`TrajectoryError` naming ``name``.

    One ``dt`` for every segment is the paper's (Δt constant, after Eq. 33); a list of
    durations, a string or a boolean is refused rather than misread.
    """
    arr = np.asarray(value) if not isinstance(value, str | bytes) else None
    if (arr is None or arr.ndim != 0 or isinstance(value, bool | np.bool_)
            or arr.dtype.kind not in "iuf"):
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        raise TrajectoryError(
            f"{name} must be one real number, got {shown}"
            + (" (one duration for every segment: for durations that differ, chain "
               "one-segment trajectories with their own dt and t0)"
               if name == "dt" and arr is not None and arr.ndim == 1 else ""))
    return float(arr)


class MinSnapTrajectory:
    """Minimum-snap, rest-to-rest segments through waypoints (Eqs. 33-37).

    Parameters
    ----------
    waypoints_m : array_like, shape (K+1, 2) or (K+1, 3)
        Waypoints ``r̄_U(0..K)``, metres. With two columns the altitude is ``z0``
        (Eq. 33b); with three columns the altitude column is blended like x and y
        (a generalisation of Eq. 33a) and ``z0`` must be omitted.
    dt : float
        Duration of every segment ``Δt``, seconds (5 s in the paper).
    z0 : float, optional
        Constant altitude, metres; required with two columns.
    t0 : float, default 0.0
        Start time ``t_0``, seconds.
    yaw : float, default 0.0
        Constant desired yaw ``ψ_d``, rad.

    Raises
    ------
    TrajectoryError
        On a bad shape, non-finite values, ``dt <= 0`` or an inconsistent ``z0``.

    Examples
    --------
    >>> traj = MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0]], dt=5.0, z0=1.0)
    >>> traj.duration
    5.0
    >>> [round(float(v), 9) for v in traj.evaluate(2.5).pos]
    [0.5, 0.0, 1.0]
    """

    def __init__(
        self,
        waypoints_m: ArrayLike,
        dt: float,
        z0: float | None = None,
        t0: float = 0.0,
        *,
        yaw: float = 0.0,
    ) -> None:
        wp = np.array(waypoints_m, dtype=float)
        if wp.ndim != 2 or wp.shape[0] < 1 or wp.shape[1] not in (2, 3):
            raise TrajectoryError(
                f"waypoints_m must have shape (K+1, 2) or (K+1, 3), got {wp.shape}"
            )
        require_finite(wp, "waypoints_m", TrajectoryError)
        dt, t0, yaw = (_real_scalar(v, name) for v, name in ((dt, "dt"), (t0, "t0"), (yaw, "yaw")))
        z0 = None if z0 is None else _real_scalar(z0, "z0")
        if wp.size and float(np.abs(wp).max()) > MAX_COORDINATE_M:
            raise TrajectoryError(
                f"waypoints_m must lie within ±{MAX_COORDINATE_M:g} m (differences of larger "
                f"values overflow), got {float(np.abs(wp).max()):g}")
        if not (np.isfinite(dt) and MIN_SEGMENT_S <= dt):
            raise TrajectoryError(
                f"dt must be finite and at least {MIN_SEGMENT_S:g} s (the chain rule divides "
                f"by dt⁴), got {dt!r}")
        if not np.isfinite(t0):
            raise TrajectoryError(f"t0 must be finite, got {t0!r}")
        if not np.isfinite(yaw):
            raise TrajectoryError(f"yaw must be finite, got {yaw!r}")
        if wp.shape[1] == 2:
            if z0 is None or not np.isfinite(z0):
                raise TrajectoryError(
                    f"z0 must be a finite altitude with 2-column waypoints, got {z0!r}"
                )
            wp = np.column_stack([wp, np.full(wp.shape[0], float(z0))])
        elif z0 is not None:
            raise TrajectoryError("z0 must be omitted when waypoints_m has an altitude column")
        wp.setflags(write=False)
        self._waypoints = wp
        self._dt = float(dt)
        self._t0 = float(t0)
        self._yaw = float(yaw)
        n_seg = wp.shape[0] - 1
        self._knots = self._t0 + self._dt * np.arange(n_seg + 1)
        self._deltas = np.diff(wp, axis=0)  # (K, 3), r̄(k+1) - r̄(k) of Eq. 34
        # polynomial coefficients of β^(l)(s), rows l = 0..4, ascending powers of s
        self._dcoeffs = np.zeros((5, BETA_COEFFS.size))
        for order in range(5):
            c = np.polynomial.polynomial.polyder(BETA_COEFFS, order)
            self._dcoeffs[order, : c.size] = c

    @property
    def waypoints(self) -> FloatArray:
        """Waypoints with altitude, shape (K+1, 3), metres (read-only)."""
        return self._waypoints

    @property
    def dt(self) -> float:
        """Segment duration ``Δt``, seconds."""
        return self._dt

    @property
    def t0(self) -> float:
        """Start time, seconds."""
        return self._t0

    @property
    def duration(self) -> float:
        """Total duration ``K Δt``, seconds."""
        return self._dt * (self._waypoints.shape[0] - 1)

    @property
    def t_end(self) -> float:
        """End time ``t0 + K Δt``, seconds."""
        return self._t0 + self.duration

    @property
    def n_segments(self) -> int:
        """Number of segments ``K``."""
        return self._waypoints.shape[0] - 1

    def segment_index(self, t: ArrayLike) -> NDArray[np.int64]:
        """Segment ``k`` with ``t ∈ [t_k, t_{k+1})`` by bisection, clipped to 0..K-1.

        Parameters
        ----------
        t : float or ndarray, shape (...)
            Times, seconds.

        Returns
        -------
        ndarray of int64, shape (...)
            Segment index (0 if there are no segments).
        """
        tt = np.asarray(t, dtype=float)
        k = np.searchsorted(self._knots, tt, side="right") - 1
        return np.clip(k, 0, max(self.n_segments - 1, 0)).astype(np.int64)

    def evaluate(self, t: float | ArrayLike) -> FlatOutput:
        """Desired position and derivatives up to snap at time(s) ``t``.

        Parameters
        ----------
        t : float or ndarray, shape (...)
            Times, seconds; values outside ``[t0, t_end]`` (including ``±inf``) give the
            resting end point.

        Returns
        -------
        FlatOutput
            Arrays of shape (..., 3) for the position derivatives and (...) for yaw.

        Raises
        ------
        TrajectoryError
            If ``t`` contains NaN.
        """
        tt = np.asarray(t, dtype=float)
        if np.any(np.isnan(tt)):
            raise TrajectoryError("evaluation time t contains NaN")
        shape = tt.shape
        zeros3 = np.zeros((*shape, 3))
        if self.n_segments == 0:
            pos = np.broadcast_to(self._waypoints[0], (*shape, 3)).copy()
            derivs = [zeros3.copy() for _ in range(4)]
        else:
            k = self.segment_index(tt)
            inside = (tt >= self._t0) & (tt <= self.t_end)
            s = np.where(inside, (np.where(inside, tt, self._t0) - self._knots[k]) / self._dt, 0.0)
            s = np.clip(s, 0.0, 1.0)
            s = np.where(tt > self.t_end, 1.0, s)
            powers = s[..., None] ** np.arange(BETA_COEFFS.size)  # (..., 8)
            betas = powers @ self._dcoeffs.T  # (..., 5): β^(l)(s) in d/ds
            betas = betas / self._dt ** np.arange(5)  # chain rule to d/dt
            betas[..., 1:] = np.where(inside[..., None], betas[..., 1:], 0.0)
            delta = self._deltas[k]  # (..., 3)
            pos = self._waypoints[k] + betas[..., 0:1] * delta  # Eq. 33a rewritten
            derivs = [betas[..., l : l + 1] * delta for l in range(1, 5)]  # Eq. 34
        yaw = np.full(shape, self._yaw)
        zero = np.zeros(shape)
        return FlatOutput(
            t=tt,
            pos=pos,
            vel=derivs[0],
            acc=derivs[1],
            jerk=derivs[2],
            snap=derivs[3],
            yaw=yaw,
            yaw_dot=zero,
            yaw_ddot=zero.copy(),
        )
