"""Physical parameters of the multicopter UAS (mass ``m`` and inertia ``J_q``, Eqs. 28, 32)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ScenarioError

#: Crazyflie 2.0 mass, kg. Source: RotorPy 3.0 ``rotorpy/vehicles/crazyflie_params.py``
#: (``quad_params['mass']``), itself after Förster, "System Identification of the
#: Crazyflie 2.0 Nano Quadrocopter" (ETH Zürich, 2015). Copied so that the core does not
#: import RotorPy.
CRAZYFLIE_MASS_KG = 0.03
#: Crazyflie 2.0 principal moments of inertia ``(Ixx, Iyy, Izz)``, kg m², same source
#: (products of inertia are zero there).
CRAZYFLIE_INERTIA_KGM2 = (1.43e-5, 1.43e-5, 2.89e-5)


@dataclass(frozen=True, eq=False)
class VehicleParams:
    """Mass, inertia and gravity of the 14-state quadcopter model.

    Parameters
    ----------
    mass : float
        Vehicle mass ``m``, kg; positive.
    inertia : array_like, shape (3, 3)
        Inertia matrix ``J_q`` about the centre of mass in the body frame, kg m²;
        symmetric positive definite.
    gravity : float, default 9.81
        Gravity acceleration ``g``, m/s² (Eq. 28).

    Raises
    ------
    ScenarioError
        If a value is non-physical; the message names the field.
    """

    mass: float
    inertia: NDArray[np.float64]
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for name in ("mass", "gravity"):  # a number, not a string or a boolean
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise ScenarioError(f"vehicle.{name} must be a number, got {v!r}")
        try:
            np.array(self.inertia, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(f"vehicle.inertia must be a 3x3 matrix of numbers, got "
                                f"{self.inertia!r}") from None
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ScenarioError(f"vehicle.mass must be positive, got {self.mass!r}")
        if not (np.isfinite(self.gravity) and self.gravity > 0):
            raise ScenarioError(f"vehicle.gravity must be positive, got {self.gravity!r}")
        j = np.array(self.inertia, dtype=float, copy=True)
        if j.shape != (3, 3):
            raise ScenarioError(f"vehicle.inertia must have shape (3, 3), got {j.shape}")
        if not np.all(np.isfinite(j)) or not np.allclose(j, j.T, rtol=1e-9, atol=1e-15):
            raise ScenarioError("vehicle.inertia must be a finite symmetric matrix")
        if np.min(np.linalg.eigvalsh(j)) <= 0:
            raise ScenarioError(f"vehicle.inertia must be positive definite, got {j.tolist()}")
        j.setflags(write=False)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "gravity", float(self.gravity))
        object.__setattr__(self, "inertia", j)

    @classmethod
    def crazyflie(cls, gravity: float = 9.81) -> VehicleParams:
        """The Crazyflie 2.0 (m = 0.03 kg, J = diag(1.43e-5, 1.43e-5, 2.89e-5) kg m²).

        Values copied from RotorPy 3.0's ``crazyflie_params.quad_params``.
        """
        return cls(mass=CRAZYFLIE_MASS_KG, inertia=np.diag(CRAZYFLIE_INERTIA_KGM2), gravity=gravity)

    @classmethod
    def from_principal(
        cls, mass: float, inertia_diag: ArrayLike, gravity: float = 9.81
    ) -> VehicleParams:
        """Parameters from a mass and the three principal moments ``(Ixx, Iyy, Izz)``."""
        d = np.asarray(inertia_diag, dtype=float)
        if d.shape != (3,):
            raise ScenarioError(f"vehicle.inertia_diag must have 3 entries, got shape {d.shape}")
        return cls(mass=mass, inertia=np.diag(d), gravity=gravity)

    @property
    def hover_thrust(self) -> float:
        """Thrust that balances gravity, ``m g``, newtons."""
        return self.mass * self.gravity
