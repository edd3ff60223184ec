"""The spatiotemporal MDP cost of Eqs. 20-23, built with array operations.

``C(r̄, τ) = c_g`` at the goal cell, ``c_obs`` at obstacle cells, and otherwise
``J̄_g(r̄) + c0 · heat[τ, r̄]`` with ``J̄_g(r̄) = ‖r̄ − r̄_g‖`` the Euclidean distance in cells
(Eq. 21) and ``heat`` the perception's predicted occupancy
``Σ_h Σ_p Σ_p' Pr(p' | p) α_h(r̄ | ·)`` of Eq. 22 (without ``c0``), handed in by the caller.

The static part is computed once per (grid, goal); each replan is two vectorised
operations over the ``(n_tau, n_x, n_y)`` array: ``C = heat · w + base`` with ``w = c0``
on ordinary cells and ``0`` on the goal and obstacles. Obstacle cells are not MDP states
(Eq. 18), so ``c_obs`` never enters a value; it is kept so the array is Eq. 23 itself.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import DTypeLike, NDArray

from uascollab.arrays import integer, real_number, require_finite
from uascollab.errors import PlanningError
from uascollab.planning.states import StateRegion
from uascollab.workplace.grid import Grid

#: Largest |heat| accepted (an occupancy is a count of humans; beyond, ``c0 · heat``
#: summed over the horizon can overflow float32).
MAX_HEAT = 1.0e12

class CostModel:
    """Cost of Eq. 23 over the bounding box of a state region.

    Parameters
    ----------
    grid : Grid
    region : StateRegion
        Box on which the cost is built.
    goal : tuple of int
        0-based goal cell ``r̄_g`` (grid coordinates).
    n_tau : int
        Number of horizon layers.
    c0 : float
        Weight of the occupancy heat map (Eq. 22), > 0 in the paper.
    c_g : float
        Cost at the goal (``c_g ≪ 0``).
    c_obs : float
        Cost at obstacles (``c_obs ≫ 0``).
    dtype : dtype
        ``float32`` or ``float64``.

    Raises
    ------
    PlanningError
        If ``goal`` is not two integers, ``n_tau`` not an integer >= 1, a weight not a
        finite real number or ``dtype`` neither float32 nor float64 (the weights' signs
        are :class:`~uascollab.planning.PlannerParams`' rules).
    """

    def __init__(
        self,
        grid: Grid,
        region: StateRegion,
        goal: tuple[int, int],
        n_tau: int,
        c0: float,
        c_g: float,
        c_obs: float,
        dtype: DTypeLike = np.float64,
    ) -> None:
        self.grid = grid
        self.region = region
        self.n_tau = integer(n_tau, "n_tau", PlanningError, low=1)
        try:
            self.dtype = np.dtype(dtype)
        except TypeError:
            self.dtype = np.dtype(object)
        if self.dtype not in (np.float32, np.float64):
            raise PlanningError(f"dtype must be float32 or float64, got {dtype!r}")
        try:
            gx0, gy0 = goal
        except (TypeError, ValueError):
            raise PlanningError(f"goal must be two integers (ix, iy), got {goal!r}") from None
        self.goal = (integer(gx0, "goal[0]", PlanningError),
                     integer(gy0, "goal[1]", PlanningError))
        for name, v in (("c0", c0), ("c_g", c_g), ("c_obs", c_obs)):
            real_number(v, name, PlanningError)
        bx, by = region.shape
        ix = np.arange(region.x0, region.x1, dtype=np.float64)[:, None]
        iy = np.arange(region.y0, region.y1, dtype=np.float64)[None, :]
        jbar = np.hypot(ix - self.goal[0], iy - self.goal[1])  # Eq. 21, cells
        obs = region.crop(grid.obstacles)
        base = np.where(obs, float(c_obs), jbar)
        weight = np.where(obs, 0.0, float(c0))
        gx, gy = region.to_box(self.goal)
        if 0 <= gx < bx and 0 <= gy < by:
            base[gx, gy] = float(c_g)
            weight[gx, gy] = 0.0
        self.base: NDArray[np.floating] = base.astype(self.dtype)
        self.weight: NDArray[np.floating] = weight.astype(self.dtype)

    def build(
        self, heat: NDArray[np.floating] | None, out: NDArray[np.floating] | None = None
    ) -> NDArray[np.floating]:
        """The cost array of Eq. 23 on the box.

        Parameters
        ----------
        heat : ndarray, shape (n_tau, n_x, n_y), or None
            Predicted occupancy over the whole grid (unitless, usually in [0, 1] per
            human); ``None`` means no humans.
        out : ndarray, shape (n_tau, *region.shape), optional
            Buffer to write into (reused between replans).

        Returns
        -------
        ndarray, shape (n_tau, *region.shape), dtype ``self.dtype``
        """
        shape = (self.n_tau, *self.region.shape)
        if out is None:
            out = np.empty(shape, dtype=self.dtype)
        if heat is None:
            out[...] = self.base
            return out
        heat = self.check_heat(heat)
        np.multiply(self.region.crop(heat), self.weight, out=out, casting="same_kind")
        np.add(out, self.base, out=out)
        return out


    def check_heat(self, heat: NDArray[np.floating]) -> NDArray[np.floating]:
        """``heat`` as an array after checking its shape ``(n_tau, n_x, n_y)`` (whole grid).

        Raises
        ------
        PlanningError
            On a wrong shape, a non-real dtype, a NaN or infinite entry (naming its
            index: a NaN cell would otherwise win every ``argmin`` and steer the UAS into
            it), a negative entry (an occupancy is a sum of probabilities; a negative
            one would make the cell a reward and park the UAS there), or an entry beyond
            :data:`MAX_HEAT` (``c0 · heat`` summed over the horizon would overflow to inf
            or NaN, even in float32).
        """
        heat = np.asarray(heat)
        want = (self.n_tau, self.grid.n_x, self.grid.n_y)
        if heat.shape != want:
            raise PlanningError(f"heat must have shape {want}, got {heat.shape}")
        if heat.dtype.kind not in "biuf":
            raise PlanningError(f"heat must hold real numbers, got dtype {heat.dtype}")
        require_finite(heat, "heat", PlanningError)
        if not heat.size:
            return heat
        if float(heat.min()) < 0.0:  # Eq. 22: probability-weighted, never negative
            at = np.unravel_index(int(np.argmin(heat)), heat.shape)
            raise PlanningError(f"heat{list(map(int, at))} = {float(heat[at]):g} is negative "
                                "(an occupancy of Eq. 22 is a sum of probabilities, >= 0)")
        if float(heat.max()) > MAX_HEAT:
            at = np.unravel_index(int(np.argmax(heat)), heat.shape)
            raise PlanningError(f"heat{list(map(int, at))} = {float(heat[at]):g} is beyond "
                                f"{MAX_HEAT:g} (an occupancy: the cost would overflow)")
        return heat

    def cell_cost(self, heat: NDArray[np.floating] | None, layer: int,
                  cell: tuple[int, int]) -> float:
        """``C`` of Eq. 23 at one box cell and layer, rounded exactly as :meth:`build`.

        Parameters
        ----------
        heat : ndarray, shape (n_tau, n_x, n_y), or None
        layer : int
            0-based layer ``t``.
        cell : tuple of int
            Cell in box coordinates.
        """
        bx, by = int(cell[0]), int(cell[1])
        if heat is None:
            return float(self.base[bx, by])
        h = np.asarray(heat)[layer, self.region.x0 + bx, self.region.y0 + by :
                              self.region.y0 + by + 1]
        out = np.empty(1, dtype=self.dtype)
        # the same two ufunc calls as build(), so the same roundings
        np.multiply(h, self.weight[bx, by : by + 1], out=out, casting="same_kind")
        np.add(out, self.base[bx, by : by + 1], out=out)
        return float(out[0])


def build_cost(
    grid: Grid,
    goal: tuple[int, int],
    heat: NDArray[np.floating] | None,
    n_tau: int,
    c0: float,
    c_g: float,
    c_obs: float,
    dtype: DTypeLike = np.float64,
) -> NDArray[np.floating]:
    """Eq. 23 over the whole grid, shape ``(n_tau, n_x, n_y)``.

    Parameters are those of :class:`CostModel`; ``heat`` has shape
    ``(n_tau, n_x, n_y)`` or is ``None``.

    Examples
    --------
    >>> from uascollab.workplace import Grid
    >>> c = build_cost(Grid(3, 2), (0, 0), None, 2, c0=1.0, c_g=-10.0, c_obs=100.0)
    >>> c.shape, float(c[1, 0, 0]), float(c[0, 2, 1].round(4))
    ((2, 3, 2), -10.0, 2.2361)
    """
    full = StateRegion(0, grid.n_x, 0, grid.n_y, ~grid.obstacles)
    model = CostModel(grid, full, goal, n_tau, c0, c_g, c_obs, dtype)
    if not bool(grid.in_bounds(model.goal)):
        raise PlanningError(f"goal {model.goal} is not a cell of the {grid.n_x} x {grid.n_y} "
                            "grid")
    return model.build(heat)
