"""Figs. 4, 5, 9, 10 and 12: the artists hold the input data; PNGs are valid and differ."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from uascollab.errors import ReportError
from uascollab.report import figures
from uascollab.workplace import ACTIONS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def png_pixels(path: Path) -> np.ndarray:
    """Check ``path`` is a valid, non-trivial PNG and return its RGB pixels."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 5_000
    with Image.open(io.BytesIO(data)) as im:
        im.verify()
    with Image.open(io.BytesIO(data)) as im:
        assert im.format == "PNG"
        px = np.asarray(im.convert("RGB"), dtype=float)
    assert px.std() > 5.0  # not a blank canvas
    return px


def differ(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape != b.shape or bool(np.any(a != b))


def beta_rows(t: np.ndarray, dt: float) -> np.ndarray:
    """β(s) = 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷ and its time derivatives, one segment."""
    p = np.polynomial.Polynomial([0, 0, 0, 0, 35, -84, 70, -20])
    s = t / dt
    return np.array([p.deriv(i)(s) / dt**i for i in range(5)])


def test_state_count_lines_log_axis_and_png(tmp_path: Path) -> None:
    n_x = np.array([10, 20, 30, 40, 50])
    taus = np.array([5, 10, 20])
    counts = np.outer(taus, n_x**2 - 7)  # |S| = (n_x n_y - |O|) n_tau with |O| = 7
    fig = figures.state_count_figure(n_x, taus, counts, path=tmp_path / "a.png")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    assert len(ax.lines) == taus.size
    for line, row in zip(ax.lines, counts, strict=True):
        np.testing.assert_array_equal(line.get_xdata(), n_x)
        np.testing.assert_array_equal(line.get_ydata(), row)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        r"$n_\tau$ = 5", r"$n_\tau$ = 10", r"$n_\tau$ = 20"]
    a = png_pixels(tmp_path / "a.png")
    figures.state_count_figure(n_x, taus, counts * 3, path=tmp_path / "b.png")
    assert differ(a, png_pixels(tmp_path / "b.png"))


def test_state_count_rejects_bad_shapes_and_non_positive() -> None:
    with pytest.raises(ReportError, match="counts"):
        figures.state_count_figure([1, 2], [1], np.ones((2, 2)))
    with pytest.raises(ReportError, match="positive"):
        figures.state_count_figure([1, 2], [1], np.zeros((1, 2)))


def test_beta_figure_rows_and_segment_marks(tmp_path: Path) -> None:
    dt = 5.0
    t = np.linspace(0.0, dt, 101)
    rows = beta_rows(t, dt)
    fig = figures.beta_figure(t, rows, dt, path=tmp_path / "b.png")
    assert len(fig.axes) == 5
    for ax, row in zip(fig.axes, rows, strict=True):
        data_lines = [ln for ln in ax.lines if ln.get_label() != "_segment"]
        assert len(data_lines) == 1
        np.testing.assert_allclose(data_lines[0].get_ydata(), row)
    # rest to rest: β goes 0 -> 1, β̇ vanishes at both ends (closed form)
    y0 = fig.axes[0].lines[0].get_ydata()
    assert y0[0] == pytest.approx(0.0) and y0[-1] == pytest.approx(1.0)
    png_pixels(tmp_path / "b.png")
    # three segments: two interior boundaries at 5 s and 10 s
    t3 = np.linspace(0.0, 3 * dt, 301)
    r3 = np.vstack([np.interp(t3 % dt, t, r) for r in rows[:4]])
    fig3 = figures.beta_figure(t3, r3, dt)
    assert len(fig3.axes) == 4
    marks = [ln.get_xdata()[0] for ln in fig3.axes[0].lines if ln.get_label() == "_segment"]
    np.testing.assert_allclose(marks, [5.0, 10.0])


def test_beta_figure_rejects_wrong_rows() -> None:
    t = np.linspace(0, 1, 5)
    with pytest.raises(ReportError, match="beta_derivs"):
        figures.beta_figure(t, np.zeros((3, 5)), 1.0)
    with pytest.raises(ReportError, match="dt"):
        figures.beta_figure(t, np.zeros((4, 5)), -1.0)


