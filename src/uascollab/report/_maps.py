"""Map figures of the paper: Fig. 8 (desired and actual human paths) and Fig. 11 (UAS path).

Axes are the paper's 1-based cell numbers; inputs are 0-based cells (docs/CONVENTIONS.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ReportError
from uascollab.labels import figure_labels
from uascollab.report._series import ws_label
from uascollab.report._style import (
    CANDIDATE_COLOURS,
    HUMAN_COLOUR,
    UAS_COLOUR,
    check_cells,
    check_obstacles,
    check_workstations,
    draw_map,
    finish,
    human_colour,
    legend_below,
    new_figure,
    plot_xy,
    style,
)

# Not among HUMAN_COLOURS (they were humans 1 and 2's green and purple: only the marker
# shapes told the UAS's start and goal from those humans).
START_COLOUR = "black"
GOAL_COLOUR = "#ffd700"  # gold, drawn with a black edge where it is a marker
ORIGIN_COLOUR = "#444444"  # Fig. 8: distinct from every candidate colour


@dataclass(frozen=True, eq=False)
class HumanPaths:
    """One human's desired and actual paths for Fig. 8.

    Parameters
    ----------
    name : str
        The human's name (subplot title).
    origin : str
        Name of the workstation the human departs from.
    candidate_paths : dict of str to ndarray of int, shape (L, 2)
        Candidate next workstation name -> desired A* path, 0-based cells, origin first.
    actual : ndarray of int, shape (T, 2)
        The human's observed cells, 0-based.
    colour : str, optional
        The human's colour in every figure (``report._style.human_colour``); default
        black.
    """

    name: str
    origin: str
    candidate_paths: dict[str, NDArray[np.int64]] = field(default_factory=dict)
    actual: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    colour: str | None = None


def desired_paths_figure(obstacles: ArrayLike, workstations: Mapping[str, ArrayLike],
                         humans: Sequence[HumanPaths], *,
                         path: Path | str | None = None) -> Figure:
    """Fig. 8: per human, dashed desired A* paths to each candidate and black actual dots.

    Parameters
    ----------
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle mask, 0-based ``[ix, iy]``.
    workstations : dict of str to ndarray of int, shape (2,)
        Workstation name -> 0-based cell.
    humans : list of HumanPaths
        One subplot each, in order, titled ``(a)``, ``(b)``, ...
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One map axes per human, each in a subfigure of its own (``fig.subfigs``) whose
        legend (``subfig.legends[0]``) is under the map; each axes holds one dashed line per
        candidate (labelled with the candidate's workstation) and one line of dots in the
        human's colour for the actual positions.
    """
    obs = check_obstacles(obstacles)
    n_x, n_y = obs.shape
    ws = check_workstations(workstations, n_x, n_y)
    if not humans:
        raise ReportError("humans must list at least one HumanPaths")
    checked = []
    for h in humans:
        if h.origin not in ws:
            raise ReportError(f"human {h.name!r}: origin {h.origin!r} is not a workstation")
        cands = {}
        for c, p in h.candidate_paths.items():
            if c not in ws:
                raise ReportError(f"human {h.name!r}: candidate {c!r} is not a workstation")
            cells = check_cells(p, f"human {h.name!r} candidate_paths[{c!r}]", n_x, n_y)
            if cells.ndim != 2 or cells.shape[0] < 1:
                raise ReportError(f"human {h.name!r} candidate_paths[{c!r}] must have shape (L, 2)")
            cands[c] = cells
        actual = check_cells(h.actual, f"human {h.name!r} actual", n_x, n_y).reshape(-1, 2)
        checked.append((h, cands, actual))
    n = len(checked)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    with style():
        # one subfigure per human, its legend under its map: inside the axes ("best")
        # the legend covered obstacles and workstations of the map
        fig = Figure(figsize=(3.5 * ncols, 4.1 * nrows + 0.3), layout="constrained")
        panels = fig.subfigures(nrows, ncols, squeeze=False)
        long_names = figure_labels([h.name for h, _, _ in checked])
        short_names = figure_labels([h.name for h, _, _ in checked], 20)
        for i, (h, cands, actual) in enumerate(checked):
            panel = panels[i // ncols, i % ncols]
            ax = panel.subplots()
            hl = {h.origin: ORIGIN_COLOUR}
            hl.update({c: CANDIDATE_COLOURS[j % len(CANDIDATE_COLOURS)]
                       for j, c in enumerate(cands)})
            draw_map(ax, obs, ws, highlight=hl, label_all=False)
            for j, (c, cells) in enumerate(cands.items()):
                x, y = plot_xy(cells)
                ax.plot(x, y, ls="--", lw=1.3, color=CANDIDATE_COLOURS[j % len(CANDIDATE_COLOURS)],
                        label=f"desired to {ws_label(c)}", zorder=4)
            x, y = plot_xy(actual)
            ax.plot(x, y, ls="none", marker="o", ms=2.6, color=h.colour or HUMAN_COLOUR,
                    label=f"{long_names[i]} actual", zorder=5)
            name = short_names[i]
            ax.set_title(f"({chr(ord('a') + i)}) {name} from {ws_label(h.origin)}"
                         if i < 26 else name)
            legend_below(panel, ax, 3.5, fontsize=6.5)
        fig.suptitle("Fig. 8: desired A* paths the UAS assumes (dashed) and actual "
                     "positions (dots)")
    return finish(fig, path)


def uas_path_figure(obstacles: ArrayLike, workstations: Mapping[str, ArrayLike],
                    uas_path: ArrayLike, start: str, goal: str,
                    human_tracks: Sequence[ArrayLike] | None = None, *,
                    human_names: Sequence[str] | None = None,
                    path: Path | str | None = None) -> Figure:
    """Fig. 11: the UAS's path on the map with obstacles and workstations.

    Parameters
    ----------
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle mask, 0-based ``[ix, iy]``.
    workstations : dict of str to ndarray of int, shape (2,)
        Workstation name -> 0-based cell.
    uas_path : ndarray of int, shape (T, 2)
        The UAS's cell at each step ``k``, 0-based.
    start, goal : str
        Names of the UAS's start and goal workstations (highlighted).
    human_tracks : list of ndarray of int, shape (T_h, 2), optional
        Human cells over time, dotted lines in each human's colour
        (``report._style.human_colour``).
    human_names : list of str, optional
        The humans' names for the legend (default ``human 1..``).
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One map axes; the UAS path is the line labelled ``"UAS path"``. The legend is a
        figure legend under the map (``fig.legends[0]``), so it never covers the map.
    """
    obs = check_obstacles(obstacles)
    n_x, n_y = obs.shape
    ws = check_workstations(workstations, n_x, n_y)
    for role, name in (("start", start), ("goal", goal)):
        if name not in ws:
            raise ReportError(f"{role} workstation {name!r} is not in workstations")
    up = check_cells(uas_path, "uas_path", n_x, n_y)
    if up.ndim != 2 or up.shape[0] < 1:
        raise ReportError(f"uas_path must have shape (T, 2) with T >= 1, got {up.shape}")
    tracks = [check_cells(tr, f"human_tracks[{i}]", n_x, n_y).reshape(-1, 2)
              for i, tr in enumerate(human_tracks or [])]
    with style():
        fig, axes = new_figure(1, 1, width=5.6, height=5.9)
        ax = axes[0, 0]
        draw_map(ax, obs, ws, highlight={start: START_COLOUR, goal: GOAL_COLOUR})
        names = figure_labels(list(human_names)) if human_names is not None else []
        for i, tr in enumerate(tracks):
            x, y = plot_xy(tr)
            ax.plot(x, y, ls=":", lw=1.1, color=human_colour(i), alpha=0.85,
                    label=names[i] if i < len(names) else f"human {i + 1}", zorder=3)
        x, y = plot_xy(up)
        ax.plot(x, y, marker="o", ms=3, color=UAS_COLOUR, lw=1.6, label="UAS path", zorder=5)
        sx, sy = plot_xy(ws[start])
        gx, gy = plot_xy(ws[goal])
        ax.scatter([sx], [sy], marker="^", s=70, color=START_COLOUR, zorder=6,
                   label=f"start {ws_label(start)}")
        ax.scatter([gx], [gy], marker="*", s=110, color=GOAL_COLOUR, zorder=6,
                   label=f"goal {ws_label(goal)}")
        # under the map, as map show's: inside the axes ("best") it covered an obstacle
        # block of a 0.5 m map, and any place inside can cover some map's content
        legend_below(fig, ax, 5.6)
        ax.set_title("Fig. 11: UAS path in the workplace")
    return finish(fig, path)


def workplace_figure(obstacles: ArrayLike, workstations: Mapping[str, ArrayLike], *,
                     start: str | None = None, goal: str | None = None, title: str = "",
                     path: Path | str | None = None) -> Figure:
    """The workplace alone: obstacles, every workstation with its id, start and goal.

    Parameters
    ----------
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle mask, 0-based ``[ix, iy]``.
    workstations : dict of str to ndarray of int, shape (2,)
        Workstation name -> 0-based cell (may be empty).
    start, goal : str, optional
        The UAS's start and goal workstations, marked when given.
    title : str
        Axes title.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One map axes with a legend.
    """
    obs = check_obstacles(obstacles)
    n_x, n_y = obs.shape
    ws = check_workstations(workstations, n_x, n_y)
    marks = [(r, n) for r, n in (("start", start), ("goal", goal)) if n is not None]
    for role, name in marks:
        if name not in ws:
            raise ReportError(f"{role} workstation {name!r} is not in workstations")
    side = 6.0 if max(n_x, n_y) <= 60 else 8.0
    with style():
        # at least 4 x 3.2 inches: a 3000 x 200 map gave a 0.9-inch-high figure whose
        # title and ticks overlapped and whose map was not visible
        fig, axes = new_figure(1, 1, width=max(4.0, side * min(1.0, n_x / n_y) + 1.0),
                               height=max(3.2, side * min(1.0, n_y / n_x) + 0.9))
        ax = axes[0, 0]
        draw_map(ax, obs, ws, label_all=len(ws) <= 60)
        for role, name in marks:
            assert name is not None
            x, y = plot_xy(ws[name])
            ax.scatter([x], [y], marker="^" if role == "start" else "*",
                       s=70 if role == "start" else 110,
                       color=START_COLOUR if role == "start" else GOAL_COLOUR, zorder=6,
                       label=f"UAS {role} {ws_label(name)}")
        # a figure legend "outside" is part of the constrained layout; an axes legend
        # anchored beside the axes was cut at the figure's right edge on a tall map,
        # and one outside on the right pushed the y label out of the figure there
        legend_below(fig, ax, fig.get_size_inches()[0])
        ax.set_title(title or f"workplace {n_x} x {n_y} cells")
    return finish(fig, path)
