"""Building the library's objects (grid, Petri net, cells) from a validated scenario."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uascollab.scenario.schema import ObstacleSpec, Scenario
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.petri import PetriNet


def obstacle_mask(spec: ObstacleSpec, n_x: int, n_y: int) -> NDArray[np.bool_]:
    """The obstacle set ``O`` as a boolean map, shape (n_x, n_y), built with array ops.

    Cells, rectangles (inclusive bounds) and discs are given in 1-based cell numbers;
    parts outside the grid are clipped. A disc covers every cell whose centre lies within
    ``radius`` of ``centre``.
    """
    mask = np.zeros((n_x, n_y), dtype=bool)
    if spec.cells:
        c = np.asarray(spec.cells, dtype=np.int64) - 1
        ok = (c[:, 0] >= 0) & (c[:, 0] < n_x) & (c[:, 1] >= 0) & (c[:, 1] < n_y)
        mask[c[ok, 0], c[ok, 1]] = True
    for r in spec.rectangles:
        x0, x1 = max(min(r.x_min, r.x_max), 1) - 1, min(max(r.x_min, r.x_max), n_x)
        y0, y1 = max(min(r.y_min, r.y_max), 1) - 1, min(max(r.y_min, r.y_max), n_y)
        if x0 < x1 and y0 < y1:
            mask[x0:x1, y0:y1] = True
    for disc in spec.discs:
        # Each disc touches only its bounding box: memory stays O(box), not O(grid x discs).
        (cx, cy), rad = disc.centre, disc.radius
        x0, x1 = max(int(np.floor(cx - rad)), 1), min(int(np.ceil(cx + rad)), n_x)
        y0, y1 = max(int(np.floor(cy - rad)), 1), min(int(np.ceil(cy + rad)), n_y)
        if x0 > x1 or y0 > y1:
            continue
        xs = np.arange(x0, x1 + 1, dtype=np.float64)[:, None]
        ys = np.arange(y0, y1 + 1, dtype=np.float64)[None, :]
        mask[x0 - 1 : x1, y0 - 1 : y1] |= (xs - cx) ** 2 + (ys - cy) ** 2 <= rad * rad
    return mask


def build_grid(scenario: Scenario) -> Grid:
    """The workplace grid with its obstacle map (the map file's, if any, and the
    scenario's own obstacles)."""
    g = scenario.grid
    mask = obstacle_mask(scenario.obstacles, g.n_x, g.n_y)
    if g.map is not None:  # hand-given obstacles are added on top of the map's
        from uascollab.workplace.maps import load_grid_map

        mask |= load_grid_map(g.map, g.cell_size).blocked
    return Grid(g.n_x, g.n_y, g.cell_size, mask)


def workstation_cells(scenario: Scenario) -> dict[str, tuple[int, int]]:
    """Workstation id -> 0-based cell."""
    return {w.id: (w.cell[0] - 1, w.cell[1] - 1) for w in scenario.workstations}


def cell_workstations(scenario: Scenario) -> dict[tuple[int, int], str]:
    """0-based cell -> workstation id (the inverse of :func:`workstation_cells`)."""
    return {c: ws for ws, c in workstation_cells(scenario).items()}


def build_petri_net(scenario: Scenario) -> PetriNet:
    """The scenario's Petri net; its places are the workstation ids."""
    from uascollab.petri import PetriNet

    p = scenario.petri
    return PetriNet(
        places=[w.id for w in scenario.workstations],
        transitions=list(p.transitions),
        human_arcs=[(a.source, a.target, a.weight) for a in p.human_arcs],
        uas_arcs=[(a.source, a.target, a.weight) for a in p.uas_arcs],
        marking_human=dict(p.marking.human),
        marking_uas=dict(p.marking.uas),
    )


def cells_array(cells: list[tuple[int, int]]) -> NDArray[np.int64]:
    """A list of cells as an int64 array of shape (n, 2)."""
    return np.asarray(cells, dtype=np.int64).reshape(-1, 2)
