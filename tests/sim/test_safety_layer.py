"""The reachable-set safety layer in the closed loop and the embedded safety scenarios."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from extras import needs_social_force
from uascollab.errors import ScenarioError
from uascollab.perception.reachable import ReachParams
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate
from uascollab.sim.outcome import UNSAFE_STATUSES, run_status
from uascollab.sim.safety import ReachableShield
from uascollab.workplace import ACTION_DELTAS, Grid

DATA = next((p / "shared" / "data" / "pedestrians" for p in Path(__file__).resolve().parents
             if (p / "shared" / "data" / "pedestrians" / "crowds_zara01.txt").exists()), None)


def _open_targets(mask: np.ndarray, uas: np.ndarray) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in uas + d) for d in ACTION_DELTAS
            if not mask[tuple(uas + d)]]


def test_hovering_uas_backs_away_from_an_approaching_human() -> None:
    grid = Grid(15, 9)
    shield = ReachableShield(grid, 1, ReachParams(dt=1.0, v_floor=0.5), margin_m=0.5)
    shield.observe(np.array([[3, 4]]))
    shield.observe(np.array([[4, 4]]))  # walking east at 1 m/s, toward the UAS
    uas = np.array([6, 4])
    mask = shield.blocked(uas, np.zeros(grid.shape, bool), None)
    open_ = _open_targets(mask, uas)
    assert (6, 4) not in open_  # waiting in its path is not allowed
    here = np.hypot(*(uas - [4, 4]))
    assert open_ and all(np.hypot(c[0] - 4, c[1] - 4) > here for c in open_)
    # Independent check of each open move: its distance at the end of the step exceeds
    # the human's reach (1.2 x 1 m/s x 1 s) plus 1 m.
    assert all(np.hypot(c[0] - 4, c[1] - 4) - 1.2 >= 1.0 for c in open_)
    assert shield.flees == 0


def test_boxed_in_uas_takes_the_move_of_largest_clearance() -> None:
    grid = Grid(9, 3)
    shield = ReachableShield(grid, 2, ReachParams(dt=1.0, v_floor=2.0), margin_m=0.3)
    shield.observe(np.array([[2, 1], [6, 1]]))
    uas = np.array([4, 1])
    hard = np.zeros(grid.shape, bool)
    mask = shield.blocked(uas, hard, None)
    clear = shield.predictor.move_clearance(uas)
    assert clear.max() < 0.8 and shield.flees == 1
    open_ = _open_targets(mask, uas)
    best = {tuple(int(v) for v in uas + ACTION_DELTAS[i])
            for i in np.flatnonzero(clear >= clear.max() - 1e-12)}
    assert set(open_) == best
    hard[tuple(next(iter(best)))] = True  # Rule 5 closes it: never lifted
    mask = shield.blocked(uas, hard, None)
    assert next(iter(best)) not in _open_targets(mask, uas)


def test_social_force_humans_no_longer_collide_with_the_reachable_layer() -> None:
    needs_social_force()
    # The same case as tests/sim/test_outcome.py, where the paper's method collides.
    base = apply_overrides(load_embedded("paper"),
                           {"humans.*.motion": {"model": "social_force"}})
    safe = simulate(apply_overrides(base, {"safety.mode": "reachable"}), seed=1, track=False)
    assert safe.status == "reached_goal"
    sep = min(np.hypot(*(h - u)) for u, hs in zip(safe.uas_cells, safe.human_cells,
                                                  strict=True) for h in hs)
    assert sep >= 1.0 and safe.metrics["min_separation_m"] >= 0.5


def test_rule5_binds_in_paper_rule5() -> None:
    s = load_embedded("paper-rule5")
    off = simulate(apply_overrides(s, {"safety.rule5_supervisor": "off"}), seed=0,
                   track=False)
    assert off.metrics["rule5_violations"] >= 1 and off.status == "rule5_violation"
    for sup in ("current", "synthesized"):
        on = simulate(apply_overrides(s, {"safety.rule5_supervisor": sup}), seed=0,
                      track=False)
        assert on.metrics["rule5_violations"] == 0
        assert on.metrics["rule5_holds"] > 0  # the supervisor had to hold the UAS
        assert on.status == "reached_goal"
        # It entered the goal only after a human had left it: the first departure from
        # WS 22 (a leg with origin 22) starts before the UAS's arrival step.
        left = min(leg.k_start for leg in on.legs if leg.origin == "22")
        assert left < on.metrics["steps"]


def test_paper_recorded_needs_its_data(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("UASCOLLAB_PEDESTRIANS", raising=False)
    with pytest.raises(ScenarioError, match="UASCOLLAB_PEDESTRIANS"):
        load_embedded("paper-recorded")


@pytest.mark.skipif(DATA is None, reason="shared pedestrian recordings not found")
def test_paper_recorded_replays_pedestrians_safely(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(DATA))
    s = load_embedded("paper-recorded")
    res = simulate(s, seed=0, track=True)
    assert res.status == "reached_goal"
    assert res.metrics["min_separation_m"] >= 0.5
    moved = np.hypot(*np.diff(res.human_cells, axis=0).transpose(2, 0, 1))
    assert moved.max() >= 1.0  # the recorded people walk a cell or more per 1-s step


def _table_module():  # type: ignore[no-untyped-def]
    """docs/safety_table.py, whose status check the campaign uses."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "docs" / "safety_table.py"
    spec = importlib.util.spec_from_file_location("safety_table", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _consistent(m: dict[str, object]) -> str:
    return run_status(
        reached_goal=bool(m["reached_goal"]), min_separation_m=m["min_separation_m"],  # type: ignore[arg-type]
        shared_cell=m["min_separation_cells"] == 0.0,
        rule5_violations=int(m["rule5_violations"]),  # type: ignore[call-overload]
        obstacle_entries=int(m["obstacle_entries"]),  # type: ignore[call-overload]
        obstacle_ticks=int(m["obstacle_ticks"]),  # type: ignore[call-overload]
        deadlocked=bool(m["deadlock"]),
        tracking_ok=m["tracking_status"] in ("ok", "not_run"),
    )


def test_status_check_flags_a_status_that_disagrees_with_the_metrics() -> None:
    check = _table_module().inconsistency
    m = dict(simulate(load_embedded("paper"), seed=0, track=False).metrics)
    row = {**m, "run_index": 0, "error": None}
    assert check(row) is None
    assert m["status"] == "reached_goal"
    assert check({**row, "min_separation_m": 0.49}) is not None  # now a collision
    assert check({**row, "min_separation_cells": 0.0}) is not None
    assert check({**row, "rule5_violations": 1}) is not None
    assert check({**row, "obstacle_ticks": 3}) is not None
    assert check({**row, "min_separation_m": float("nan")}) is not None
    assert check({**row, "status": "timeout"}) is not None
    # a flight below the floor or off its path: tracking_failure, counted as a failure
    off = {**row, "tracking_status": "off_track"}
    assert check(off) is not None and check({**off, "status": "tracking_failure"}) is None
    assert check({**row, "tracking_status": "ground_contact",
                  "status": "tracking_failure"}) is None


def test_test_sized_campaign_is_safe_and_statuses_match_metrics() -> None:
    """A test-sized version of docs/safety.md's campaign (230 runs, tracking off: the
    separations are the exact segment-to-segment closest approaches)."""
    check = _table_module().inconsistency
    plan = [("paper", {"safety.mode": "reachable"}, 180), ("paper-rule5", {}, 40),
            ("paper-rule5", {"safety.rule5_supervisor": "off"}, 10)]
    counts: Counter[tuple[str, str]] = Counter()
    for name, over, n in plan:
        s = apply_overrides(load_embedded(name), over)
        for seed in range(n):
            m = simulate(s, seed=seed, track=False).metrics
            assert m["status"] == _consistent(m)
            assert check({**m, "run_index": seed, "error": None}) is None
            assert np.isfinite(m["min_separation_m"])
            counts[(name + str(over), m["status"])] += 1
    assert sum(counts.values()) == 230
    safe = [k for k in counts if "off" not in k[0]]
    assert not any(k[1] in UNSAFE_STATUSES for k in safe), counts
    # Every run with a supervisor reaches the goal; without one, Rule 5 is broken.
    assert sum(counts[k] for k in safe if k[1] == "reached_goal") == 220, counts
    off = "paper-rule5{'safety.rule5_supervisor': 'off'}"
    assert counts[(off, "rule5_violation")] == 10, counts
