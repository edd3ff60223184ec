"""The trajectory-tracking controller of Section IV-D2 (Eqs. 38-43, corrected Eq. 42).

``u = M₁⁻¹ (w - M₂)`` with ``w = w_d + K_U (z_d - z)`` and ``w_d = [x⁗_d y⁗_d z⁗_d ψ̈_d]``
(the feed-forward that ``docs/paper-readings.md`` adds to Eq. 42). Near a
singularity of ``M₁`` (thrust near zero, ``|φ|`` near 90°) or of the Euler kinematics
(``|θ|`` near 90°) the controller refuses with :class:`~uascollab.errors.ControlError`
instead of returning NaN or huge inputs.
"""

from __future__ import annotations

from math import cos, radians

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.control.gains import is_hurwitz, pole_placement_gains
from uascollab.control.kernel import SparseGain, fl_input, sparse_gain
from uascollab.errors import ControlError
from uascollab.trajectory.minsnap import FlatOutput
from uascollab.vehicle.params import VehicleParams

FloatArray = NDArray[np.float64]


def reference_vectors(ref: FlatOutput) -> tuple[FloatArray, FloatArray]:
    """``z_d`` (Eq. 38 along ``r_d``) and ``w_d`` from flat outputs.

    Parameters
    ----------
    ref : FlatOutput
        With arrays of shape (..., 3) and (...).

    Returns
    -------
    z_d : ndarray, shape (..., 14)
        ``[r_d ṙ_d r̈_d r⃛_d ψ_d ψ̇_d]``.
    w_d : ndarray, shape (..., 4)
        ``[x⁗_d y⁗_d z⁗_d ψ̈_d]``.
    """
    z_d = np.concatenate(
        [ref.pos, ref.vel, ref.acc, ref.jerk, ref.yaw[..., None], ref.yaw_dot[..., None]],
        axis=-1,
    )
    w_d = np.concatenate([ref.snap, ref.yaw_ddot[..., None]], axis=-1)
    return z_d, w_d


class FeedbackLinearizationController:
    """Feedback-linearization tracking of ``y = [x y z ψ]`` (Eqs. 38-43).

    Parameters
    ----------
    params : VehicleParams
        Mass, inertia and gravity used by the model inversion.
    gains : array_like, shape (4, 14), optional
        ``K_U``; default :func:`~uascollab.control.gains.pole_placement_gains`. Must make
        ``A_U - B_U K_U`` Hurwitz.
    max_tilt_deg : float, default 80.0
        Largest ``|φ|`` and ``|θ|`` (degrees) before the run stops as singular.
    min_thrust_fraction : float, default 0.05
        Smallest thrust, as a fraction of ``m g``, before the run stops as singular.

    Raises
    ------
    ControlError
        If the gains are not Hurwitz or a limit is out of range.
    """

    def __init__(
        self,
        params: VehicleParams,
        gains: ArrayLike | None = None,
        *,
        max_tilt_deg: float = 80.0,
        min_thrust_fraction: float = 0.05,
    ) -> None:
        k = pole_placement_gains() if gains is None else np.array(gains, dtype=float)
        if k.shape != (4, 14):
            raise ControlError(f"gains must be a (4, 14) matrix, got shape {k.shape}")
        if not np.all(np.isfinite(k)):
            raise ControlError(f"gains must be finite, got {int(np.sum(~np.isfinite(k)))} "
                               "inf or NaN entries of the (4, 14) matrix")
        if not is_hurwitz(k):
            raise ControlError("gains: A_U - B_U K_U is not Hurwitz")
        if not 0.0 < max_tilt_deg < 90.0:
            raise ControlError(f"max_tilt_deg must be in (0, 90), got {max_tilt_deg}")
        if not 0.0 < min_thrust_fraction < 1.0:
            raise ControlError(f"min_thrust_fraction must be in (0, 1), got {min_thrust_fraction}")
        self.params = params
        self._k = k
        self._k.setflags(write=False)
        self._sparse: SparseGain = sparse_gain(k.tolist())
        self.max_tilt_deg = float(max_tilt_deg)
        self.min_thrust = float(min_thrust_fraction) * params.hover_thrust
        self.min_cos = cos(radians(max_tilt_deg))

    @property
    def gains(self) -> FloatArray:
        """``K_U``, shape (4, 14) (read-only)."""
        return self._k

    def singularity(self, x: ArrayLike) -> str | None:
        """Why ``M₁`` (or ``Γ``) is near-singular at ``x``, or ``None`` if it is not.

        Parameters
        ----------
        x : array_like, shape (14,)
        """
        xx = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(xx)):
            return "state contains NaN or inf"
        if xx[12] < self.min_thrust:
            return f"thrust f = {xx[12]:.4g} N below {self.min_thrust:.4g} N"
        if abs(cos(xx[6])) < self.min_cos:
            return f"roll |phi| = {np.degrees(abs(xx[6])):.1f} deg beyond {self.max_tilt_deg} deg"
        if abs(cos(xx[7])) < self.min_cos:
            return (
                f"pitch |theta| = {np.degrees(abs(xx[7])):.1f} deg beyond {self.max_tilt_deg} deg"
            )
        return None

    def input_from_vectors(
        self, x: list[float], z_d: list[float], w_d: list[float]
    ) -> tuple[float, float, float, float] | None:
        """Fast path: ``u`` from plain lists (see :func:`~uascollab.control.kernel.fl_input`)."""
        p = self.params
        return fl_input(x, z_d, w_d, self._sparse, p.mass, p.gravity, self.min_thrust, self.min_cos)

    def control(self, x: ArrayLike, ref: FlatOutput) -> FloatArray:
        """Input ``u = [f̈ φ̈ θ̈ ψ̈]`` (Eq. 43) at one state and one reference time.

        Parameters
        ----------
        x : array_like, shape (14,)
            Model state.
        ref : FlatOutput
            Desired flat outputs at the same time (scalar-time arrays).

        Returns
        -------
        ndarray, shape (4,)
            N/s², rad/s².

        Raises
        ------
        ControlError
            Near a singularity of ``M₁``; the message names the cause.
        """
        xx = np.asarray(x, dtype=float)
        if xx.shape != (14,):
            raise ControlError(f"state x must have shape (14,), got {xx.shape}")
        reason = self.singularity(xx)
        if reason is not None:
            raise ControlError(f"feedback linearization is singular: {reason}")
        z_d, w_d = reference_vectors(ref)
        if z_d.shape != (14,):
            raise ControlError(f"reference must be at a single time, got z_d shape {z_d.shape}")
        u = self.input_from_vectors(xx.tolist(), z_d.tolist(), w_d.tolist())
        if u is None:  # pragma: no cover - singularity() checks the same limits
            raise ControlError("feedback linearization is singular")
        return np.array(u)
