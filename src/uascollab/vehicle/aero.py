"""Wind fields and the built-in model's first-order drag (what RotorPy's ``aero=True`` adds).

RotorPy's ``Multirotor`` adds to each rotor ``i`` the H-force ``-ω_i K v_i`` with
``K = diag(k_d, k_d, k_z)`` (body frame) and the local air velocity ``v_i``, and at the
centre of mass the parasitic drag ``-‖v_b‖ diag(c_Dx, c_Dy, c_Dz) v_b``. The built-in
model keeps the first-order part: all rotors at the speed ``ω̄ = sqrt(f / (n k_η))``
that gives the present thrust ``f``, the rotation-induced airspeed ``Ω × r_i`` neglected,
and ``c_Dx = c_Dy``. With ``b₃ = R e₃`` and the air-relative velocity ``v_a = ṙ - w``
(world frame),

    a_drag = -(n ω̄ / m) [k_d v_a + (k_z - k_d) b₃ (b₃ · v_a)]
             - (‖v_a‖ / m) [c_Dx v_a + (c_Dz - c_Dx) b₃ (b₃ · v_a)]        (m/s²)

which is added to ``r̈`` of Eq. 28. The wind ``w(t)`` is held over a control period (as
RotorPy samples it once per step).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import floor, pi, sin, sqrt

import numba
import numpy as np
from numpy.typing import NDArray

from uascollab.vehicle import _compiled
from uascollab.vehicle.config import (
    ConstantWind,
    DrydenWind,
    LadderWind,
    NoWind,
    PhysicalParams,
    SinusoidWind,
    WindConfig,
)

WindFn = Callable[[float], tuple[float, float, float]]


def wind_function(cfg: WindConfig) -> WindFn:
    """The wind velocity ``w(t)`` (world frame, m/s) of a wind configuration.

    Parameters
    ----------
    cfg : NoWind, ConstantWind, SinusoidWind, LadderWind or DrydenWind

    Returns
    -------
    callable
        ``t (s) -> (w_x, w_y, w_z)`` (m/s); deterministic (Dryden: seeded).
    """
    if isinstance(cfg, NoWind):
        return lambda _t: (0.0, 0.0, 0.0)
    if isinstance(cfg, ConstantWind):
        c = (float(cfg.velocity[0]), float(cfg.velocity[1]), float(cfg.velocity[2]))
        return lambda _t: c
    if isinstance(cfg, SinusoidWind):
        a, f, p = cfg.amplitude, cfg.frequency, cfg.phase

        def sinusoid(t: float) -> tuple[float, float, float]:
            return (
                a[0] * sin(2 * pi * f[0] * (t + p[0])),
                a[1] * sin(2 * pi * f[1] * (t + p[1])),
                a[2] * sin(2 * pi * f[2] * (t + p[2])),
            )

        return sinusoid
    if isinstance(cfg, LadderWind):
        lo, hi, dur, n = cfg.min, cfg.max, cfg.duration, cfg.n_steps

        def level(i: int, t: float) -> float:
            if n[i] == 1:
                return float(lo[i])
            k = floor(t / dur[i] + 1e-9) % n[i]
            return float(lo[i] + (hi[i] - lo[i]) * k / (n[i] - 1))

        return lambda t: (level(0, t), level(1, t), level(2, t))
    if isinstance(cfg, DrydenWind):
        return DrydenGusts(cfg)
    raise TypeError(f"unknown wind configuration {cfg!r}")  # pragma: no cover


#: Feet per metre in the MIL-F-8785C length scales (RotorPy's constant).
_FT_PER_M = 3.281


def dryden_filter(length_m: float, sigma: float, h: float, airspeed: float = 1.0
                  ) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """Tustin coefficients of RotorPy's Dryden gust filter for one axis.

    ``y_k = b0 u_k + b1 u_(k-1) + b2 u_(k-2) - a1 y_(k-1) - a2 y_(k-2)`` is the bilinear
    transform (step ``h`` s) of ``H(s) = α (1 + b s) / (1 + c s)²`` with
    ``α = σ sqrt(2 L / (π V))``, ``b = 2√3 L / V``, ``c = 2 L / V`` (``GustModelBase``
    of ``rotorpy/wind/dryden_utils.py``).

    Returns
    -------
    (b0, b1, b2), (a1, a2)
    """
    b = 2.0 * sqrt(3.0) * length_m / airspeed
    c = 2.0 * length_m / airspeed
    alpha = sigma * sqrt(2.0 * length_m / pi / airspeed)
    beta, delta, gamma = alpha * b, 2.0 * c, c * c
    c1 = 1.0 + 2.0 * delta / h + 4.0 * gamma / h / h
    c2 = 2.0 - 8.0 * gamma / h / h
    c3 = 1.0 - 2.0 * delta / h + 4.0 * gamma / h / h
    c4, c5, c6 = alpha + 2.0 * beta / h, 2.0 * alpha, alpha - 2.0 * beta / h
    return (c4 / c1, c5 / c1, c6 / c1), (c2 / c1, c3 / c1)


def dryden_lengths(altitude_m: float) -> tuple[float, float, float]:
    """MIL-F-8785C low-altitude length scales ``(L_x, L_y, L_z)``, m (RotorPy's formula)."""
    lz_ft = _FT_PER_M * altitude_m
    lx_ft = lz_ft / (0.177 + 0.000823 * lz_ft) ** 1.2
    return (lx_ft / _FT_PER_M, lx_ft / _FT_PER_M, lz_ft / _FT_PER_M)


#: Bytes a stored Dryden gust sample takes (three float64).
GUST_SAMPLE_BYTES = 24


class DrydenGusts:
    """The wind of a :class:`~uascollab.vehicle.config.DrydenWind`, as a :data:`WindFn`.

    Gusts are generated on the grid ``t_k = k · sample_period`` (``t ≥ 0``) from
    ``numpy.random.default_rng(seed)`` and extended on demand; ``w(t)`` is the sample
    at ``floor(t / sample_period)``, so the wind is a deterministic function of ``t``
    whatever the order of the calls (both simulators see the same gusts). The samples
    are made in blocks by the compiled recursion :func:`_dryden_block`.

    Parameters
    ----------
    cfg : DrydenWind
        Validated again here: a configuration built without validation
        (``model_construct``) gets the scenario's message, not a hang.

    Raises
    ------
    ScenarioError
        If ``cfg`` breaks a :class:`~uascollab.vehicle.config.DrydenWind` rule (for
        instance a ``sample_period`` below
        :data:`~uascollab.vehicle.config.MIN_GUST_SAMPLE_PERIOD_S`).
    ResourceError
        From a call whose time needs more samples than the memory limit holds
        (:func:`uascollab.resources.check_memory`).
    """

    def __init__(self, cfg: DrydenWind) -> None:
        from pydantic import ValidationError

        from uascollab.errors import ScenarioError

        try:
            cfg = DrydenWind.model_validate(dict(cfg))
        except ValidationError as exc:
            problems = "; ".join(
                f"{'.'.join(str(x) for x in e['loc']) or 'wind'}: {e['msg']} "
                f"(got {e.get('input')!r})" for e in exc.errors(include_url=False))
            raise ScenarioError(f"dryden wind: {problems}") from None
        self.cfg = cfg
        self.h = float(cfg.sample_period)
        self._rng = np.random.default_rng(cfg.seed)
        coef = [dryden_filter(length, s, self.h)
                for length, s in zip(dryden_lengths(cfg.altitude), cfg.sigma, strict=True)]
        self._b = np.array([c[0] for c in coef], dtype=np.float64)  # (3 axes, b0 b1 b2)
        self._a = np.array([c[1] for c in coef], dtype=np.float64)  # (3 axes, a1 a2)
        self._mean = np.asarray(cfg.mean, dtype=np.float64)
        self._lp_a = -1.0 if cfg.tau is None else self.h / float(cfg.tau)
        # filter memory: u_(k-1), u_(k-2), y_(k-1), y_(k-2), the low-pass output
        self._state = np.zeros((5, 3))
        self._samples = np.empty((0, 3))

    def _extend(self, n: int) -> None:
        have = len(self._samples)
        if have >= n:
            return
        from uascollab.resources import check_memory

        check_memory(float(n) * GUST_SAMPLE_BYTES,
                     f"Dryden gusts up to t = {n * self.h:.6g} s ({n} samples of "
                     f"sample_period {self.h:g} s)")
        want = max(n, min(2 * have, n + 1_000_000), 4096)  # amortised growth
        noise = self._rng.uniform(-1.0, 1.0, (want - have, 3))
        block = np.empty_like(noise)
        _dryden_block(noise, self._b, self._a, self._mean, self._lp_a, have == 0,
                      self._state, block)
        self._samples = np.concatenate([self._samples, block])

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Wind at time ``t`` (s), m/s."""
        k = max(0, floor(float(t) / self.h + 1e-9))
        self._extend(k + 1)
        w = self._samples[k]
        return (float(w[0]), float(w[1]), float(w[2]))


@numba.njit(cache=True)
def _dryden_block(noise: NDArray[np.float64], b: NDArray[np.float64],
                  a: NDArray[np.float64], mean: NDArray[np.float64], lp_a: float,
                  first: bool, state: NDArray[np.float64],
                  out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    """The gusts of ``noise`` (n, 3) into ``out`` (n, 3), continuing from ``state``.

    Per axis ``y_k = b0 u_k + b1 u_(k-1) + b2 u_(k-2) - a1 y_(k-1) - a2 y_(k-2)``, gust
    ``mean + y_k``; with ``lp_a = h / τ`` (``-1``: off) the low-pass
    ``w_k = (1 - lp_a) w_(k-1) + lp_a g_k`` (``w_0 = g_0`` on the ``first`` block).
    ``state`` rows: ``u_(k-1), u_(k-2), y_(k-1), y_(k-2), w_(k-1)``, updated.
    """
    for k in range(noise.shape[0]):
        for i in range(3):
            u = noise[k, i]
            y = (b[i, 0] * u + b[i, 1] * state[0, i] + b[i, 2] * state[1, i]
                 - a[i, 0] * state[2, i] - a[i, 1] * state[3, i])
            state[1, i] = state[0, i]
            state[0, i] = u
            state[3, i] = state[2, i]
            state[2, i] = y
            gust = mean[i] + y
            if lp_a >= 0.0:
                if not (first and k == 0):
                    gust = (1.0 - lp_a) * state[4, i] + lp_a * gust
                state[4, i] = gust
            out[k, i] = gust


class RotorPyWind:
    """A :data:`WindFn` with RotorPy's wind interface ``update(t, position)``."""

    def __init__(self, fn: WindFn) -> None:
        self.fn = fn

    def update(self, t: float, position: object) -> NDArray[np.float64]:
        """Wind at time ``t`` (s); ``position`` is unused (uniform fields). m/s."""
        return np.array(self.fn(float(t)))


@dataclass(frozen=True)
class DragModel:
    """Coefficients of the first-order drag above, per unit mass.

    Attributes
    ----------
    rotor_xy, rotor_z : float
        ``n k_d / m`` and ``n k_z / m``, 1/(rad m) · m/s... i.e. multiply by ``ω̄`` (rad/s)
        to get 1/s.
    inv_sqrt_keta : float
        ``1 / sqrt(n k_η)``: ``ω̄ = sqrt(f) · inv_sqrt_keta``.
    par_xy, par_z : float
        ``c_Dx / m`` and ``c_Dz / m``, 1/m.
    """

    rotor_xy: float
    rotor_z: float
    inv_sqrt_keta: float
    par_xy: float
    par_z: float

    @classmethod
    def from_params(cls, p: PhysicalParams) -> DragModel:
        """From physical parameters (``c_Dx`` stands for ``c_Dy`` too)."""
        n = p.num_rotors
        return cls(
            rotor_xy=n * p.k_d / p.mass,
            rotor_z=n * p.k_z / p.mass,
            inv_sqrt_keta=1.0 / sqrt(n * p.k_eta),
            par_xy=p.c_dx / p.mass,
            par_z=p.c_dz / p.mass,
        )

    def hover_coefficient(self, hover_thrust: float) -> tuple[float, float]:
        """Linear drag per unit air speed at hover thrust, ``(n ω̄ k_d / m, n ω̄ k_z / m)``, 1/s."""
        w = sqrt(hover_thrust) * self.inv_sqrt_keta
        return (w * self.rotor_xy, w * self.rotor_z)

    def as_array(self) -> NDArray[np.float64]:
        """``[1/sqrt(n k_η), n k_d/m, n k_z/m, c_Dx/m, c_Dz/m]``, the compiled model's layout."""
        return np.array([self.inv_sqrt_keta, self.rotor_xy, self.rotor_z, self.par_xy,
                         self.par_z])


def drag_acceleration(
    x: Sequence[float], wind: Sequence[float], d: DragModel
) -> tuple[float, float, float]:
    """``a_drag`` (module docstring) at state ``x`` (14 floats) in ``wind``, m/s².

    The difference of the compiled model's ``r̈`` with and without drag (the drag is
    coded once, in :func:`uascollab.vehicle._compiled.derivative`).
    """
    xa, u0, wa = np.asarray(x, dtype=np.float64), np.zeros(4), np.asarray(wind, dtype=np.float64)
    with_drag, without = np.empty(14), np.empty(14)
    _compiled.derivative(xa, u0, 1.0, 0.0, wa, d.as_array(), with_drag)
    _compiled.derivative(xa, u0, 1.0, 0.0, wa, _compiled.NO_DRAG, without)
    a = with_drag[3:6] - without[3:6]
    return (float(a[0]), float(a[1]), float(a[2]))


def derivative_aero(
    x: Sequence[float],
    u: Sequence[float],
    m: float,
    g: float,
    wind: Sequence[float],
    d: DragModel,
) -> list[float]:
    """``ẋ = f(x) + G u`` (Eqs. 27-29) plus ``a_drag`` in ``r̈``; 14 floats.

    Calls the compiled :func:`uascollab.vehicle._compiled.derivative`.
    """
    out = np.empty(14)
    _compiled.derivative(np.asarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64),
                         float(m), float(g), np.asarray(wind, dtype=np.float64), d.as_array(),
                         out)
    return out.tolist()


def rk4_step_aero(
    x: Sequence[float],
    u: Sequence[float],
    h: float,
    m: float,
    g: float,
    wind: Sequence[float],
    d: DragModel,
) -> list[float]:
    """One RK4 step of :func:`derivative_aero` with ``u`` and ``wind`` held, ``h`` s."""
    xa = np.array(x, dtype=np.float64)
    _compiled.rk4_step(xa, np.asarray(u, dtype=np.float64), float(h), float(m), float(g),
                       np.asarray(wind, dtype=np.float64), d.as_array(), np.empty((5, 14)))
    return xa.tolist()
