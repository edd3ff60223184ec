"""Figs. 8 and 11: dashed candidate paths, black actual dots, 1-based map orientation."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from PIL import Image

from figure_checks import legend_texts, legends_over_axes
from uascollab.errors import ReportError
from uascollab.report import HumanPaths, figures
from uascollab.report._style import OBSTACLE_COLOUR
from uascollab.workplace import Grid, astar

N = 30


def scene() -> tuple[np.ndarray, dict[str, np.ndarray], Grid]:
    obs = np.zeros((N, N), dtype=bool)
    obs[2:5, 18:22] = True  # tall block near the top-left: asymmetric under x <-> y
    obs[12:16, 10:14] = True
    ws = {"1": np.array([1, 1]), "6": np.array([25, 3]), "11": np.array([27, 27]),
          "16": np.array([3, 27]), "2": np.array([20, 8]), "7": np.array([9, 25]),
          "21": np.array([5, 14]), "22": np.array([20, 5])}
    return obs, ws, Grid(n_x=N, n_y=N, obstacles=obs)


def humans(grid: Grid, ws: dict[str, np.ndarray]) -> list[HumanPaths]:
    out = []
    for name, origin, cands, true in (("human 1", "1", ["6", "11", "16"], "11"),
                                      ("human 2", "2", ["7", "16"], "7")):
        paths = {c: astar(grid, tuple(ws[origin]), tuple(ws[c])) for c in cands}
        out.append(HumanPaths(name=name, origin=origin, candidate_paths=paths,
                              actual=paths[true][: len(paths[true]) - 2]))
    return out


def rgb_at(fig, ax, x: float, y: float) -> np.ndarray:
    """Rendered colour at data point (x, y), via the Agg buffer."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    buf = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    px, py = ax.transData.transform((x, y))
    return buf[buf.shape[0] - 1 - round(py), round(px)]


