"""Recorded humans in a scenario: placement, destination, messages and file paths.

An outside audit found a recorded walker's ``offset`` teleporting it (F4), a
``destination`` silently ignored (F5), 0-based cells in placement errors (F7) and a
recording's relative path read from the current folder while ``grid.map`` is read from
the scenario's (F8).
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from uascollab.errors import HumanMotionError, ScenarioError
from uascollab.humans import RecordedWalker, load_eth_ucy, resample_track
from uascollab.petri import PetriNet
from uascollab.scenario import apply_overrides, load_embedded, load_scenario
from uascollab.scenario.embedded import embedded_text
from uascollab.scenario.schema import ScenarioFormatWarning
from uascollab.sim.task_flow import HumanAgent, TaskFlow
from uascollab.workplace import Grid

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"
ZARA = DATA / "crowds_zara01.txt"
needs_zara = pytest.mark.skipif(not ZARA.exists(), reason=f"{ZARA} not found (../shared)")

#: Human h1 of the embedded ``paper`` scenario (start WS 1 at [10, 19]).
H1 = ("  - {name: h1, start: 1, destination: 6, departure_step: 0, dwell_steps: 40, "
      "motion: {model: paper, distraction: 0.2}}")
WS1 = (10, 19)  # 1-based, as the scenario writes it


def _recorded(pid: int, **extra: object) -> object:
    """The paper's scenario at dt = 1 s with h1 replaying ``pid`` of zara01."""
    motion = {"model": "recorded", "file": str(ZARA), "pedestrian": pid, **extra}
    return apply_overrides(load_embedded("paper"), {
        "clock.dt": 1.0, "humans.0.destination": None, "humans.0.motion": motion})


def _placed_1based(pid: int, dt: float, start: tuple[int, int]) -> np.ndarray:
    """Independent placement with 1-m cells: the 1-based cell is the rounded position in
    metres (cell i, 1-based, is centred at i m), the first sample on ``start``."""
    _, xy = resample_track(load_eth_ucy(ZARA)[pid], dt)
    return np.rint(xy - xy[0] + np.asarray(start, float)).astype(int)


# F4 ---------------------------------------------------------------------------------


@needs_zara
def test_an_offset_that_moves_the_first_position_off_the_workstation_is_refused() -> None:
    with pytest.raises(ScenarioError) as info:
        _recorded(18, offset=[-6.0, 14.0])
    msg = str(info.value)
    assert "humans[0].motion.offset" in msg
    assert f"{np.hypot(6.0, 14.0):.4g} m" == "15.23 m" and "15.23 m" in msg
    assert f"[{WS1[0] - 6}, {WS1[1] + 14}]" in msg  # where it would jump to: [4, 33]
    assert "start workstation 1 [10, 19]" in msg


@needs_zara
def test_an_offset_within_the_start_cell_is_kept_and_walked_from_there() -> None:
    from uascollab.sim import simulate

    s = _recorded(18, offset=[0.3, -0.4])
    res = simulate(s, track=False)  # type: ignore[arg-type]
    hc = res.human_cells[:, 0] + 1  # 1-based
    assert tuple(hc[0]) == WS1
    # No step longer than the recording's own: 1.2 m/s at dt = 1 s, 1-m cells.
    steps = np.hypot(*np.diff(hc, axis=0).T)
    assert steps.max() <= 2.0 + 1e-9


def test_the_task_flow_starts_a_replay_from_where_the_person_stands() -> None:
    """The task flow handed the walker its own origin, so the no-teleport check of
    ``start_leg`` could never fire."""
    grid = Grid(n_x=10, n_y=10)
    net = PetriNet(["a", "b"], ["t"], [("a", "t", 1), ("t", "b", 1)], [], {"a": 1}, {})
    cells = {"a": (1, 1), "b": (5, 1)}
    walker = RecordedWalker([[4, 1], [5, 1]], grid=grid)  # placed 3 cells from "a"
    agent = HumanAgent(0, "h", "a", np.array([1, 1]), walker, 0, 0, None)
    flow = TaskFlow(net, cells, [agent], np.random.default_rng(0))
    with pytest.raises(HumanMotionError, match=r"origin \(1, 1\) does not match"):
        flow.begin_step(0)


# F5 ---------------------------------------------------------------------------------


@needs_zara
def test_a_destination_other_than_where_the_recording_ends_is_refused() -> None:
    end = _placed_1based(18, 1.0, WS1)[-1]
    r_h = {"6": (10, 3), "11": (2, 7), "16": (17, 21)}  # R_H(1) of the paper, 1-based
    dist = {w: np.hypot(*(np.array(c) - end)) for w, c in r_h.items()}
    near = min(dist, key=lambda w: dist[w])
    assert near == "6"
    with pytest.raises(ScenarioError) as info:
        apply_overrides(_recorded(18), {"humans.0.destination": 16})  # type: ignore[arg-type]
    msg = str(info.value)
    assert "humans[0].destination" in msg
    assert f"ends in cell [{end[0]}, {end[1]}]" in msg
    assert "6 [10, 3], not 16 [17, 21]" in msg
    s = apply_overrides(_recorded(18), {"humans.0.destination": 6})  # type: ignore[arg-type]
    assert s.humans[0].destination == "6"


