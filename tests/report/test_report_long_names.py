"""Long names a user chose (humans) stay legible: shortened in figures, never across the
next panel or out of the figure."""

from __future__ import annotations

import numpy as np

from figure_checks import texts_inside
from uascollab.labels import FIGURE_LABEL_CHARS
from uascollab.report.figures import (
    HumanPaths,
    desired_paths_figure,
    intention_figure,
    separation_figure,
)

LONG = "forklift_operator_with_a_long_name_" * 2  # 70 characters


def test_separation_legend_shortens_a_long_name() -> None:
    t = np.arange(5.0)
    fig = separation_figure(t, np.ones((5, 2)), 0.5, names=[LONG, "h2"])
    shown = texts_inside(fig)
    assert LONG not in " ".join(shown) and "h2" in shown
    assert any(s.startswith("forklift_op") and s.endswith("long_name_") for s in shown)
    assert all(len(s) <= 40 for s in shown)


def test_intention_and_desired_path_titles_do_not_cross_the_next_panel() -> None:
    k = np.arange(4)
    probs = np.full((4, 2), 0.5)
    fig = intention_figure(k, [(LONG, ["1", "2"], probs), ("h2", ["1", "2"], probs)])
    titles = [ax.title.get_text() for ax in fig.axes if ax.title.get_text()]
    assert titles[0].startswith("(a) forklift_op") and len(titles[0]) <= FIGURE_LABEL_CHARS + 4
    texts_inside(fig)
    obstacles = np.zeros((10, 10), dtype=bool)
    workstations = {"1": np.array([1, 1]), "2": np.array([8, 8]), "3": np.array([1, 8])}
    humans = [HumanPaths(LONG, "1", {"2": np.array([[1, 1], [8, 8]])}, np.array([[1, 1]])),
              HumanPaths("h2", "3", {"2": np.array([[1, 8], [8, 8]])}, np.array([[1, 8]]))]
    fig = desired_paths_figure(obstacles, workstations, humans)
    shown = texts_inside(fig)
    assert LONG not in " ".join(shown)
    assert any(s.startswith("(a) forklift_o") and s.endswith("from WS 1") for s in shown)


def test_two_long_names_sharing_start_and_end_stay_apart() -> None:
    """Two names that differ only in the middle were shortened to the same label: one
    legend entry could not be told from the other."""
    from uascollab.labels import figure_label, figure_labels

    a = "forklift_operator_north_wing_A_night_shift_team"
    b = "forklift_operator_north_wing_B_night_shift_team"
    assert figure_label(a) == figure_label(b)  # the collision
    assert figure_labels([a, b]) == [figure_label(a, FIGURE_LABEL_CHARS - 3) + " #1",
                                     figure_label(b, FIGURE_LABEL_CHARS - 3) + " #2"]
    assert all(len(s) <= FIGURE_LABEL_CHARS for s in figure_labels([a, b]))
    assert figure_labels([a, "h2"]) == [figure_label(a), "h2"]  # no collision: unchanged
    t = np.arange(5.0)
    shown = texts_inside(separation_figure(t, np.ones((5, 2)), 0.5, names=[a, b]))
    legend = [s for s in shown if s.startswith("forklift")]
    assert len(legend) == 2 and legend[0] != legend[1]
    k = np.arange(4)
    probs = np.full((4, 2), 0.5)
    fig = intention_figure(k, [(a, ["1", "2"], probs), (b, ["1", "2"], probs)])
    titles = [ax.title.get_text() for ax in fig.axes if ax.title.get_text()]
    assert titles[0].endswith(" #1") and titles[1].endswith(" #2")