def test_desired_paths_dashed_per_candidate_and_black_dots(tmp_path: Path) -> None:
    obs, ws, grid = scene()
    hs = humans(grid, ws)
    fig = figures.desired_paths_figure(obs, ws, hs, path=tmp_path / "f8.png")
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == len(hs)
    for ax, h in zip(axes, hs, strict=True):
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        assert len(dashed) == len(h.candidate_paths)
        for ln, (c, p) in zip(dashed, h.candidate_paths.items(), strict=True):
            assert ln.get_label() == f"desired to WS {c}"
            # drawn in the paper's 1-based numbering
            np.testing.assert_array_equal(ln.get_xdata(), p[:, 0] + 1)
            np.testing.assert_array_equal(ln.get_ydata(), p[:, 1] + 1)
        dots = [ln for ln in ax.lines if ln.get_linestyle() == "None"]
        assert len(dots) == 1
        assert to_rgb(dots[0].get_color()) == (0.0, 0.0, 0.0)
        assert dots[0].get_marker() == "o"
        np.testing.assert_array_equal(dots[0].get_xdata(), h.actual[:, 0] + 1)
        assert "1-based" in ax.get_xlabel() and "1-based" in ax.get_ylabel()
        assert ax.get_xlim() == (0.5, N + 0.5)
    data = (tmp_path / "f8.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    Image.open(io.BytesIO(data)).verify()


def test_map_orientation_obstacle_cell_is_red_at_its_1_based_position() -> None:
    obs, ws, grid = scene()
    fig = figures.uas_path_figure(obs, ws, astar(grid, (5, 14), (20, 5)), "21", "22")
    ax = fig.axes[0]
    red = np.array(to_rgb(OBSTACLE_COLOUR))
    # 0-based obstacle cell (3, 20) is drawn at 1-based (4, 21); its transpose is free
    assert np.abs(rgb_at(fig, ax, 4.0, 21.0) - red).max() < 0.05
    assert np.abs(rgb_at(fig, ax, 21.0, 4.0) - red).max() > 0.3


def test_uas_path_line_start_goal_and_tracks() -> None:
    obs, ws, grid = scene()
    path = astar(grid, (5, 14), (20, 5))
    tracks = [h.actual for h in humans(grid, ws)]
    fig = figures.uas_path_figure(obs, ws, path, "21", "22", human_tracks=tracks)
    ax = fig.axes[0]
    (uas,) = [ln for ln in ax.lines if ln.get_label() == "UAS path"]
    np.testing.assert_array_equal(uas.get_xdata(), path[:, 0] + 1)
    np.testing.assert_array_equal(uas.get_ydata(), path[:, 1] + 1)
    assert len([ln for ln in ax.lines if ln.get_linestyle() == ":"]) == len(tracks)
    labels = legend_texts(fig)
    assert "start WS 21" in labels and "goal WS 22" in labels


def test_map_figures_differ_for_different_paths(tmp_path: Path) -> None:
    obs, ws, grid = scene()
    figures.uas_path_figure(obs, ws, astar(grid, (5, 14), (20, 5)), "21", "22",
                            path=tmp_path / "a.png")
    figures.uas_path_figure(obs, ws, astar(grid, (5, 14), (27, 27)), "21", "11",
                            path=tmp_path / "b.png")
    a = np.asarray(Image.open(tmp_path / "a.png").convert("RGB"))
    b = np.asarray(Image.open(tmp_path / "b.png").convert("RGB"))
    assert a.shape == b.shape and np.any(a != b)


def test_map_inputs_are_checked() -> None:
    obs, ws, _grid = scene()
    with pytest.raises(ReportError, match="uas_path"):
        figures.uas_path_figure(obs, ws, np.array([[0, N]]), "21", "22")
    with pytest.raises(ReportError, match="goal"):
        figures.uas_path_figure(obs, ws, np.array([[0, 0]]), "21", "99")
    bad = HumanPaths(name="h", origin="1", candidate_paths={"99": np.array([[0, 0]])},
                     actual=np.zeros((0, 2), np.int64))
    with pytest.raises(ReportError, match="'99'"):
        figures.desired_paths_figure(obs, ws, [bad])


def _half_metre_site() -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """The audit's 0.5 m hall (half.yaml): a 40 x 32 map whose obstacle block in the
    upper right (cells 33-40 x 25-32, 1-based) Fig. 11's legend covered entirely."""
    obs = np.zeros((40, 32), dtype=bool)
    obs[[0, -1], :] = obs[:, [0, -1]] = True  # the walls
    for y in (8, 16, 24):  # three shelf rows
        obs[6:30, y:y + 2] = True
    obs[32:, 24:] = True  # the office corner under the old legend
    obs[34:36, 12:14] = True
    ws = {"6": np.array([31, 5]), "7": np.array([27, 29]), "1": np.array([3, 3]),
          "2": np.array([3, 27]), "8": np.array([37, 3]), "9": np.array([37, 17])}
    uas = np.array([[31, 5], [30, 10], [30, 15], [30, 20], [30, 26], [27, 29]])
    return obs, ws, uas


def test_uas_path_legend_is_under_the_map_not_on_it() -> None:
    """An audit: in Fig. 11 of a 0.5 m map the legend (inside the axes, upper right)
    covered an obstacle block. It is under the map now, clear of the axes."""
    obs, ws, uas = _half_metre_site()
    tracks = [np.array([[3, 3], [5, 9], [19, 13]]), np.array([[3, 27], [19, 21]]),
              np.array([[37, 3], [37, 10]])]
    fig = figures.uas_path_figure(obs, ws, uas, "6", "7", human_tracks=tracks,
                                  human_names=["picker", "stocker", "visitor"])
    assert legends_over_axes(fig) == []
    assert fig.axes[0].get_legend() is None and len(fig.legends) == 1
    ax = fig.axes[0]
    (legend,) = fig.legends
    assert legend.get_window_extent().y1 <= ax.xaxis.label.get_window_extent().y0
    assert {"obstacle", "workstation", "picker", "stocker", "visitor", "UAS path",
            "start WS 6", "goal WS 7"} <= set(legend_texts(fig))
    for shape in ((60, 8), (8, 60)):  # wide and tall maps
        o = np.zeros(shape, dtype=bool)
        o[2:4, 2:4] = True
        w = {"a": np.array([0, 0]), "b": np.array([shape[0] - 1, shape[1] - 1])}
        f = figures.uas_path_figure(o, w, np.array([[0, 0], [1, 1]]), "a", "b")
        assert legends_over_axes(f) == [], shape


def test_desired_paths_legends_are_under_their_maps() -> None:
    """Fig. 8's legends sat inside each map ("best") and covered obstacles and
    workstations; each is under its own map now."""
    obs, ws, grid = scene()
    hs = humans(grid, ws) + humans(grid, ws)[:2]  # four panels: two rows
    fig = figures.desired_paths_figure(obs, ws, hs)
    assert legends_over_axes(fig) == []
    maps = [ax for ax in fig.axes if ax.get_visible()]
    assert len(maps) == 4 and all(ax.get_legend() is None for ax in maps)
    for ax, panel, h in zip(maps, fig.subfigs[:4], hs, strict=True):
        (legend,) = panel.legends
        labels = [t.get_text() for t in legend.get_texts()]
        assert labels[-1] == f"{h.name} actual"
        assert {f"desired to WS {c}" for c in h.candidate_paths} <= set(labels)
        # under its own map, not beside or under another one
        box, frame = legend.get_window_extent(), ax.get_window_extent()
        assert box.y1 <= frame.y0 and frame.x0 <= (box.x0 + box.x1) / 2 <= frame.x1
