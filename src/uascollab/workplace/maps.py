"""Occupancy maps from files: ROS ``map_server`` YAML (PGM/PNG) and Moving AI ``.map``.

Both readers return a :class:`PixelMap`, a boolean *blocked* map indexed ``[ix, iy]`` with
``iy = 0`` the **bottom** row (the image's last row, the Moving AI file's last line), so
that the picture drawn by ``uascollab map show`` looks like the file. :func:`load_grid_map`
turns it into grid cells.

ROS ``map_server`` (http://wiki.ros.org/map_server, *Value Interpretation*): a pixel's
colour ``x`` (channels averaged, alpha excluded) gives ``p = (255 - x) / 255``, or
``p = x / 255`` when ``negate`` is true. ``mode: trinary`` (default) and ``mode: scale``:
``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between unknown;
``scale`` also makes any pixel with alpha < 255 unknown. ``mode: raw``: the pixel value
is the occupancy itself (0..100, above 100 unknown, ``negate`` not applied). A pixel is
**blocked** unless it is free: occupied, unknown and in-between pixels are obstacles to
the UAS (the conservative reading). ``origin`` ``[x, y, yaw]`` is the map-frame pose of
the lower-left pixel's corner, kept in :attr:`PixelMap.origin`; a non-zero yaw (a rotated
map) is refused.

Moving AI (https://movingai.com/benchmarks/formats.html): a header ``type octile``,
``height H``, ``width W``, ``map``, then ``H`` rows of ``W`` characters. ``.`` and ``G``
(passable) and ``S`` (swamp, passable) are free; ``@`` and ``O`` (out of bounds), ``T``
(trees) and ``W`` (water, not passable from ordinary terrain) are blocked.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import WorkplaceError
from uascollab.workplace.map_files import (
    MOVINGAI_FREE,
    ROS_FIELDS,
    ROS_MODES,
    MapError,
    PathLike,
    PixelMap,
    read_map,
    read_movingai,
    read_ros_map,
    write_movingai,
    write_ros_map,
)

__all__ = [
    "MOVINGAI_FREE", "ROS_FIELDS", "ROS_MODES", "GridMap", "MapError", "PixelMap",
    "aggregate", "blocked_cell_source", "grid_fields_from_map", "load_grid_map", "read_map",
    "read_movingai", "read_ros_map", "resolve_map_path", "write_movingai", "write_ros_map",
]

#: Relative tolerance when comparing cell edges with pixel edges (scaled by the edge's
#: position) and cell sizes with resolutions. A resolution that went through a float32
#: (``nav_msgs/OccupancyGrid``'s ``resolution`` is one: 0.05 becomes 0.05000000074505806)
#: is off its decimal value by up to 6e-8 of it; 1e-6 absorbs that and is far below any
#: difference between a cell size and a resolution asked for on purpose.
_EPS = 1e-6


def _tol(edge: float) -> float:
    """The tolerance at a cell edge ``edge`` pixels from the map's corner."""
    return _EPS * max(1.0, abs(edge))


def pixels_per_cell(cell_size: float, resolution: float) -> float:
    """Cell edge in pixels, ``cell_size / resolution``, snapped to a whole number within
    :data:`_EPS` of it (so a float32 resolution aggregates as its decimal value would)."""
    factor = float(cell_size) / float(resolution)
    whole = round(factor)
    if whole >= 1 and abs(factor - whole) <= _EPS * factor:
        return float(whole)
    return factor


@dataclass(frozen=True, eq=False)
class GridMap:
    """A map aggregated onto grid cells.

    Attributes
    ----------
    blocked : ndarray of bool, shape (n_x, n_y)
        ``True`` where any blocked pixel overlaps the cell (or the cell reaches beyond
        the map, whose outside is unknown).
    cell_size : float
        Cell edge, metres.
    pixels : PixelMap
        The map as read.
    """

    blocked: NDArray[np.bool_]
    cell_size: float
    pixels: PixelMap

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_x, n_y)``."""
        return (int(self.blocked.shape[0]), int(self.blocked.shape[1]))

    def cell_pixels(self, cell: tuple[int, int]) -> tuple[range, range]:
        """Pixel columns and **image rows** (0 = top) overlapping a 0-based cell."""
        px = self.pixels
        f = 1.0 if px.resolution is None else pixels_per_cell(self.cell_size, px.resolution)
        ix, iy = cell
        x0, x1, y0e, y1e = ix * f, (ix + 1) * f, iy * f, (iy + 1) * f
        cols = range(math.floor(x0 + _tol(x0)), min(px.width, math.ceil(x1 - _tol(x1))))
        y0 = math.floor(y0e + _tol(y0e))
        y1 = min(px.height, math.ceil(y1e - _tol(y1e)))
        return cols, range(px.height - y1, px.height - y0)

    def cell_to_map_frame(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Map-frame coordinates (metres, the file's ``origin`` applied) of cell centres.

        Grid metres put cell ``i``'s centre at ``(i + 1) * cell_size``
        (``docs/CONVENTIONS.md``); in the map frame it is ``origin + (i + 0.5) * cell_size``.
        """
        c = np.asarray(cells, dtype=np.float64)
        o = np.asarray(self.pixels.origin[:2])
        return o + (c + 0.5) * self.cell_size


