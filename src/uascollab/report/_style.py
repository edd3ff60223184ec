"""Shared styling, input checks and map drawing for the report's figures.

Every figure of :mod:`uascollab.report` is a :class:`matplotlib.figure.Figure` built
without :mod:`matplotlib.pyplot`, so nothing ever opens a window and no global figure
list grows. The Agg backend is selected only when nothing else was asked for (no
``MPLBACKEND`` and :mod:`matplotlib.pyplot` not yet imported).

Map axes speak the paper's **1-based** cell numbers (``docs/CONVENTIONS.md``): the
internal 0-based cell ``(ix, iy)`` is drawn at ``(ix + 1, iy + 1)`` and the cell covers
``[ix + 0.5, ix + 1.5] × [iy + 0.5, iy + 1.5]``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, cast

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap, to_rgba
from matplotlib.figure import Figure, SubFigure
from matplotlib.legend import Legend
from matplotlib.patches import Rectangle
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ReportError

if os.environ.get("MPLBACKEND") is None and "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

#: rcParams applied while a report figure is built (the user's globals are untouched).
RC: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linestyle": ":",
    "lines.linewidth": 1.4,
    "savefig.dpi": 110,
    "figure.dpi": 100,
}

#: Colours used consistently across figures.
OBSTACLE_COLOUR = "#d62728"  # red, as the paper's Fig. 7 obstacles
WORKSTATION_COLOUR = "#1f77b4"  # blue, as the paper's Fig. 7 workstations
UAS_COLOUR = "#ff7f0e"
HUMAN_COLOUR = "black"

#: One colour per human, the same in every figure, the animation and the Gymnasium
#: render (human ``i`` has ``HUMAN_COLOURS[i % len(HUMAN_COLOURS)]``); none is the
#: UAS's orange, the obstacles' red or the workstations' blue.
HUMAN_COLOURS = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
                 "#7f7f7f", "#393b79", "#637939", "#843c39")


def human_colour(i: int) -> str:
    """The colour of human ``i`` (0-based) in every figure."""
    return HUMAN_COLOURS[i % len(HUMAN_COLOURS)]


#: Line styles cycled for candidate paths / candidate probabilities.
CANDIDATE_COLOURS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")

_OBSTACLE_CMAP = ListedColormap(np.array([(1.0, 1.0, 1.0, 0.0), to_rgba(OBSTACLE_COLOUR)]))


@contextmanager
def style() -> Iterator[None]:
    """Apply :data:`RC` for the duration of a figure's construction."""
    with matplotlib.rc_context(cast(Any, RC)):
        yield