def test_intention_one_line_per_candidate(tmp_path: Path) -> None:
    k = np.arange(12)
    rng = np.random.default_rng(3)
    probs = []
    for h, n_c in enumerate((3, 2, 1)):
        p = rng.random((k.size, n_c))
        probs.append((f"human {h + 1}", [str(6 + 5 * j + h) for j in range(n_c)],
                      p / p.sum(axis=1, keepdims=True)))
    fig = figures.intention_figure(k, probs, path=tmp_path / "i.png")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 3
    for ax, (_name, cands, p) in zip(visible, probs, strict=True):
        assert len(ax.lines) == len(cands)
        for j, line in enumerate(ax.lines):
            np.testing.assert_allclose(line.get_ydata(), p[:, j])
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"WS {c}" for c in cands]
    png_pixels(tmp_path / "i.png")


def test_intention_rejects_bad_probabilities() -> None:
    k = np.arange(3)
    with pytest.raises(ReportError, match="human 1"):
        figures.intention_figure(k, [("human 1", ["6", "11"], np.ones((3, 3)))])
    with pytest.raises(ReportError, match=r"\[0, 1\]"):
        figures.intention_figure(k, [("human 1", ["6"], np.full((3, 1), 1.5))])


@settings(max_examples=15, deadline=None)
@given(st.lists(st.integers(0, 8), min_size=1, max_size=40))
def test_actions_are_numbered_one_to_nine(actions: list[int]) -> None:
    a = np.array(actions, dtype=np.int64)
    k = np.arange(a.size)
    fig = figures.actions_figure(k, a)
    ax = fig.axes[0]
    assert len(ax.lines) == 1
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), a + 1)
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), k)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == [f"{i + 1} {n}" for i, n in enumerate(ACTIONS)]
    assert labels[0].endswith("E") and labels[-1].endswith("O")


def test_actions_png_differs_between_inputs(tmp_path: Path) -> None:
    figures.actions_figure(np.arange(6), np.array([0, 0, 1, 1, 8, 8]), path=tmp_path / "a.png")
    figures.actions_figure(np.arange(6), np.array([4, 4, 5, 6, 7, 8]), path=tmp_path / "b.png")
    assert differ(png_pixels(tmp_path / "a.png"), png_pixels(tmp_path / "b.png"))


def test_actions_reject_out_of_range() -> None:
    with pytest.raises(ReportError, match="actions"):
        figures.actions_figure(np.arange(2), np.array([0, 9]))
    with pytest.raises(ReportError, match="actions"):
        figures.actions_figure(np.arange(2), np.array([0.5, 1.0]))


def test_xy_tracking_dashed_desired_and_actual(tmp_path: Path) -> None:
    t = np.linspace(0.0, 10.0, 201)
    r_d = np.column_stack([6 + t, 15 - 0.5 * t, np.ones_like(t)])
    r = r_d + 0.02 * np.sin(t)[:, None]
    r[150:, 2] = -0.3  # sinks below the floor
    fig = figures.xy_tracking_figure(t, r, r_d, path=tmp_path / "x.png")
    assert len(fig.axes) == 3  # x, y and the altitude with the floor
    floor = [ln for ln in fig.axes[2].lines if ln.get_linestyle() == ":"]
    assert len(floor) == 1 and set(floor[0].get_ydata()) == {0.0}
    assert min(fig.axes[2].get_ylim()) < -0.3  # the dip below the floor is in view
    for i, ax in enumerate(fig.axes):
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
        assert len(dashed) == 1 and len(solid) == 1
        np.testing.assert_allclose(dashed[0].get_ydata(), r_d[:, i])
        np.testing.assert_allclose(solid[0].get_ydata(), r[:, i])
        assert "(m)" in ax.get_ylabel()
    assert fig.axes[2].get_xlabel() == "t (s)"
    png_pixels(tmp_path / "x.png")
    with pytest.raises(ReportError, match="r_d"):
        figures.xy_tracking_figure(t, r, r_d[:, :2])


def test_save_into_missing_folder_is_a_report_error(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="does not exist"):
        figures.actions_figure(np.arange(2), np.array([0, 1]), path=tmp_path / "no" / "a.png")
