"""Placing a recorded scene on the planner's grid.

Placement and scale (the convention of this module)
----------------------------------------------------
The scene is translated so that the minimum of its bounding box (over every observed
position of every pedestrian) falls on the centre of cell ``(margin, margin)``, then
divided by the cell size. A world point ``w`` (metres) has the continuous cell
coordinates

    c(w) = (w - w_min) / cell_size + margin          (cell units, 0-based)

so the cell centres are the integers, ``round(c(w))`` is the cell holding ``w`` and, in
the grid's own metres (``docs/CONVENTIONS.md``: the centre of cell ``i`` is at
``(i + 1) · cell_size``), ``w`` sits at ``w - w_min + (margin + 1) · cell_size``. Axes
are kept (world +x is grid +x, world +y is grid +y, no rotation, no mirroring). The
grid has ``n = ceil((w_max - w_min) / cell_size) + 2 · margin + 1`` cells per axis, so
every observation lies at least ``margin`` cells inside it. The recordings carry no
obstacle map, so the grid is free everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import DataError
from uascollab.humans.recordings import Recording, resample_track
from uascollab.resources import check_memory
from uascollab.workplace import Grid

#: Largest grid side a recorded scene may be placed on, cells (as for scenario grids).
MAX_SCENE_CELLS_PER_AXIS = 10_000


@dataclass(frozen=True)
class SceneMapping:
    """World metres ↔ grid cells for a recorded scene (see the module docstring).

    Parameters
    ----------
    xy_min : tuple of float
        World point placed on the centre of cell ``(margin, margin)``, metres.
    cell_size : float
        Edge of a cell, metres.
    margin : int
        Free cells kept around the scene's bounding box.
    n_x, n_y : int
        Grid size, cells.
    """

    xy_min: tuple[float, float]
    cell_size: float
    margin: int
    n_x: int
    n_y: int

    @property
    def grid(self) -> Grid:
        """The obstacle-free grid covering the scene."""
        return Grid(n_x=self.n_x, n_y=self.n_y, cell_size=self.cell_size)

    def to_cell_units(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Continuous 0-based cell coordinates of world points, shape (..., 2)."""
        w = np.asarray(xy, dtype=np.float64)
        return (w - np.asarray(self.xy_min)) / self.cell_size + self.margin

    def to_cells(self, xy: ArrayLike) -> NDArray[np.int64]:
        """The cell holding each world point (nearest centre), int64, shape (..., 2)."""
        return np.rint(self.to_cell_units(xy)).astype(np.int64)

    def to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World position (metres) of cell coordinates (integer or continuous), (..., 2)."""
        c = np.asarray(cells, dtype=np.float64)
        return (c - self.margin) * self.cell_size + np.asarray(self.xy_min)


def place_scene(recording: Recording, cell_size: float, *, margin: int = 2) -> SceneMapping:
    """Build the mapping of a recorded scene onto a grid.

    Parameters
    ----------
    recording : Recording
        The scene.
    cell_size : float
        Edge of a grid cell, metres.
    margin : int, default 2
        Free cells around the bounding box.

    Returns
    -------
    SceneMapping

    Raises
    ------
    DataError
        If ``cell_size`` is not positive, ``margin`` is negative, the scene is empty or
        wider than :data:`MAX_SCENE_CELLS_PER_AXIS` cells.
    ResourceError
        If the grid's maps would exceed the memory limit (:mod:`uascollab.resources`).
    """
    if not cell_size > 0 or not math.isfinite(cell_size):
        raise DataError(f"cell_size must be a positive number of metres, got {cell_size!r}")
    if int(margin) != margin or margin < 0:
        raise DataError(f"margin must be a non-negative integer, got {margin!r}")
    if len(recording) == 0:
        raise DataError(f"{recording.source}: no pedestrians to place on a grid")
    lo, hi = recording.bounds()
    span = np.ceil((hi - lo) / cell_size - 1e-9) + 2 * int(margin) + 1
    if not np.all(span <= MAX_SCENE_CELLS_PER_AXIS):
        raise DataError(
            f"{recording.source}: the scene spans {hi[0] - lo[0]:.6g} x {hi[1] - lo[1]:.6g} m, "
            f"{span[0]:.4g} x {span[1]:.4g} cells of {cell_size:g} m; at most "
            f"{MAX_SCENE_CELLS_PER_AXIS} cells per axis are supported (use a larger cell size)"
        )
    n = span.astype(np.int64)
    check_memory(float(n[0]) * float(n[1]) * 64.0,
                 f"the {int(n[0])}x{int(n[1])} grid of {recording.source}")
    return SceneMapping(
        xy_min=(float(lo[0]), float(lo[1])),
        cell_size=float(cell_size),
        margin=int(margin),
        n_x=int(n[0]),
        n_y=int(n[1]),
    )


def resampled_cells(
    recording: Recording, mapping: SceneMapping, dt: float
) -> dict[int, NDArray[np.float64]]:
    """Every track resampled to ``dt`` and expressed in continuous cell units.

    Parameters
    ----------
    recording : Recording
    mapping : SceneMapping
    dt : float
        The planner's step, seconds.

    Returns
    -------
    dict of int to ndarray of float64, shape (n_i, 2)
        By pedestrian id: positions at ``t_0 + j Δt`` in 0-based cell units.
    """
    return {pid: mapping.to_cell_units(resample_track(tr, dt)[1]) for pid, tr in recording.items()}