# F7 ---------------------------------------------------------------------------------


@needs_zara
def test_a_track_off_the_grid_is_named_by_its_1based_cell() -> None:
    placed = _placed_1based(90, 5.0, WS1)
    off = ~((placed >= 1) & (placed <= 50)).all(axis=1)
    j = int(np.flatnonzero(off)[0])
    with pytest.raises(ScenarioError) as info:
        apply_overrides(load_embedded("paper"), {"humans.0.destination": None,
                                                 "humans.0.motion": {
            "model": "recorded", "file": str(ZARA), "pedestrian": 90}})
    msg = str(info.value)
    assert f"is {j} step(s) of 5 s later in cell [{placed[j, 0]}, {placed[j, 1]}], off the " \
           "50x50 grid" in msg
    assert "humans[0].motion:" in msg


@needs_zara
def test_a_track_through_an_obstacle_says_so_with_its_1based_cell() -> None:
    placed = _placed_1based(18, 1.0, WS1)
    j = 3
    x, y = (int(v) for v in placed[j])
    assert (x, y) != WS1 and all(tuple(c) != (x, y) for c in placed[:j])
    with pytest.raises(ScenarioError) as info:
        apply_overrides(_recorded(18), {"obstacles.rectangles": [  # type: ignore[arg-type]
            {"x_min": x, "y_min": y, "x_max": x, "y_max": y}]})
    assert f"is {j} step(s) of 1 s later in cell [{x}, {y}], on an obstacle" in str(info.value)


def test_the_walker_names_the_problem_and_the_scenario_cell() -> None:
    obstacles = np.zeros((24, 24), dtype=bool)
    obstacles[11, 11] = True
    grid = Grid(n_x=24, n_y=24, obstacles=obstacles)
    with pytest.raises(HumanMotionError, match=r"\[12, 12\] in a scenario file\) at step 0 "
                                               r"is on an obstacle"):
        RecordedWalker([[11, 11]], grid=grid)
    with pytest.raises(HumanMotionError, match=r"\[25, 1\] in a scenario file\) at step 1 "
                                               r"is off the 24x24 grid"):
        RecordedWalker([[23, 0], [24, 0]], grid=grid)


# F8 ---------------------------------------------------------------------------------


def _write_recording(path: Path) -> None:
    """Pedestrian 1 walking +x at 0.225 m/s for 10 s (25 frames/s, every 10 frames)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{10 * j}\t1\t{0.09 * j:.2f}\t0.0\n" for j in range(26)))


def _scenario_with(tmp_path: Path, file: str) -> Path:
    text = embedded_text("paper")
    assert text.count(H1) == 1
    scen = tmp_path / "site" / "s.yaml"
    scen.parent.mkdir(parents=True, exist_ok=True)
    scen.write_text(text.replace(H1, "  - {name: h1, start: 1, departure_step: 0, motion: "
                                     f"{{model: recorded, file: {file}, pedestrian: 1}}}}"))
    return scen


def test_a_relative_recording_is_read_beside_the_scenario(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uascollab.sim import simulate

    _write_recording(tmp_path / "site" / "peds" / "walk.txt")
    scen = _scenario_with(tmp_path, "peds/walk.txt")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioFormatWarning)
        s = load_scenario(scen)
    assert s.humans[0].motion.file == str((tmp_path / "site" / "peds" / "walk.txt").resolve())  # type: ignore[union-attr]
    monkeypatch.chdir(tmp_path)  # the run reads the same file from anywhere
    res = simulate(s, track=False)
    # 0.225 m/s at dt = 5 s: 1.125 m a step from WS 1 (0-based (9, 18)), to the nearest cell.
    expected = [(9, 18), (10, 18), (11, 18)]
    assert [tuple(c) for c in res.human_cells[0:3, 0]] == expected


def test_a_missing_recording_names_both_folders(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scen = _scenario_with(tmp_path, "peds/none.txt")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(scen)
    msg = str(info.value)
    assert "s.yaml:" in msg and "humans[0].motion.file: no such file: 'peds/none.txt'" in msg
    assert f"relative to the scenario file's folder {(tmp_path / 'site').resolve()}" in msg
    assert f"current folder, {tmp_path}" in msg


def test_an_old_scenario_naming_a_recording_from_the_current_folder_still_loads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _write_recording(tmp_path / "peds" / "walk.txt")
    scen = _scenario_with(tmp_path, "peds/walk.txt")  # not beside site/s.yaml
    monkeypatch.chdir(tmp_path)
    with pytest.warns(ScenarioFormatWarning, match=r"not beside the scenario .* but in the "
                                                   r"current folder"):
        s = load_scenario(scen)
    assert s.humans[0].motion.file == str((tmp_path / "peds" / "walk.txt").resolve())  # type: ignore[union-attr]


@needs_zara
def test_paper_recorded_loads_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    local = tmp_path / "data"
    local.mkdir()
    shutil.copy(ZARA, local / "crowds_zara01.txt")
    monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(local))
    monkeypatch.chdir(tmp_path / "data")
    s = load_embedded("paper-recorded")
    assert s.humans[0].motion.file == "$UASCOLLAB_PEDESTRIANS/crowds_zara01.txt"  # type: ignore[union-attr]


def test_a_recording_name_the_system_refuses_is_an_error_at_its_field(tmp_path: Path) -> None:
    """A NUL in ``file`` escaped as an internal error (exit 3) when the file was looked
    for; a name too long for the filesystem gave no line."""
    scen = _scenario_with(tmp_path, '"a\\0b.txt"')
    with pytest.raises(ScenarioError, match=r"s\.yaml:\d+: humans\[0\]\.motion\.file: not "
                                            r"usable as a file name: embedded null byte"):
        load_scenario(scen)
    scen = _scenario_with(tmp_path, "a" * 300 + "/x.txt")
    with pytest.raises(ScenarioError, match=r"s\.yaml:\d+: humans\[0\]\.motion\.file: not "
                                            r"usable as a file name: File name too long"):
        load_scenario(scen)


def test_a_recording_under_home_is_found_with_tilde(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``~`` was expanded in grid.map but not in a recording's file."""
    home = tmp_path / "home"
    _write_recording(home / "walk.txt")
    monkeypatch.setenv("HOME", str(home))
    from uascollab.humans.recordings import expand_recording_path

    s = load_scenario(_scenario_with(tmp_path, "~/walk.txt"))  # refused before: no such file
    file = s.humans[0].motion.file  # type: ignore[union-attr]
    assert file == "~/walk.txt"  # kept as written, as a $VARIABLE path is
    assert expand_recording_path(file) == home / "walk.txt"


