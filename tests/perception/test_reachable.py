"""The reachable-set model: its speed bound validated on recorded pedestrians, its
clearance against brute force, its occupancy against a direct count."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from uascollab.errors import PerceptionError
from uascollab.humans import load_eth_ucy, resample_track
from uascollab.perception.reachable import (
    WALKING_SPEED_MAX_M_S,
    ReachablePredictor,
    ReachParams,
    default_floor,
)
from uascollab.workplace import ACTION_DELTAS, Grid


def pedestrian_dir() -> Path | None:
    """``$UASCOLLAB_PEDESTRIANS``, else the first ``shared/data/pedestrians`` above here."""
    env = os.environ.get("UASCOLLAB_PEDESTRIANS")
    if env and Path(env).is_dir():
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        cand = parent / "shared" / "data" / "pedestrians"
        if cand.is_dir():
            return cand
    return None


DATA = pedestrian_dir()
needs_data = pytest.mark.skipif(DATA is None, reason="shared pedestrian recordings not found")
SCENES = ("crowds_zara01.txt", "biwi_hotel.txt")


@needs_data
@pytest.mark.parametrize("dt", [0.4, 1.0, 5.0])
def test_speed_cap_bounds_every_recorded_displacement(dt: float) -> None:
    assert DATA is not None
    for scene in SCENES:
        rec = load_eth_ucy(DATA / scene)
        steps = []
        for pid in rec:
            _, xy = resample_track(rec[pid], dt)
            if len(xy) >= 2:
                steps.append(np.hypot(*np.diff(xy, axis=0).T))
        d = np.concatenate(steps)
        assert len(d) > 300
        assert d.max() <= WALKING_SPEED_MAX_M_S * dt
        # The cap is not vacuous: the fastest recorded people come within 25 % of it.
        assert d.max() >= 0.75 * WALKING_SPEED_MAX_M_S * dt


@needs_data
def _next_step_misses(scene: str, v_floor: float, gain: float = 1.2) -> tuple[int, int]:
    """(misses, steps): recorded 1-s steps longer than the speed bound at that time, with
    0.1 m for the 5-cm cells' quantisation."""
    assert DATA is not None
    dt = 1.0
    grid = Grid(800, 800, cell_size=0.05)  # 5-cm cells over 40 m: near-exact observation
    rec = load_eth_ucy(DATA / scene)
    n = misses = 0
    for pid in rec:
        _, xy = resample_track(rec[pid], dt)
        if len(xy) < 3:
            continue
        xy = xy - xy.min(axis=0) + 0.5
        assert (xy < 39.0).all()
        pred = ReachablePredictor(grid, 1, ReachParams(dt=dt, v_floor=v_floor, gain=gain))
        for k in range(len(xy) - 1):
            pred.observe(grid.to_cell(xy[k : k + 1]))
            if k == 0:
                continue
            bound = float(pred.speed_bound()[0]) * dt
            step = float(np.hypot(*(xy[k + 1] - xy[k])))
            n += 1
            misses += step > bound + 0.1
    assert n > 100
    return misses, n


@pytest.mark.parametrize("scene", SCENES)
def test_adaptive_bound_contains_the_next_recorded_step(scene: str) -> None:
    """Once a pedestrian's speed has been seen, 1.2 x the largest speed of the last 5
    steps bounds the next 1-s displacement in about 98.6 % of the steps (measured:
    hotel 98.6 %, zara01 98.7 %); the rest, a pedestrian speeding up, is what v_max is
    for, which bounds every step. The test used v_floor = v_max = 2.5 m/s, so the bound
    was the cap at every step and the 1.2 x rule was never exercised (an audit)."""
    misses, n = _next_step_misses(scene, v_floor=0.01)  # the gain rule alone
    assert 0.005 <= misses / n <= 0.02, (scene, misses, n)
    slower, _ = _next_step_misses(scene, v_floor=0.01, gain=1.0)
    assert slower > misses  # the 20 % margin does work
    capped, _ = _next_step_misses(scene, v_floor=2.5)  # v_floor = v_max: the cap
    assert capped == 0


def _brute_clearance(pred: ReachablePredictor, uas: np.ndarray, t0: float = 0.0) -> np.ndarray:
    g = pred.grid
    a = g.to_metres(uas)
    s = np.linspace(0.0, 1.0, 5001)
    out = []
    for delta in ACTION_DELTAS:
        b = g.to_metres(uas + delta) - a
        pos = a + s[:, None] * b
        d = np.sqrt(((pos[:, None, :] - pred.position[None]) ** 2).sum(-1))
        out.append((d - (t0 + s)[:, None] * pred.speed_bound()[None] * pred.params.dt).min())
    return np.array(out)