def _overlap(n_px: int, factor: float) -> NDArray[np.bool_]:
    """``A[j, i]``: pixel ``i`` overlaps cell ``j`` (cells ``factor`` pixels wide)."""
    span = n_px / factor
    n_cells = max(1, math.ceil(span - _tol(span)))
    j = np.arange(n_cells)[:, None]
    i = np.arange(n_px)[None, :]
    lo, hi = j * factor, (j + 1) * factor
    tol_lo, tol_hi = _EPS * np.maximum(1.0, lo), _EPS * np.maximum(1.0, hi)
    return (i + 1 > lo + tol_lo) & (i < hi - tol_hi)


def aggregate(blocked: ArrayLike, factor: float) -> NDArray[np.bool_]:
    """Blocked cells of a pixel map, cells ``factor >= 1`` pixels wide (conservative).

    A cell is blocked if any blocked pixel overlaps it, or if it reaches beyond the map.
    """
    b = np.asarray(blocked, dtype=bool)
    if not math.isfinite(factor) or factor < 1.0 - _EPS:
        raise WorkplaceError(f"factor must be finite and >= 1, got {factor}")
    factor = pixels_per_cell(factor, 1.0)
    if factor == 1.0:  # one pixel per cell: the overlap matrices are identities
        return np.array(b, dtype=bool)
    ax, ay = _overlap(b.shape[0], factor), _overlap(b.shape[1], factor)
    cells = (ax.astype(np.float32) @ b.astype(np.float32) @ ay.T.astype(np.float32)) > 0
    nx, ny = cells.shape
    if nx * factor > b.shape[0] + _tol(b.shape[0]):
        cells[-1, :] = True
    if ny * factor > b.shape[1] + _tol(b.shape[1]):
        cells[:, -1] = True
    return cells


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int, size: int, cell_size: float | None) -> GridMap:
    px = read_map(path)
    if px.resolution is None:
        c = 1.0 if cell_size is None else cell_size
        cells = np.array(px.blocked, dtype=bool)
    else:
        c = px.resolution if cell_size is None else cell_size
        if c < px.resolution * (1 - _EPS):
            raise MapError(f"{path}: grid.cell_size {c} m is finer than the map's resolution "
                           f"{px.resolution} m; give a coarser cell or none")
        cells = aggregate(px.blocked, pixels_per_cell(c, px.resolution))
    cells.setflags(write=False)
    return GridMap(cells, float(c), px)


def load_grid_map(path: PathLike, cell_size: float | None = None) -> GridMap:
    """Read a map file and aggregate it onto cells (cached by path, mtime and size).

    Parameters
    ----------
    path : str or os.PathLike
        A ROS map YAML or a Moving AI ``.map``.
    cell_size : float, optional
        Cell edge in metres. ROS: default the map's resolution; a coarser cell
        aggregates pixels conservatively; a finer one is an error. Moving AI: one
        character is one cell of this size (default 1 m).

    Returns
    -------
    GridMap
    """
    p = Path(path)
    if cell_size is not None and not (math.isfinite(cell_size) and cell_size > 0):
        raise MapError(f"{p}: cell size: expected a positive finite number of metres "
                       f"(got {cell_size!r})")
    try:
        st = p.stat()
    except FileNotFoundError:
        raise MapError(f"{p}: no such file") from None
    except OSError as exc:  # a link loop, a file on the way, no permission: not "missing"
        raise MapError(f"{p}: cannot read the map file "
                       f"({exc.strerror or type(exc).__name__})") from None
    # The map as named, its folders resolved but a link to the file kept
    # (uascollab.inputs.scenario_path): a ROS map's relative image is looked for beside
    # the link, as read_map and nav2 do, and as the output protection and the
    # scenario's digest name it (the link's target was read, with another image).
    from uascollab.inputs import scenario_path

    key = (str(scenario_path(p, None)), st.st_mtime_ns, st.st_size, cell_size)
    gm = _load_cached(*key)
    image = gm.pixels.image
    if image is not None and _stamp(image) != _IMAGE_STAMPS.get(key, _stamp(image)):
        _load_cached.cache_clear()  # the image changed behind an unchanged YAML
        gm = _load_cached(*key)
    if image is not None:
        _IMAGE_STAMPS[key] = _stamp(image)
    return gm


