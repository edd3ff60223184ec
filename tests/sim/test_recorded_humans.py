"""A recorded ETH/UCY pedestrian replayed in the closed loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from extras import needs_social_force
from uascollab.errors import ScenarioError
from uascollab.humans import load_eth_ucy, resample_track
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"
ZARA = DATA / "crowds_zara01.txt"

pytestmark = pytest.mark.skipif(not ZARA.exists(), reason=f"{ZARA} not found (../shared)")


def _with_recording(pid: int, **extra: object) -> object:
    motion = {"model": "recorded", "file": str(ZARA), "pedestrian": pid, **extra}
    # A recorded human's destination is where its recording ends: the paper's
    # destination of h1 (WS 6) is dropped, not silently ignored.
    return apply_overrides(load_embedded("paper"), {"humans.0.motion": motion,
                                                    "humans.0.destination": None})


def test_replayed_pedestrian_follows_the_recording() -> None:
    s = _with_recording(8)
    res = simulate(s, track=False)  # type: ignore[arg-type]
    assert res.status == "reached_goal"
    # Independent placement: resample, translate the first sample onto WS 1's centre,
    # round to cells.
    _, xy = resample_track(load_eth_ucy(ZARA)[8], s.clock.dt)  # type: ignore[attr-defined]
    start = np.array(s.cell(s.humans[0].start), dtype=float)  # type: ignore[attr-defined]
    expected = np.rint(xy - xy[0] + start).astype(int)
    n = min(len(expected), len(res.human_cells))
    assert np.array_equal(res.human_cells[:n, 0], expected[:n])
    # The Petri destination is the candidate nearest the recording's end.
    cands = res.legs[0].candidates
    dist = [np.hypot(*(np.array(s.cell(c)) - expected[-1])) for c in cands]  # type: ignore[attr-defined]
    assert res.legs[0].destination == cands[int(np.argmin(dist))]


def test_recording_off_the_grid_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion.*offset"):
        _with_recording(90)
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.pedestrian"):
        _with_recording(100000)
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.file"):
        apply_overrides(load_embedded("paper"), {"humans.0.motion": {
            "model": "recorded", "file": str(DATA / "nope.txt"), "pedestrian": 1}})


def test_an_id_reused_after_a_long_gap_is_refused_in_a_scenario(tmp_path: Path) -> None:
    """A scenario's recorded human bridged a gap of any length with a straight line, while
    intent-eval refused one of more than 60 s: one rule now (``check_gaps``)."""
    from uascollab.errors import DataError, HumanMotionError
    from uascollab.humans import RecordedWalker, place_scene
    from uascollab.humans.recordings import check_gaps

    rec = tmp_path / "gap.txt"
    rows = [f"{10 * j}\t7\t{0.4 * j:.1f}\t1.0" for j in range(5)]
    rows += [f"{1600 + 10 * j}\t7\t{1.6 + 0.1 * j:.1f}\t1.0" for j in range(5)]  # 62.4 s later
    rec.write_text("\n".join(rows) + "\n")
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.pedestrian.*"
                       r"not seen for 62\.4 s, between frames 40 and 1600"):
        apply_overrides(load_embedded("paper"), {"humans.0.motion": {
            "model": "recorded", "file": str(rec), "pedestrian": 7}})
    recording = load_eth_ucy(rec)
    with pytest.raises(HumanMotionError, match=r"not seen for 62\.4 s"):
        RecordedWalker.from_recording(recording, 7, place_scene(recording, 0.5), 0.4)
    with pytest.raises(DataError, match="at most 60 s"):
        check_gaps(recording[7], rec)
    rec.write_text("\n".join(rows[:5] + [f"{1500 + 10 * j}\t7\t{1.6 + 0.1 * j:.1f}\t1.0"
                                          for j in range(5)]) + "\n")  # a 58.4-s gap: kept
    check_gaps(load_eth_ucy(rec)[7], rec)


def test_social_force_humans_in_the_closed_loop() -> None:
    needs_social_force()
    # The reachable-set layer: with the paper's method alone this run collides (see
    # tests/sim/test_outcome.py).
    s = apply_overrides(load_embedded("paper"), {"humans.*.motion": {"model": "social_force"},
                                                 "safety.mode": "reachable"})
    a = simulate(s, seed=1, track=False)
    b = simulate(s, seed=1, track=False)
    assert a.status == "reached_goal"
    assert np.array_equal(a.human_cells, b.human_cells)  # deterministic
    grid = a.grid
    assert grid.is_free(a.human_cells.reshape(-1, 2)).all()
    # The humans walk from their start workstations (first leg) toward the destination.
    starts = np.array([s.cell(h.start) for h in s.humans])
    assert np.array_equal(a.human_cells[0], starts)
    dest = np.array([s.cell(h.destination) for h in s.humans])  # type: ignore[arg-type]
    d0 = np.abs(a.human_cells[0] - dest).sum()
    d1 = np.abs(a.human_cells[-1] - dest).sum()
    assert d1 < d0
