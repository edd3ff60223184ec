"""The animation: T frames, blitted frames equal fully re-rendered ones, progress, formats."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from uascollab.errors import ReportError
from uascollab.report import animation

N = 20
T = 12


def run_data() -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    obs = np.zeros((N, N), dtype=bool)
    obs[8:11, 8:12] = True
    ws = {"21": np.array([1, 1]), "22": np.array([15, 17]), "3": np.array([4, 15])}
    k = np.arange(T)
    uas = np.column_stack([1 + k, 1 + k])
    hum = np.stack([np.column_stack([np.full(T, 3), 2 + k]),
                    np.column_stack([18 - k, np.full(T, 4)])], axis=1)
    xx, yy = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    heat = np.exp(-((xx[None] - hum[:, 0, 0, None, None]) ** 2
                    + (yy[None] - hum[:, 0, 1, None, None]) ** 2) / 4.0)
    return obs, ws, uas, hum, heat


def frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return [np.asarray(f.convert("RGB"), dtype=float) for f in ImageSequence.Iterator(im)]


def test_gif_has_one_frame_per_step_and_reports_progress(tmp_path: Path) -> None:
    obs, ws, uas, hum, heat = run_data()
    calls: list[tuple[int, int]] = []
    out = animation.write_animation(tmp_path / "anim.png", obs, ws, uas, hum, heat, fps=5,
                                    progress=lambda d, t: calls.append((d, t)))
    assert out == tmp_path / "anim.gif" and out.exists()
    fr = frames(out)
    assert len(fr) == T
    assert calls == [(i + 1, T) for i in range(T)]
    # the UAS moves, so consecutive frames differ
    assert all(np.any(a != b) for a, b in itertools.pairwise(fr))
    with Image.open(out) as im:
        assert im.info["duration"] == 200  # 5 frames per second


def test_blitted_frames_match_fully_rendered_frames(tmp_path: Path) -> None:
    obs, ws, uas, hum, heat = run_data()
    a = frames(animation.write_animation(tmp_path / "blit", obs, ws, uas, hum, heat))
    b = frames(animation.write_animation(tmp_path / "full", obs, ws, uas, hum, heat, blit=False))
    assert len(a) == len(b) == T
    for fa, fb in zip(a, b, strict=True):
        assert fa.shape == fb.shape
        # same picture up to palette quantization of the two GIF encoders: no pixel is off
        # by more than a quantization step (a frame one step off fails: markers move)
        assert np.abs(fa - fb).max(axis=-1).max() < 80
    shifted = np.abs(a[1] - b[0]).max(axis=-1)
    assert shifted.max() >= 80


def test_without_heat_and_without_humans(tmp_path: Path) -> None:
    obs, ws, uas, _hum, _heat = run_data()
    out = animation.write_animation(tmp_path / "a", obs, ws, uas, np.zeros((T, 0, 2), int), None)
    assert len(frames(out)) == T


def test_mp4_needs_ffmpeg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    obs, ws, uas, hum, heat = run_data()
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)
    with pytest.raises(ReportError, match="ffmpeg"):
        animation.write_animation(tmp_path / "a", obs, ws, uas, hum, heat, fmt="mp4")
    out = animation.write_animation(tmp_path / "a", obs, ws, uas[:3], hum[:3], heat[:3],
                                    fmt="auto")
    assert out.suffix == ".gif"


def test_inputs_are_checked(tmp_path: Path) -> None:
    obs, ws, uas, hum, heat = run_data()
    with pytest.raises(ReportError, match="human_cells"):
        animation.write_animation(tmp_path / "a", obs, ws, uas, hum[:-1], heat)
    with pytest.raises(ReportError, match="heat"):
        animation.write_animation(tmp_path / "a", obs, ws, uas, hum, heat[:, :5])
    with pytest.raises(ReportError, match="uas_cells"):
        animation.write_animation(tmp_path / "a", obs, ws, uas + N, hum, heat)


@pytest.mark.parametrize("shape", [(20, 20), (60, 8), (8, 60)])
@pytest.mark.parametrize("n_humans", [1, 9])
def test_legend_is_under_the_map_on_any_map(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            shape: tuple[int, int], n_humans: int) -> None:
    """The legend was anchored at (0.5, -0.1) of the axes: on a wide map (the equal
    aspect makes the axes short, and the offset with them) it covered the tick labels
    and the x label. It is at the foot of the frame now, clear of the map (and the
    colour bar) and under the x label."""
    from matplotlib.figure import Figure

    from figure_checks import all_legends, legends_over_axes

    made: list[Figure] = []

    class Recorded(Figure):
        def __init__(self, *args: object, **kwargs: object) -> None:
            super().__init__(*args, **kwargs)  # type: ignore[arg-type]
            made.append(self)

    monkeypatch.setattr(animation, "Figure", Recorded)
    obs = np.zeros(shape, dtype=bool)
    obs[2:4, 2:4] = True
    ws = {"1": np.array([0, 0]), "2": np.array([shape[0] - 1, shape[1] - 1])}
    uas = np.array([[0, 0], [1, 1], [1, 2]])
    hum = np.array([[[5, 5]] * n_humans] * 3)
    animation.write_animation(tmp_path / "a", obs, ws, uas, hum,
                              np.ones((3, *shape), np.float32), blit=False,
                              start=ws["1"], goal=ws["2"])
    (fig,) = made
    assert legends_over_axes(fig) == []
    (legend,) = all_legends(fig)
    box = legend.get_window_extent()
    assert box.y1 <= fig.axes[0].xaxis.label.get_window_extent().y0  # under the x label
    assert box.y0 >= 0