def new_figure(nrows: int, ncols: int, *, width: float, height: float,
               **kwargs: Any) -> tuple[Figure, NDArray[Any]]:
    """A pyplot-free figure with a 2-D array of axes, shape (nrows, ncols)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def legend_below(container: Figure | SubFigure, ax: Axes, width: float, *,
                 fontsize: float = 7.0) -> Legend | None:
    """Put ``ax``'s legend under the map, outside the axes, in ``container``'s layout.

    A legend inside a map's axes covers map content wherever it goes (Fig. 11's
    ``loc="best"`` hid an obstacle block of a 0.5 m map). A figure (or subfigure)
    legend ``"outside lower center"`` is part of the constrained layout: it sits under
    the x label and never overlaps the axes. A row holds at most four entries, and as
    many as ``width`` (inches, the container's) gives about 1.6 in each. Returns the
    legend, or ``None`` when ``ax`` has nothing labelled.
    """
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    per_row = max(1, int(width / 1.6))
    return container.legend(handles, labels, loc="outside lower center",
                            ncols=min(len(labels), 4, per_row), fontsize=fontsize,
                            framealpha=0.85)


def finish(fig: Figure, path: Path | str | None) -> Figure:
    """Save ``fig`` as a PNG at ``path`` when given, then return it."""
    if path is not None:
        p = Path(path)
        if not p.parent.exists():
            raise ReportError(f"cannot save figure: folder {str(p.parent)!r} does not exist")
        with style():
            fig.savefig(p, format="png")
    return fig


def as_array(value: ArrayLike, name: str, *, ndim: int, dtype: Any = float,
             shape: tuple[int | None, ...] | None = None) -> NDArray[Any]:
    """Convert ``value`` and check its dimensions; raise :class:`ReportError` naming ``name``.

    ``shape`` entries that are ``None`` are free.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ReportError(f"{name} cannot be read as an array of {np.dtype(dtype)}: {exc}") from exc
    if arr.ndim != ndim:
        raise ReportError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if shape is not None:
        for axis, (want, got) in enumerate(zip(shape, arr.shape, strict=True)):
            if want is not None and want != got:
                raise ReportError(
                    f"{name} must have length {want} along axis {axis}, got shape {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ReportError(f"{name} contains NaN or infinite values")
    return arr


def check_cells(cells: ArrayLike, name: str, n_x: int, n_y: int) -> NDArray[np.int64]:
    """Check an array of 0-based cells, shape (..., 2), lies on an ``n_x × n_y`` grid."""
    c = np.asarray(cells)
    if c.ndim < 1 or c.shape[-1] != 2:
        raise ReportError(f"{name} must have shape (..., 2), got {c.shape}")
    if c.size and not np.issubdtype(c.dtype, np.integer):
        if not np.all(np.isfinite(c)) or not np.all(c == np.round(c)):
            raise ReportError(f"{name} must hold integer cell indices")
    c = c.astype(np.int64)
    off = (c[..., 0] < 0) | (c[..., 0] >= n_x) | (c[..., 1] < 0) | (c[..., 1] >= n_y)
    if np.any(off):
        bad = c[off][0]
        raise ReportError(
            f"{name} has cell ({int(bad[0])}, {int(bad[1])}) (0-based) off the "
            f"{n_x} x {n_y} grid")
    return c


def check_obstacles(obstacles: ArrayLike) -> NDArray[np.bool_]:
    """The obstacle mask as a bool array, shape (n_x, n_y)."""
    obs = np.asarray(obstacles)
    if obs.ndim != 2 or obs.shape[0] < 1 or obs.shape[1] < 1:
        raise ReportError(f"obstacles must be a 2-D (n_x, n_y) mask, got shape {obs.shape}")
    return obs.astype(bool)


def check_workstations(workstations: Mapping[str, ArrayLike], n_x: int,
                       n_y: int) -> dict[str, NDArray[np.int64]]:
    """Workstation name -> 0-based cell, shape (2,), each checked to lie on the grid."""
    out: dict[str, NDArray[np.int64]] = {}
    for name, cell in workstations.items():
        c = check_cells(cell, f"workstations[{name!r}]", n_x, n_y)
        if c.shape != (2,):
            raise ReportError(f"workstations[{name!r}] must be one cell, shape (2,), got {c.shape}")
        out[str(name)] = c
    return out


def plot_xy(cells: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """1-based plot coordinates ``(x, y)`` of 0-based cells, shape (..., 2)."""
    return cells[..., 0] + 1, cells[..., 1] + 1


#: Most cells drawn along a map's side: a figure is about 900 pixels wide, and a
#: 10,000 x 10,000 map drawn cell by cell took 7.4 GB and 55 s (``map show``).
MAX_DRAWN_CELLS = 2000


def display_cells(obstacles: NDArray[np.bool_]) -> tuple[NDArray[np.uint8], int]:
    """The obstacle mask as drawn: blocks of ``k x k`` cells, blocked if any cell is.

    Parameters
    ----------
    obstacles : ndarray of bool, shape (n_x, n_y)

    Returns
    -------
    shown : ndarray of uint8, shape (ceil(n_x / k), ceil(n_y / k))
        1 where a block holds an obstacle.
    k : int
        Cells per block side, the smallest that keeps both sides at most
        :data:`MAX_DRAWN_CELLS` (1 for every map up to that size).
    """
    n_x, n_y = obstacles.shape
    k = max(1, -(-max(n_x, n_y) // MAX_DRAWN_CELLS))
    if k == 1:
        return obstacles.astype(np.uint8), 1
    bx, by = -(-n_x // k), -(-n_y // k)
    padded = np.zeros((bx * k, by * k), dtype=bool)
    padded[:n_x, :n_y] = obstacles
    blocks = np.asarray(padded.reshape(bx, k, by, k).any(axis=(1, 3)), dtype=np.uint8)
    return blocks, k


def draw_map(ax: Axes, obstacles: NDArray[np.bool_],
             workstations: Mapping[str, NDArray[np.int64]], *,
             highlight: Mapping[str, str] | None = None, label_all: bool = True) -> None:
    """Draw obstacles (red cells) and workstations (blue squares) on 1-based cell axes.

    Parameters
    ----------
    ax : Axes
        Target axes.
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle mask, 0-based ``[ix, iy]``.
    workstations : dict of str to ndarray, shape (2,)
        Workstation name -> 0-based cell.
    highlight : dict of str to str, optional
        Workstation name -> colour for workstations to emphasise (start, goal, candidates).
    label_all : bool
        Write every workstation's name; otherwise only the highlighted ones are named and
        the others drawn faint.
    """
    n_x, n_y = obstacles.shape
    shown, k = display_cells(obstacles)
    ax.imshow(shown.T, origin="lower", cmap=_OBSTACLE_CMAP, vmin=0.0, vmax=1.0,
              extent=(0.5, shown.shape[0] * k + 0.5, 0.5, shown.shape[1] * k + 0.5),
              interpolation="nearest", zorder=0)
    if obstacles.any():  # a zero-size patch gives the obstacles a legend entry
        ax.add_patch(Rectangle((0.5, 0.5), 0.0, 0.0, color=OBSTACLE_COLOUR, label="obstacle"))
    highlight = dict(highlight or {})
    if workstations:
        names = list(workstations)
        xy = np.array([workstations[n] for n in names], dtype=np.int64) + 1
        faint = to_rgba(WORKSTATION_COLOUR, 1.0 if label_all else 0.35)
        colours = [to_rgba(highlight[n]) if n in highlight else faint for n in names]
        ax.scatter(xy[:, 0], xy[:, 1], marker="s", s=22, c=colours, edgecolors="none",
                   zorder=2, label="workstation")
        for n, (x, y) in zip(names, xy, strict=True):
            if label_all or n in highlight:
                ax.annotate(n, (x, y), xytext=(3, 3), textcoords="offset points",
                            fontsize=6.5, color=highlight.get(n, WORKSTATION_COLOUR), zorder=3)
    ax.set_xlim(0.5, n_x + 0.5)
    ax.set_ylim(0.5, n_y + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cell, 1-based)")
    ax.set_ylabel("y (cell, 1-based)")
    ax.grid(False)
