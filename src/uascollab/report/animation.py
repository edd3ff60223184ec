"""Animation of a run: the map with obstacles and workstations, the predicted heat map,
the humans and the UAS, one frame per discrete step ``k``.

Frames are produced by updating the artists in place (``set_data`` / ``set_offsets``),
never by re-plotting, and written with matplotlib's :class:`~matplotlib.animation.PillowWriter`
(GIF) or, where an ``ffmpeg`` executable exists, :class:`~matplotlib.animation.FFMpegWriter`
(MP4). Map axes are the paper's 1-based cell numbers.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from numpy.typing import ArrayLike
from PIL import Image

from uascollab.errors import ReportError
from uascollab.labels import figure_labels
from uascollab.report._maps import GOAL_COLOUR, START_COLOUR
from uascollab.report._style import (
    HUMAN_COLOUR,
    UAS_COLOUR,
    as_array,
    check_cells,
    check_obstacles,
    check_workstations,
    draw_map,
    human_colour,
    style,
)

#: Heat-map colours: transparent at zero occupancy, opaque purple at the maximum.
HEAT_CMAP = ListedColormap(
    np.column_stack([np.full(256, 0.45), np.full(256, 0.1), np.full(256, 0.65),
                     np.linspace(0.0, 0.8, 256)]), name="uascollab_heat")

Progress = Callable[[int, int], None]


class _BlitPillowWriter(PillowWriter):
    """:class:`PillowWriter` that takes each frame from the figure's already drawn Agg
    buffer (the caller blits) instead of re-rendering the whole figure per frame, and
    quantizes it to a 256-colour palette with Pillow's fast octree."""

    _frames: list[Image.Image]

    def grab_frame(self, **savefig_kwargs: object) -> None:
        rgba = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        img = Image.fromarray(rgba[..., :3].copy(), "RGB")
        self._frames.append(img.quantize(colors=256, method=Image.Quantize.FASTOCTREE))


def ffmpeg_available() -> bool:
    """Whether an ``ffmpeg`` executable is on ``PATH`` (MP4 output possible)."""
    return shutil.which("ffmpeg") is not None