def test_move_clearance_is_exact() -> None:
    grid = Grid(20, 20)
    rng = np.random.default_rng(1)
    for _ in range(25):
        pred = ReachablePredictor(grid, 3, ReachParams(dt=1.0, v_floor=rng.uniform(0.1, 2.4)))
        pred.observe(rng.integers(0, 20, (3, 2)))
        uas = rng.integers(1, 19, 2)
        got = pred.move_clearance(uas)
        brute = _brute_clearance(pred, uas)
        assert (got <= brute + 1e-9).all()  # a minimum is below every sample
        np.testing.assert_allclose(got, brute, atol=5e-4)  # and within the sampling error


def test_illegal_moves_have_no_clearance_and_no_humans_infinite() -> None:
    obst = np.zeros((5, 5), bool)
    obst[3, 2] = True
    grid = Grid(5, 5, obstacles=obst)
    pred = ReachablePredictor(grid, 0, ReachParams(dt=1.0, v_floor=1.0))
    c = pred.move_clearance(np.array([2, 2]))
    assert c[0] == -np.inf  # E into the obstacle
    assert np.isinf(c[8]) and c[8] > 0  # O, nobody around


def test_speed_bound_adapts_and_forgets() -> None:
    grid = Grid(30, 5)
    p = ReachParams(dt=1.0, v_floor=1.0, gain=1.2, window=3)
    pred = ReachablePredictor(grid, 1, p)
    xs = [0, 2, 4, 4, 4, 4, 4]
    bounds = []
    for x in xs:
        pred.observe(np.array([[x, 2]]))
        bounds.append(float(pred.speed_bound()[0]))
    # 2 m/s seen twice, then still: 1.2 * 2 for the window, then the floor again.
    assert bounds == pytest.approx([1.0, 2.4, 2.4, 2.4, 2.4, 1.0, 1.0])
    pred.observe(np.array([[4, 2]]), walking=np.array([False]))
    assert pred.speed_bound()[0] == 0.0  # idle and still: no floor
    pred.observe(np.array([[29, 2]]), walking=np.array([False]))
    assert pred.speed_bound()[0] == pytest.approx(WALKING_SPEED_MAX_M_S)  # capped


def test_occupancy_counts_cells_within_the_radius() -> None:
    grid = Grid(25, 25)
    pred = ReachablePredictor(grid, 2, ReachParams(dt=2.0, v_floor=1.0, horizon=3))
    pred.observe(np.array([[5, 5], [18, 12]]))
    occ = pred.occupancy(5, clearance_m=0.8)
    centres = grid.to_metres(np.stack(np.meshgrid(np.arange(25), np.arange(25),
                                                  indexing="ij"), axis=-1))
    for j in range(5):
        expected = np.zeros((25, 25))
        if j < 3:
            for h in range(2):
                d = np.hypot(*(centres - pred.position[h]).transpose(2, 0, 1))
                expected = np.maximum(expected, d <= 1.0 * j * 2.0 + 0.8)
        np.testing.assert_array_equal(occ[j], expected)
    assert occ[2].sum() > occ[1].sum() > occ[0].sum() == 2


def test_viable_needs_a_clear_second_move() -> None:
    grid = Grid(12, 3)
    pred = ReachablePredictor(grid, 1, ReachParams(dt=1.0, v_floor=2.0))
    pred.observe(np.array([[0, 1]]))  # a human at the west end of a corridor, 2 m/s
    uas = np.array([4, 1])
    clear = pred.move_clearance(uas)
    v = pred.viable(uas, required_m=0.8)
    # Both moves are clear for one step; only fleeing east keeps a clear next move.
    assert clear[0] >= 0.8 and clear[4] >= 0.8
    assert v[0] and not v[4]
    pred2 = ReachablePredictor(grid, 2, ReachParams(dt=1.0, v_floor=1.0))
    pred2.observe(np.array([[1, 1], [5, 1]]))  # boxed in from both sides
    assert not pred2.viable(np.array([3, 1]), required_m=0.8).any()


def test_parameters_are_checked() -> None:
    with pytest.raises(PerceptionError):
        ReachParams(dt=1.0, v_floor=3.0, v_max=2.5)
    with pytest.raises(PerceptionError):
        ReachParams(dt=1.0, v_floor=1.0, gain=0.5)
    assert default_floor(1.0, 5.0, 1) == pytest.approx(0.6)  # 3 cells per 5-s step