@needs_zara
def test_a_recording_numbered_at_another_frame_rate_replays_at_its_fps(tmp_path: Path) -> None:
    """``fps`` is the file's frame rate: zara01 renumbered at step 2 of 5 frames/s
    replays exactly as the original at 25 frames/s; read at the default 25 it walks five
    times too fast; a rate that is not a positive number is refused at its field."""
    from uascollab.sim import simulate

    step2 = tmp_path / "zara_step2.txt"
    step2.write_text("".join(f"{int(float(f)) // 5}\t{p}\t{x}\t{y}\n" for f, p, x, y in
                             (line.split() for line in ZARA.read_text().splitlines()
                              if line.strip())))
    want = simulate(_recorded(18), track=False).human_cells  # type: ignore[arg-type]

    def replay(**extra: object) -> np.ndarray:
        motion = {"model": "recorded", "file": str(step2), "pedestrian": 18, **extra}
        s = apply_overrides(load_embedded("paper"), {
            "clock.dt": 1.0, "humans.0.destination": None, "humans.0.motion": motion})
        return simulate(s, track=False).human_cells  # type: ignore[arg-type]

    np.testing.assert_array_equal(replay(fps=5), want)
    fast = replay()
    assert np.hypot(*np.diff(fast[:, 0], axis=0).T).max() > 2.0  # > 2 m in 1 s: too fast
    for bad in (0, -5, "5", True, float("nan"), 1e7):
        with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.fps"):
            apply_overrides(load_embedded("paper"), {"humans.0.motion": {
                "model": "recorded", "file": str(step2), "pedestrian": 18, "fps": bad}})


@needs_zara
def test_the_default_frame_rate_is_left_out_of_the_document(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A scenario written before ``fps`` existed keeps its document and its digest: the
    ``paper-recorded`` digest is the one the code computed before (commit 2e79992, with
    the shared zara01); a rate that is not the default is written and read back."""
    from uascollab.scenario.loader import dump_yaml, scenario_to_document
    from uascollab.sim.loop import scenario_sha256

    monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(DATA))
    s = load_embedded("paper-recorded")
    assert all("fps" not in h["motion"] for h in scenario_to_document(s)["humans"])
    assert scenario_sha256(s) == (
        "d331d1bb91ebf26a577141d8eb689006e0e00d9fde0e19c9a66968601e4436cb")
    slow = apply_overrides(s, {"humans.0.motion.fps": 5})
    path = tmp_path / "slow.yaml"
    path.write_text(dump_yaml(slow))  # type: ignore[arg-type]
    back = load_scenario(path)
    assert back.humans[0].motion.fps == 5  # type: ignore[union-attr]
    assert scenario_sha256(back) != scenario_sha256(s)
