"""ETH/UCY loader errors, resampling against a closed form, scene placement, replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uascollab.errors import DataError, HumanMotionError
from uascollab.humans import (
    HumanMotion,
    RecordedWalker,
    load_eth_ucy,
    place_scene,
    resample_track,
    resampled_cells,
)
from uascollab.workplace import Grid

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"
needs_data = pytest.mark.skipif(
    not (DATA / "biwi_hotel.txt").is_file(),
    reason=f"shared pedestrian data not found at {DATA}",
)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.txt"
    p.write_text(text)
    return p


def test_groups_by_id_and_sorts_by_frame(tmp_path: Path) -> None:
    p = _write(tmp_path, "20\t2\t1.0\t1.0\n0 1 0.0 0.0\n10\t1\t0.5\t0.25\n\n0\t2\t3.0\t3.0\n")
    rec = load_eth_ucy(p)
    assert sorted(rec) == [1, 2]
    np.testing.assert_array_equal(rec[1].frames, [0, 10])
    np.testing.assert_allclose(rec[1].t, [0.0, 0.4])
    np.testing.assert_allclose(rec[2].xy, [[3.0, 3.0], [1.0, 1.0]])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0 1 0.0 0.0\n10 1 0.5\n", r"scene\.txt:2: expected 4 fields"),
        ("0 1 0.0 0.0\n10 1 abc 0.5\n", r"scene\.txt:2: field 3 \(x\) is not a number$"),
        ("0 1 0.0 nan\n", r"scene\.txt:1: field 4 \(y\) is not finite \(got nan\)$"),
        ("0 1.5 0.0 0.0\n", r"scene\.txt:1: field 2 \(pedestrian id\) is not an integer$"),
        ("1e300 1 0.0 0.0\n", r"scene\.txt:1: field 1 \(frame\) is larger than"),
        ("0 1 0 0\n10 1 1 1\n0 1 2 2\n", r"scene\.txt:3: pedestrian 1 appears twice in frame 0"),
        ("\n\n", "no observations"),
    ],
)
def test_malformed_rows(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(DataError, match=match):
        load_eth_ucy(_write(tmp_path, text))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such file"):
        load_eth_ucy(tmp_path / "absent.txt")


def test_resampling_constant_velocity_closed_form(tmp_path: Path) -> None:
    # x(t) = 1 + 1.2 t, y(t) = -2 + 0.5 t sampled every 0.4 s over 6 s with a gap.
    frames = np.r_[np.arange(0, 80, 10), np.arange(110, 151, 10)]
    t = frames / 25.0
    rows = "".join(
        f"{f} 3 {float(1 + 1.2 * s)!r} {float(-2 + 0.5 * s)!r}\n"
        for f, s in zip(frames, t, strict=True)
    )
    tr = load_eth_ucy(_write(tmp_path, rows))[3]
    ts, xy = resample_track(tr, 0.7)
    n = int(np.floor(6.0 / 0.7)) + 1
    np.testing.assert_allclose(ts, 0.7 * np.arange(n))
    np.testing.assert_allclose(xy[:, 0], 1 + 1.2 * ts, atol=1e-12)
    np.testing.assert_allclose(xy[:, 1], -2 + 0.5 * ts, atol=1e-12)
    with pytest.raises(DataError, match="dt"):
        resample_track(tr, 0.0)


def test_placement_convention(tmp_path: Path) -> None:
    p = _write(tmp_path, "0 1 -3.0 10.0\n10 1 1.9 12.0\n0 2 0.0 11.0\n")
    rec = load_eth_ucy(p)
    m = place_scene(rec, 0.5, margin=3)
    # Extent 4.9 x 2.0 m -> ceil(9.8)=10, ceil(4)=4 cells, plus 2*3 margin, plus 1.
    assert (m.n_x, m.n_y) == (17, 11)
    np.testing.assert_allclose(m.to_cell_units([-3.0, 10.0]), [3.0, 3.0])
    np.testing.assert_allclose(m.to_cell_units([1.9, 12.0]), [12.8, 7.0])
    np.testing.assert_allclose(m.to_world(m.to_cell_units([[0.3, 11.7]])), [[0.3, 11.7]])
    # The grid's own metres (docs/CONVENTIONS.md) agree with the cell the point lies in.
    grid = m.grid
    w = np.array([0.3, 11.7])
    np.testing.assert_array_equal(
        grid.to_cell(w - np.array(m.xy_min) + (m.margin + 1) * m.cell_size), m.to_cells(w)
    )
    with pytest.raises(DataError, match="cell_size"):
        place_scene(rec, -1.0)


def test_recorded_walker_replays_cells() -> None:
    cells = np.array([[1, 1], [2, 1], [4, 2], [4, 3]])
    w = RecordedWalker(cells, grid=Grid(6, 6))
    assert isinstance(w, HumanMotion)
    with pytest.raises(HumanMotionError, match="start_leg"):
        w.step()
    with pytest.raises(HumanMotionError, match=r"origin \(0, 1\)"):
        w.start_leg((0, 1), (4, 3), 0)
    w.start_leg(w.origin, w.destination, 5)
    out = []
    while not w.arrived:
        out.append(w.step())
    np.testing.assert_array_equal(out, cells[1:])
    np.testing.assert_array_equal(w.step(), [4, 3])
    assert w.k == 9
    with pytest.raises(HumanMotionError, match="off the 6x6 grid"):
        RecordedWalker([[1, 1], [7, 1]], grid=Grid(6, 6))


@needs_data
def test_shared_files_load_and_replay() -> None:
    for name, n_ped in (("biwi_hotel.txt", 389), ("crowds_zara01.txt", 148)):
        rec = load_eth_ucy(DATA / name)
        assert len(rec) == n_ped
        m = place_scene(rec, 0.5)
        cells = resampled_cells(rec, m, 0.4)
        assert set(cells) == set(rec)
        allc = np.concatenate(list(cells.values()))
        assert allc.min() >= m.margin - 1e-9
        assert np.all(allc.max(axis=0) <= np.array([m.n_x, m.n_y]) - 1 - m.margin + 1e-9)
        pid = max(rec, key=lambda i: len(rec[i]))
        w = RecordedWalker.from_recording(rec, pid, m, 0.4)
        w.start_leg(w.origin, w.destination, 0)
        served = [w.origin]
        while not w.arrived:
            served.append(w.step())
        np.testing.assert_array_equal(served, np.rint(cells[pid]).astype(int))


@pytest.mark.parametrize(("name", "named", "hint"), [
    ("$UASCOLLAB_AUDIT_UNSET/x.txt", "variable UASCOLLAB_AUDIT_UNSET in the path is not", False),
    ("${UASCOLLAB_PEDESTRIANS}/x.txt", "variable UASCOLLAB_PEDESTRIANS in the path", True),
    ("$UASCOLLAB_AUDIT_A/$UASCOLLAB_AUDIT_B/x.txt",
     "variables UASCOLLAB_AUDIT_A, UASCOLLAB_AUDIT_B in the path are not set", False),
])
def test_an_unset_variable_in_a_recording_path_is_named(
    monkeypatch: pytest.MonkeyPatch, name: str, named: str, hint: bool
) -> None:
    """The message said "point UASCOLLAB_PEDESTRIANS at the folder" whatever the unset
    variable was ($DATA/x.txt sent the user to set another variable)."""
    from uascollab.humans.recordings import load_eth_ucy

    for var in ("UASCOLLAB_PEDESTRIANS", "UASCOLLAB_AUDIT_UNSET", "UASCOLLAB_AUDIT_A",
                "UASCOLLAB_AUDIT_B"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(DataError) as info:
        load_eth_ucy(name)
    assert named in str(info.value)
    assert ("point UASCOLLAB_PEDESTRIANS at" in str(info.value)) == hint