def write_animation(path_stem: Path | str, obstacles: ArrayLike,
                    workstations: Mapping[str, ArrayLike], uas_cells: ArrayLike,
                    human_cells: ArrayLike, heat: ArrayLike | None, fps: int = 4, *,
                    fmt: Literal["gif", "mp4", "auto"] = "gif", dpi: float = 72,
                    trail: int = 10, blit: bool = True,
                    progress: Progress | None = None, goal: ArrayLike | None = None,
                    start: ArrayLike | None = None,
                    human_names: Sequence[str] | None = None) -> Path:
    """Write the run's animation and return the file written.

    Parameters
    ----------
    path_stem : path-like
        Output path without extension; any suffix is replaced by ``.gif`` or ``.mp4``.
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle mask, 0-based ``[ix, iy]``.
    workstations : dict of str to ndarray of int, shape (2,)
        Workstation name -> 0-based cell.
    uas_cells : ndarray of int, shape (T, 2)
        The UAS's cell at each step ``k = 0..T-1``, 0-based.
    human_cells : ndarray of int, shape (T, n_h, 2)
        Every human's cell at each step, 0-based (``n_h`` may be 0).
    heat : ndarray, shape (T, n_x, n_y), optional
        Predicted occupancy drawn under the co-workers (for instance the intention-weighted
        occupancy of Eq. 22 summed over the horizon), any non-negative scale; the colour
        scale is fixed over the whole animation (``0..max(heat)``).
    fps : int
        Frames (steps) per second.
    fmt : {"gif", "mp4", "auto"}
        ``"mp4"`` needs ``ffmpeg`` on ``PATH`` (else :class:`ReportError`); ``"auto"``
        writes MP4 where ffmpeg exists and GIF otherwise. GIF is the default because it
        embeds in any browser as an ``<img>``.
    dpi : float
        Resolution; the frame is 5.8 x 5.8 inches.
    trail : int
        Number of past UAS cells drawn as a trail (0 for none).
    blit : bool
        GIF only: draw the static map (axes, ticks, obstacles) once and per frame redraw
        only the moving artists (about 2x faster). ``False`` re-renders every frame with
        the stock :class:`PillowWriter`; MP4 always re-renders.
    progress : callable(done, total), optional
        Called after each frame with the number of frames written and ``T``.
    goal, start : ndarray of int, shape (2,), optional
        The UAS's goal (a star) and start (a triangle) cells, 0-based.
    human_names : list of str, optional
        Legend names of the humans, each drawn in their colour
        (``report._style.human_colour``); default ``human 1..n_h``.

    The frame has a legend (obstacles, workstations, humans, UAS, start, goal) at the
    foot of the frame, under the map and its x label (the margin grows with its rows),
    and a colour bar of the heat map's scale.

    Returns
    -------
    Path
        The file written (``path_stem`` with suffix ``.gif`` or ``.mp4``), ``T`` frames.
    """
    obs = check_obstacles(obstacles)
    n_x, n_y = obs.shape
    ws = check_workstations(workstations, n_x, n_y)
    uas = check_cells(uas_cells, "uas_cells", n_x, n_y)
    if uas.ndim != 2 or uas.shape[0] < 1:
        raise ReportError(f"uas_cells must have shape (T, 2) with T >= 1, got {uas.shape}")
    n_t = uas.shape[0]
    hum_raw = np.asarray(human_cells)
    if hum_raw.ndim != 3 or hum_raw.shape[0] != n_t or hum_raw.shape[2] != 2:
        raise ReportError(f"human_cells must have shape ({n_t}, n_h, 2), got {hum_raw.shape}")
    hum = check_cells(hum_raw, "human_cells", n_x, n_y) if hum_raw.size else \
        hum_raw.astype(np.int64)
    hm = None
    if heat is not None:
        hm = as_array(heat, "heat", ndim=3, shape=(n_t, n_x, n_y))
        if np.any(hm < 0):
            raise ReportError("heat must be non-negative")
    if not fps > 0:
        raise ReportError(f"fps must be positive, got {fps!r}")
    if fmt not in ("gif", "mp4", "auto"):
        raise ReportError(f"fmt must be 'gif', 'mp4' or 'auto', got {fmt!r}")
    if fmt == "mp4" and not ffmpeg_available():
        raise ReportError("fmt='mp4' needs an ffmpeg executable on PATH; none was found")
    use_mp4 = fmt == "mp4" or (fmt == "auto" and ffmpeg_available())
    out = Path(path_stem).with_suffix(".mp4" if use_mp4 else ".gif")
    if not out.parent.exists():
        raise ReportError(f"cannot write animation: folder {str(out.parent)!r} does not exist")

    with style():
        fig = Figure(figsize=(5.8, 5.8))
        fig.subplots_adjust(left=0.1, right=0.9, bottom=0.2, top=0.94)
        ax = fig.add_subplot()
        draw_map(ax, obs, ws, label_all=False)
        heat_img = None
        if hm is not None:
            vmax = float(hm.max()) or 1.0
            heat_img = ax.imshow(hm[0].T, origin="lower", cmap=HEAT_CMAP, vmin=0.0, vmax=vmax,
                                 extent=(0.5, n_x + 0.5, 0.5, n_y + 0.5),
                                 interpolation="nearest", zorder=1)
            fig.colorbar(heat_img, ax=ax, fraction=0.04, pad=0.02,
                         label="predicted human occupancy")
        n_h = hum.shape[1]
        colours = [human_colour(i) for i in range(n_h)]
        names = list(human_names) if human_names is not None else [
            f"human {i + 1}" for i in range(n_h)]
        if len(names) != n_h:
            raise ReportError(f"human_names has {len(names)} entries for {n_h} humans")
        humans_art = ax.scatter(hum[0, :, 0] + 1, hum[0, :, 1] + 1, s=28,
                                c=colours if n_h else HUMAN_COLOUR, edgecolors="black",
                                linewidths=0.4, zorder=4, label="_humans")
        for label, colour in zip(figure_labels(names), colours, strict=True):  # legend
            ax.scatter([], [], s=28, c=colour, edgecolors="black", linewidths=0.4,
                       label=label)
        for role, cell, marker, colour in (("start", start, "^", START_COLOUR),
                                           ("goal", goal, "*", GOAL_COLOUR)):
            if cell is not None:
                c = check_cells(cell, role, n_x, n_y).reshape(2)
                ax.scatter([c[0] + 1], [c[1] + 1], marker=marker, s=90 if role == "goal" else 60,
                           color=colour, edgecolors="black", linewidths=0.4, zorder=3,
                           label=f"UAS {role}")
        (trail_art,) = ax.plot([], [], color=UAS_COLOUR, lw=1.2, alpha=0.6, zorder=4)
        (uas_art,) = ax.plot([uas[0, 0] + 1], [uas[0, 1] + 1], marker="o", ms=8, ls="none",
                             color=UAS_COLOUR, markeredgecolor="black", zorder=5, label="UAS")
        title = ax.set_title("")
        # a figure legend in the band under the map: an axes legend anchored at
        # (0.5, -0.1) of the axes covered the tick labels and the x label when the map
        # was wide (the equal aspect shrinks the axes' height, and the offset with it)
        handles, labels = ax.get_legend_handles_labels()
        rows = -(-len(labels) // 4)
        fig.subplots_adjust(bottom=max(0.2, 0.11 + 0.03 * rows))
        legend = fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.01),
                            ncol=4, fontsize=6.5, framealpha=0.8)

        moving: list[Artist] = [a for a in (heat_img, humans_art, trail_art, uas_art, title)
                                if a is not None]
        use_blit = blit and not use_mp4
        if use_blit:
            fig.set_dpi(dpi)
            canvas = FigureCanvasAgg(fig)
            # the workstation markers and the legend are redrawn too so that the heat map
            # stays beneath them
            moving += [c for c in ax.collections if c.get_label() in ("workstation",
                                                                         "UAS start",
                                                                         "UAS goal")]
            moving.append(legend)
            moving.sort(key=lambda a: a.get_zorder())
            for a in moving:
                a.set_animated(True)
            # matplotlib < 3.11 still draws an animated AxesImage in canvas.draw(); hide it
            # so that the background holds only the static map
            if heat_img is not None:
                heat_img.set_visible(False)
            canvas.draw()
            background = canvas.copy_from_bbox(fig.bbox)
            if heat_img is not None:
                heat_img.set_visible(True)
        writer: PillowWriter | FFMpegWriter
        if use_mp4:
            writer = FFMpegWriter(fps=fps)
        else:
            writer = _BlitPillowWriter(fps=fps) if use_blit else PillowWriter(fps=fps)
        with writer.saving(fig, str(out), dpi):
            for k in range(n_t):
                if heat_img is not None and hm is not None:
                    heat_img.set_data(hm[k].T)
                humans_art.set_offsets(hum[k] + 1)
                lo = max(0, k - trail)
                trail_art.set_data(uas[lo:k + 1, 0] + 1, uas[lo:k + 1, 1] + 1)
                uas_art.set_data([uas[k, 0] + 1], [uas[k, 1] + 1])
                title.set_text(f"step k = {k}   (cells, 1-based)")
                if use_blit:
                    canvas.restore_region(background)
                    for a in moving:
                        ax.draw_artist(a)
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, n_t)
    return out
