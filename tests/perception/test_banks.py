"""Online banks (perception/banks.py) equal the batch models step by step."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception import HumanPerception, PerceptionParams, make_intention_model
from uascollab.perception.banks import bank_of
from uascollab.workplace import Grid

BANKED = (
    "heading",
    "ray-voronoi",
    "ray-voronoi-near",
    "ray-exit",
    "logit",
    "logit-time",
    "cv-heading",
    "extrapolation",
)


def _walks(rng: np.random.Generator, grid: Grid, n_h: int, steps: int) -> np.ndarray:
    """Noisy straight walks (steps, n_h, 2), some standing still for a while."""
    start = rng.uniform(3, min(grid.n_x, grid.n_y) - 4, size=(n_h, 2))
    vel = rng.normal(0, 0.7, size=(n_h, 2))
    t = np.arange(steps)[:, None, None]
    pos = start + t * vel + rng.normal(0, 0.3, size=(steps, n_h, 2))
    pos[3:6, 0] = pos[3, 0]  # human 0 stands still for three steps
    return np.clip(pos, 0, np.array([grid.n_x - 1, grid.n_y - 1]))


def _free_cells(grid: Grid, rng: np.random.Generator, n: int) -> np.ndarray:
    free = np.argwhere(~grid.obstacles)
    return free[rng.choice(len(free), size=n, replace=False)]


@pytest.mark.parametrize("name", BANKED)
@pytest.mark.parametrize("walls", [False, True])
def test_bank_equals_batch_model(name: str, walls: bool) -> None:
    rng = np.random.default_rng(3)
    obst = np.zeros((24, 20), dtype=bool)
    if walls:
        obst[10, 4:15] = True  # a wall: geodesic metric
    grid = Grid(24, 20, obstacles=obst)
    model = make_intention_model(name, grid)
    n_h, steps = 4, 12
    bank = bank_of(model, n_h, 2)
    assert bank is not None
    origins = _free_cells(grid, rng, n_h)
    cands = [_free_cells(grid, rng, 2 + (h % 2)) for h in range(n_h)]
    bank.grow(n_h, 3)  # human 1 and 3 have 3 candidates: grow before their legs
    departs = [0, 0, 2, 5]
    pos = _walks(rng, grid, n_h, steps)
    if walls:
        pos = np.where(grid.obstacles[np.rint(pos[..., 0]).astype(int),
                                      np.rint(pos[..., 1]).astype(int)][..., None],
                       pos + 1.0, pos)  # fmt: skip
    missing = {(7, 2)}  # human 2 is not seen at step 7
    hist: list[list[np.ndarray]] = [[] for _ in range(n_h)]
    for k in range(steps):
        for h in range(n_h):
            if k == departs[h]:
                bank.set_leg(h, cands[h], origins[h])
        mask = np.array([k >= departs[h] and (k, h) not in missing for h in range(n_h)])
        obs = pos[k].copy()
        obs[~mask] = np.nan  # rows outside the mask may be anything
        bank.update(obs, mask)
        got = bank.all_probabilities()
        for h in np.flatnonzero(mask):
            hist[h].append(pos[k, h])
        for h in range(n_h):
            if k < departs[h]:
                assert np.all(got[h] == 0.0)
                continue
            want = model.goal_probabilities(np.array(hist[h]), origins[h], cands[h])
            n_c = len(cands[h])
            np.testing.assert_allclose(got[h, :n_c], want, rtol=1e-9, atol=1e-12)
            assert np.all(got[h, n_c:] == 0.0)
            np.testing.assert_allclose(bank.probabilities(h), want, rtol=1e-9, atol=1e-12)


def test_bank_growth_keeps_state() -> None:
    grid = Grid(30, 30)
    model = make_intention_model("logit", grid)
    bank = bank_of(model, 1, 2)
    assert bank is not None
    track = np.array([[5.0, 5.0], [6.0, 5.5], [7.0, 6.0], [8.2, 6.4]])
    goals = np.array([[25, 8], [6, 25]])
    bank.set_leg(0, goals, (4, 4))
    for p in track[:2]:
        bank.update(p[None])
    bank.grow(3, 4)
    assert bank.shape == (3, 4)
    bank.set_leg(2, np.array([[1, 1], [20, 20], [28, 3], [3, 28]]), (10, 10))
    for p in track[2:]:
        bank.update(np.array([p, [0.0, 0.0], [11.0, 11.0]]), np.array([True, False, True]))
    np.testing.assert_allclose(
        bank.probabilities(0), model.goal_probabilities(track, (4, 4), goals), rtol=1e-12
    )
    with pytest.raises(PerceptionError, match="no leg"):
        bank.probabilities(1)


def test_bank_rejects_bad_input() -> None:
    grid = Grid(10, 10)
    bank = bank_of(make_intention_model("ray-voronoi", grid), 2, 2)
    assert bank is not None
    with pytest.raises(PerceptionError, match="needs the origin"):
        bank.set_leg(0, [[1, 1], [8, 8]])
    with pytest.raises(PerceptionError, match="1 <= n_c <= 2"):
        bank.set_leg(0, [[1, 1], [8, 8], [1, 8]], (5, 5))
    bank.set_leg(0, [[1, 1], [8, 8]], (5, 5))
    with pytest.raises(ObservationError, match="human 0 is not finite"):
        bank.update(np.array([[np.nan, 1.0], [0.0, 0.0]]))
    with pytest.raises(ObservationError, match="shape"):
        bank.update(np.zeros((3, 2)))


@pytest.mark.parametrize("name", BANKED)
def test_human_perception_uses_the_bank(name: str) -> None:
    """HumanPerception with a banked model gives the per-human batch posteriors."""
    rng = np.random.default_rng(5)
    grid = Grid(30, 30)
    perc = HumanPerception(grid, PerceptionParams(d=1, n_p=5, N_p=3), model=name)
    assert perc._bank is not None
    model = make_intention_model(name, grid)
    legs = [((3, 3), np.array([[25, 5], [5, 25]])),
            ((20, 20), np.array([[2, 2], [28, 28], [2, 28]]))]  # fmt: skip
    perc.set_leg(0, 0, *legs[0])
    perc.set_idle(1, (20, 20))
    pos = _walks(rng, grid, 2, 10)
    hist: list[list[np.ndarray]] = [[], []]
    for k in range(10):
        if k == 4:
            perc.set_leg(1, 4, *legs[1])  # a Petri change mid-run: more candidates
        perc.update(k, pos[k])
        hist[0].append(pos[k, 0])
        if k >= 4:
            hist[1].append(pos[k, 1])
        for h in (0, 1):
            if h == 1 and k < 4:
                assert perc.probabilities(1).size == 0
                continue
            want = model.goal_probabilities(np.array(hist[h]), *legs[h])
            np.testing.assert_allclose(perc.probabilities(h), want, rtol=1e-9, atol=1e-12)
