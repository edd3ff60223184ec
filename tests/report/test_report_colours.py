"""One colour per human in every figure and the animation, legends on maps, the
separation figure with the collision distance, a colour bar and the goal in the
animation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgb
from PIL import Image

from uascollab.report import animation, figures
from uascollab.report._maps import GOAL_COLOUR
from uascollab.report._style import HUMAN_COLOURS, human_colour

OBS = np.zeros((12, 10), dtype=bool)
OBS[5, 2:8] = True
WS = {"1": np.array([0, 0]), "2": np.array([11, 9])}


def test_human_colours_are_distinct_and_stable() -> None:
    assert len(set(HUMAN_COLOURS)) == len(HUMAN_COLOURS)
    assert human_colour(0) == human_colour(len(HUMAN_COLOURS))
    assert "#ff7f0e" not in HUMAN_COLOURS and "#d62728" not in HUMAN_COLOURS


def test_uas_path_figure_colours_humans_and_has_a_legend() -> None:
    tracks = [np.array([[1, 1], [2, 2]]), np.array([[8, 8], [8, 7]])]
    fig = figures.uas_path_figure(OBS, WS, np.array([[0, 0], [1, 1]]), "1", "2",
                                  human_tracks=tracks, human_names=["ann", "bob"])
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.lines}
    assert to_rgb(lines["ann"].get_color()) == to_rgb(human_colour(0))
    assert to_rgb(lines["bob"].get_color()) == to_rgb(human_colour(1))
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"obstacle", "workstation", "ann", "bob", "UAS path"} <= set(labels)


def test_separation_figure_draws_every_human_and_the_collision_distance() -> None:
    t = np.arange(4) * 5.0
    sep = np.array([[3.0, 4.0], [2.0, 3.5], [1.0, 3.0], [0.4, 2.5]])
    fig = figures.separation_figure(t, sep, 0.5, names=["ann", "bob"],
                                    t_ticks=np.linspace(0, 15, 31),
                                    separation_ticks=np.linspace(3, 0.4, 31))
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.lines}
    np.testing.assert_array_equal(lines["ann"].get_ydata(), sep[:, 0])
    assert to_rgb(lines["bob"].get_color()) == to_rgb(human_colour(1))
    limit = lines["collision distance 0.5 m"]
    assert list(limit.get_ydata()) == [0.5, 0.5]
    assert "nearest human, flown" in lines


def _near(frame: np.ndarray, colour: str, tol: float = 12.0) -> int:
    want = np.asarray(to_rgb(colour)) * 255
    return int((np.abs(frame - want) < tol).all(axis=-1).sum())


def test_animation_colours_legend_colour_bar_and_goal(tmp_path: Path) -> None:
    uas = np.array([[0, 0], [1, 1], [2, 2]])
    hum = np.array([[[3, 8], [9, 1]], [[3, 7], [9, 2]], [[3, 6], [9, 3]]])
    heat = np.zeros((3, 12, 10))
    heat[:, 3, 5] = 0.9
    common = dict(dpi=60, human_names=["ann", "bob"])
    bare = animation.write_animation(tmp_path / "bare", OBS, WS, uas, hum, None, **common)
    out = animation.write_animation(tmp_path / "anim", OBS, WS, uas, hum, heat,
                                    goal=WS["2"], start=WS["1"], **common)
    with Image.open(out) as im:
        frame = np.asarray(im.convert("RGB"), dtype=float)
    for i in range(2):  # each human in their colour (marker and legend); the start
        # marker no longer shares human 0's green, so fewer such pixels at 60 dpi
        assert _near(frame, human_colour(i)) > 8
    # the goal star (and its legend entry): gold, antialiased at 60 dpi (it was human
    # 2's purple, whose dots counted too)
    assert _near(frame, GOAL_COLOUR, tol=40) > 10
    with Image.open(bare) as im:
        bare_frame = np.asarray(im.convert("RGB"), dtype=float)
    assert _near(bare_frame, GOAL_COLOUR, tol=40) < _near(frame, GOAL_COLOUR, tol=40)
    # the colour bar: a column of the heat colour map's purples right of the axes
    strong = np.asarray([0.45, 0.1, 0.65]) * 255 * 0.8 + 255 * 0.2
    right = frame[:, int(frame.shape[1] * 0.88):]
    assert (np.abs(right - strong) < 25).all(axis=-1).sum() > 20
    assert not (np.abs(bare_frame[:, int(bare_frame.shape[1] * 0.88):] - strong)
                < 25).all(axis=-1).sum()


def test_intention_figure_titles_in_the_human_colours() -> None:
    k = np.arange(3)
    probs = [("ann", ["3", "4"], np.full((3, 2), 0.5)), ("bob", ["5"], np.ones((3, 1)))]
    fig = figures.intention_figure(k, probs, colours=[human_colour(0), human_colour(1)])
    for i, ax in enumerate(fig.axes[:2]):
        assert to_rgb(ax.title.get_color()) == to_rgb(human_colour(i))