#: (modification time, size) of each cached ROS map's image, by cache key: a map whose
#: image is edited (its YAML unchanged) is read again.
_IMAGE_STAMPS: dict[tuple[str, int, int, float | None], tuple[int, int] | None] = {}


def _stamp(path: str) -> tuple[int, int] | None:
    try:
        st = Path(path).stat()
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


def resolve_map_path(path: PathLike, base_dir: PathLike | None = None) -> Path:
    """A map path as given in a scenario, made absolute (relative to ``base_dir``;
    :func:`uascollab.inputs.scenario_path`)."""
    from uascollab.inputs import scenario_path

    return scenario_path(path, base_dir)


def grid_fields_from_map(data: dict[str, object], base_dir: PathLike | None) -> dict[str, object]:
    """The ``grid`` block of a scenario with ``n_x``, ``n_y``, ``cell_size`` and an absolute
    ``map`` filled in from the map file (used by the scenario schema).

    Raises
    ------
    pydantic_core.PydanticCustomError
        The map cannot be read, or a given ``n_x``/``n_y``/``cell_size`` disagrees with it.
    """
    from pydantic_core import PydanticCustomError

    def fail(msg: str) -> PydanticCustomError:
        return PydanticCustomError("map_file", "{message}", {"message": msg})

    raw = data.get("map")
    if not isinstance(raw, str) or not raw.strip():
        raise fail(f"map: expected a file name (got {raw!r})")
    path = resolve_map_path(raw.strip(), base_dir)
    size = data.get("cell_size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int | float)
                             or not size > 0):
        raise fail(f"cell_size: expected a positive number of metres (got {size!r})")
    try:
        gm = load_grid_map(path, None if size is None else float(size))
    except MapError as exc:
        raise fail("map: " + "; ".join(exc.messages)) from None
    out = dict(data)
    out["map"] = str(path)
    out["cell_size"] = gm.cell_size
    for key, n in (("n_x", gm.shape[0]), ("n_y", gm.shape[1])):
        given = out.get(key)
        if given is not None and given != n:
            raise fail(f"{key}: {given!r} disagrees with the map {path.name}, which gives "
                       f"{n} cells of {gm.cell_size} m (omit {key} with a map)")
        out[key] = n
    return out


def blocked_cell_source(path: PathLike, cell_size: float | None, cell: tuple[int, int]) -> str:
    """Where a blocked 0-based cell comes from in its map file, for error messages:
    ``"map hall.yaml: image rows 80..83, columns 8..11"`` (ROS; blocked pixels only) or
    ``"map hall.map: line 12 (map row 8), column 5"`` (Moving AI); ``""`` when the map
    does not block the cell."""
    gm = load_grid_map(path, cell_size)
    x, y = cell
    if not (0 <= x < gm.shape[0] and 0 <= y < gm.shape[1]) or not gm.blocked[x, y]:
        return ""
    px = gm.pixels
    name = Path(px.source).name
    if px.kind == "movingai":
        row = px.height - 1 - y  # 0-based map row, top first
        first = px.first_row_line if px.first_row_line is not None else 5
        return f"map {name}: line {first + row} (map row {row + 1}), column {x + 1}"
    cols, rows = gm.cell_pixels(cell)
    img = px.blocked.T[::-1]  # image rows top first
    hit = np.argwhere(img[rows.start:rows.stop, cols.start:cols.stop])
    if not len(hit):
        return f"map {name}: the cell reaches beyond the image"
    offset = np.array([rows.start, cols.start])
    r0, c0 = hit.min(axis=0) + offset
    r1, c1 = hit.max(axis=0) + offset
    return f"map {name}: blocked pixels in image rows {r0}..{r1}, columns {c0}..{c1}"
