"""Intention models: Eq. 17 (paper and nearest-point variants) and Boltzmann inference."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception import (
    MODEL_NAMES,
    BoltzmannIntention,
    IntentionModel,
    NearestPointIntention,
    PaperIntention,
    make_intention_model,
    normalise_log,
)
from uascollab.workplace import Grid, astar

GRID = Grid(21, 21)
ORIGIN = np.array([10, 0])
MIRROR_GOALS = np.array([[0, 10], [20, 10]])  # mirror images about x = 10


def _obstacle_grid() -> Grid:
    obs = np.zeros((12, 10), dtype=bool)
    obs[5, 0:7] = True
    obs[8, 3:10] = True
    return Grid(12, 10, obstacles=obs)


# ----------------------------------------------------------------- closed-form cases


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_walker_on_one_path_gets_highest_probability(name: str) -> None:
    goals = np.array([[0, 10], [20, 10], [10, 20]])
    model = make_intention_model(name, GRID)
    for true in range(3):
        path = astar(GRID, (10, 0), tuple(goals[true]))
        obs = path[:8].astype(float)  # one cell per step, exactly on the path
        p = model.goal_probabilities(obs, ORIGIN, goals)
        assert int(np.argmax(p)) == true
        assert p[true] > 0.5


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_mirror_symmetric_candidates_are_equal(name: str) -> None:
    model = make_intention_model(name, GRID)
    obs = np.stack([np.full(6, 10.0), np.arange(6.0)], axis=1)  # walks up the mirror axis
    p = model.goal_probabilities(obs, ORIGIN, MIRROR_GOALS)
    np.testing.assert_allclose(p, [0.5, 0.5], atol=1e-12)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_single_candidate_and_no_observation(name: str) -> None:
    model = make_intention_model(name, GRID)
    obs = np.array([[3.0, 4.0], [50.0, -7.0]])
    assert model.goal_probabilities(obs, ORIGIN, np.array([[0, 10]])).tolist() == [1.0]
    p = model.goal_probabilities(np.zeros((0, 2)), ORIGIN, np.array([[0, 10], [5, 5], [9, 9]]))
    np.testing.assert_allclose(p, np.full(3, 1 / 3))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_nan_observation_raises(name: str) -> None:
    model = make_intention_model(name, GRID)
    with pytest.raises(ObservationError, match=r"observed\[1\]"):
        model.goal_probabilities(np.array([[1.0, 1.0], [np.nan, 2.0]]), ORIGIN, MIRROR_GOALS)


@pytest.mark.parametrize("name", MODEL_NAMES)
@pytest.mark.parametrize("value", [np.inf, -np.inf])
def test_infinite_observation_raises(name: str, value: float) -> None:
    """An infinite position was clipped to the grid and scored (boltzmann: 0.30 / 0.70)."""
    model = make_intention_model(name, GRID)
    obs = np.array([[1.0, 1.0], [value, 2.0]])
    with pytest.raises(ObservationError, match=r"observed\[1\] is not finite"):
        model.goal_probabilities(obs, ORIGIN, MIRROR_GOALS)


def test_factory_rejects_unknown_names_and_parameters() -> None:
    with pytest.raises(PerceptionError, match="unknown intention model 'foo'"):
        make_intention_model("foo", GRID)
    with pytest.raises(PerceptionError, match="bogus"):
        make_intention_model("paper", GRID, bogus=3)
    with pytest.raises(PerceptionError, match="window"):
        PaperIntention(GRID, window=0)
    assert isinstance(make_intention_model("nearest", GRID, window=3), IntentionModel)


# --------------------------------------------------- Eq. 17 transcribed loop by loop


def _eq17_loop(grid, obs, origin, goals, window, nearest=False):
    """Direct transcription of Eqs. 16-17 with Python loops and math.exp."""
    paths = [astar(grid, tuple(origin), tuple(g)).tolist() for g in goals]
    t_obs = len(obs)
    num = []
    for path in paths:
        s = 0.0
        for tau in range(max(0, t_obs - window), t_obs):
            x, y = obs[tau]
            if nearest:
                best = math.inf
                for i in range(len(path)):
                    a = path[i]
                    b = path[min(i + 1, len(path) - 1)]
                    ex, ey = b[0] - a[0], b[1] - a[1]
                    den = ex * ex + ey * ey
                    t = 0.0 if den == 0 else ((x - a[0]) * ex + (y - a[1]) * ey) / den
                    t = min(1.0, max(0.0, t))
                    best = min(best, math.dist((x, y), (a[0] + t * ex, a[1] + t * ey)))
                d = best
            else:
                desired = path[min(tau, len(path) - 1)]
                d = math.dist((x, y), desired)
            s += math.exp(-d)
        num.append(s)
    total = sum(num)
    return [v / total for v in num]


@settings(max_examples=25, deadline=None)
@given(
    data=st.data(),
    t_obs=st.integers(1, 14),
    window=st.integers(1, 8),
    nearest=st.booleans(),
)
def test_eq17_matches_loop_transcription(data, t_obs, window, nearest) -> None:
    grid = _obstacle_grid()
    free = np.argwhere(grid.free)
    idx = data.draw(st.lists(st.integers(0, len(free) - 1), min_size=3, max_size=4, unique=True))
    origin, goals = free[idx[0]], free[idx[1:]]
    coords = st.floats(-3.0, 14.0, allow_nan=False)
    obs = np.array(data.draw(st.lists(st.tuples(coords, coords), min_size=t_obs,
                                      max_size=t_obs)))
    cls = NearestPointIntention if nearest else PaperIntention
    got = cls(grid, window=window).goal_probabilities(obs, origin, goals)
    want = _eq17_loop(grid, obs.tolist(), origin.tolist(), goals.tolist(), window, nearest)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_fewer_samples_than_window_uses_those_available() -> None:
    goals = np.array([[0, 10], [20, 10], [10, 20]])
    obs = np.array([[10.0, 0.0], [9.0, 1.4]])
    got = PaperIntention(GRID, window=10).goal_probabilities(obs, ORIGIN, goals)
    want = _eq17_loop(GRID, obs.tolist(), ORIGIN.tolist(), goals.tolist(), window=2)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_far_away_walker_does_not_underflow() -> None:
    # exp(-2000) is 0 in floating point: the literal Eq. 17 would be 0/0.
    assert math.exp(-2000.0) == 0.0
    obs = np.array([[2000.0, 0.0], [2001.0, 3.0]])
    paths = [astar(GRID, (10, 0), tuple(g)) for g in MIRROR_GOALS]
    for cls, nearest in ((PaperIntention, False), (NearestPointIntention, True)):
        p = cls(GRID).goal_probabilities(obs, ORIGIN, MIRROR_GOALS)
        # Closed form with the exponent shifted by hand by the first distance.
        # Far to the east, the nearest point of the western path is its start (the
        # origin) and of the eastern path its end.
        d = np.array([[math.dist(o, paths[0][0]), math.dist(o, paths[1][-1])] if nearest
                      else [math.dist(o, pa[min(t, len(pa) - 1)]) for pa in paths]
                      for t, o in enumerate(obs)])  # (T, 2)
        s = np.exp(-(d - d.min())).sum(axis=0)
        np.testing.assert_allclose(p, s / s.sum(), rtol=1e-9)
        assert p[1] > p[0]


def test_nearest_point_tolerates_slow_walkers() -> None:
    # A walker on the straight path north at a third of a cell per step: the paper's
    # time-indexed point runs ahead of it; the nearest point does not.
    goals = np.array([[10, 20], [20, 10]])
    obs = np.stack([np.full(15, 10.0), np.arange(15) / 3.0], axis=1)
    near = NearestPointIntention(GRID, window=15).goal_probabilities(obs, ORIGIN, goals)
    paper = PaperIntention(GRID, window=15).goal_probabilities(obs, ORIGIN, goals)
    assert near[0] > 0.75
    assert near[0] > paper[0] + 0.1


# ------------------------------------------------------------------------ invariants


@settings(max_examples=40, deadline=None)
@given(
    data=st.data(),
    name=st.sampled_from(MODEL_NAMES),
    t_obs=st.integers(0, 12),
    n_g=st.integers(1, 4),
)
def test_probabilities_sum_to_one_for_any_positions(data, name, t_obs, n_g) -> None:
    grid = _obstacle_grid()
    free = np.argwhere(grid.free)
    idx = data.draw(st.lists(st.integers(0, len(free) - 1), min_size=n_g + 1,
                             max_size=n_g + 1, unique=True))
    coord = st.floats(allow_nan=False, allow_infinity=False)
    obs = np.array(data.draw(st.lists(st.tuples(coord, coord), min_size=t_obs,
                                      max_size=t_obs)), dtype=float).reshape(-1, 2)
    beta = {"boltzmann": {"beta": data.draw(st.sampled_from([None, 0.0, 1.0, 50.0]))}}
    model = make_intention_model(name, grid, **beta.get(name, {}))
    p = model.goal_probabilities(obs, free[idx[0]], free[idx[1:]])
    assert p.shape == (n_g,)
    assert np.isfinite(p).all()
    assert (p >= 0).all()
    assert abs(p.sum() - 1.0) < 1e-9


def test_normalise_log_edge_cases() -> None:
    np.testing.assert_allclose(normalise_log([-np.inf, -np.inf]), [0.5, 0.5])
    np.testing.assert_allclose(normalise_log([-1e308, 0.0]), [0.0, 1.0])
    np.testing.assert_allclose(normalise_log([np.log(1.0), np.log(3.0)]), [0.25, 0.75])


# ------------------------------------------------------------------------- Boltzmann


def _dijkstra(grid: Grid, goal):
    """Independent Dijkstra with a heap, same move rules as the conventions."""
    dist = {tuple(goal): 0.0}
    heap = [(0.0, tuple(goal))]
    done = set()
    while heap:
        d, c = heapq.heappop(heap)
        if c in done:
            continue
        done.add(c)
        for nb in grid.free_neighbours(c):
            nd = d + math.dist(c, nb)
            if nd < dist.get(nb, math.inf):
                dist[nb] = nd
                heapq.heappush(heap, (nd, nb))
    return dist


def test_boltzmann_fixed_beta_matches_independent_dijkstra() -> None:
    grid = _obstacle_grid()
    goals = np.array([[11, 0], [0, 9], [11, 9]])
    origin = np.array([0, 0])
    obs = np.array([[0, 0], [1, 1], [2, 2], [3, 3], [4, 4], [4, 5], [4, 6], [4, 7]], float)
    beta = 0.7
    fields = [_dijkstra(grid, g) for g in goals]
    for f, g in zip(fields, goals, strict=True):
        np.testing.assert_allclose(
            BoltzmannIntention(grid).fields.raw(grid, g)[tuple(obs[-1].astype(int))],
            f[tuple(obs[-1].astype(int))],
        )
    w = [math.exp(-beta * (f[(4, 7)] - f[(0, 0)])) for f in fields]
    want = np.array(w) / sum(w)
    got = BoltzmannIntention(grid, beta=beta).goal_probabilities(obs, origin, goals)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_boltzmann_unreachable_cells_get_a_finite_penalty() -> None:
    obs = np.zeros((5, 5), dtype=bool)
    obs[2, :] = True  # a wall splitting the grid
    grid = Grid(5, 5, obstacles=obs)
    m = BoltzmannIntention(grid)
    raw = m.fields.raw(grid, (0, 0))
    filled = m.fields.filled(grid, (0, 0))
    assert np.isinf(raw[4, 4]) and np.isfinite(filled).all()
    assert filled[4, 4] > raw[np.isfinite(raw)].max()


def test_boltzmann_beta_confidence_tracks_rationality() -> None:
    goals = np.array([[20, 20], [0, 20]])
    straight = astar(GRID, (10, 0), (20, 20)).astype(float)
    rng = np.random.default_rng(3)
    wander = np.cumsum(rng.choice([-1.0, 0.0, 1.0], size=(len(straight), 2)), axis=0)
    wander = np.clip(wander + np.array([10.0, 0.0]), 0, 20)
    m = BoltzmannIntention(GRID, beta=None)
    betas, b_straight = m.beta_belief(straight, ORIGIN, goals)
    _, b_wander = m.beta_belief(wander, ORIGIN, goals)
    np.testing.assert_allclose([b_straight.sum(), b_wander.sum()], 1.0)
    assert betas @ b_straight > 5 * (betas @ b_wander)
    p = m.goal_probabilities(straight, ORIGIN, goals)
    assert p[0] > 0.99


def test_boltzmann_metric_is_chosen_by_the_map() -> None:
    # Obstacle-free grid: "auto" is Euclidean, P ∝ exp(-β (|x_T - g| - |x_0 - g|)) by hand.
    grid = Grid(15, 15)
    goals = np.array([[14, 0], [0, 14], [14, 14]])
    obs = np.array([[2.0, 1.0], [3.5, 2.0], [5.0, 3.2]])
    beta = 0.8
    w = [math.exp(-beta * (math.dist(obs[-1], g) - math.dist(obs[0], g))) for g in goals]
    auto = BoltzmannIntention(grid, beta=beta)
    assert auto.metric == "euclidean"
    np.testing.assert_allclose(auto.goal_probabilities(obs, ORIGIN, goals),
                               np.array(w) / sum(w), rtol=1e-12)  # fmt: skip
    # Forced geodesic on the same grid: the 8-connected (octile) distance at cell centres.
    cells = obs[[0, -1]].round().astype(int)

    def octile(a: np.ndarray, b: np.ndarray) -> float:
        dx, dy = sorted(abs(int(v)) for v in a - b)
        return dy - dx + math.sqrt(2) * dx

    geo = BoltzmannIntention(grid, beta=beta, metric="geodesic")
    w_geo = [math.exp(-beta * (octile(cells[1], g) - octile(cells[0], g))) for g in goals]
    on_cells = cells.astype(float)
    np.testing.assert_allclose(geo.goal_probabilities(on_cells, ORIGIN, goals),
                               np.array(w_geo) / sum(w_geo), rtol=1e-12)  # fmt: skip
    # With walls "auto" is the geodesic one, as before (the Dijkstra test above).
    assert BoltzmannIntention(_obstacle_grid()).metric == "geodesic"
    with pytest.raises(PerceptionError, match="metric must be"):
        BoltzmannIntention(grid, metric="manhattan")  # type: ignore[arg-type]


def test_boltzmann_euclidean_tells_apart_what_the_octile_distance_cannot() -> None:
    # A diagonal walk from (0, 0): every diagonal step shortens the octile distance to
    # (14, 14) and to (14, 7) by the same √2, so the fixed-β geodesic posterior is
    # exactly uniform; the Euclidean one favours (14, 14). The online-β model (per-move
    # likelihood over the neighbour cells' V_g) uses the same fields and agrees.
    grid = Grid(15, 15)
    goals = np.array([[14, 14], [14, 7]])
    walk = np.array([[i, i] for i in range(6)], dtype=float)
    geo = BoltzmannIntention(grid, beta=1.0, metric="geodesic")
    np.testing.assert_allclose(geo.goal_probabilities(walk, ORIGIN, goals), [0.5, 0.5])
    d = [math.dist(walk[-1], g) - math.dist(walk[0], g) for g in goals]
    want = np.exp(-np.array(d)) / np.exp(-np.array(d)).sum()
    euc = BoltzmannIntention(grid, beta=1.0).goal_probabilities(walk, ORIGIN, goals)
    np.testing.assert_allclose(euc, want, rtol=1e-12)
    assert euc[0] > 0.6
    online = BoltzmannIntention(grid, beta=None).goal_probabilities(walk, ORIGIN, goals)
    online_geo = BoltzmannIntention(grid, beta=None, metric="geodesic").goal_probabilities(
        walk, ORIGIN, goals)
    np.testing.assert_allclose(online.sum(), 1.0)
    assert online[0] > online_geo[0] > 0.5
