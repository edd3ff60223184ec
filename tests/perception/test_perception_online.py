"""HumanPerception: Eq. 15 visit counts, online Eq. 17, heat map of Eq. 22, errors."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import NoPathError, ObservationError, PerceptionError
from uascollab.perception import (
    BoltzmannIntention,
    HumanPerception,
    NearestPointIntention,
    PaperIntention,
    PerceptionParams,
    prior_histogram,
)
from uascollab.workplace import Grid, astar

GRID = Grid(24, 24)


def _walk(rng: np.random.Generator, path: np.ndarray, n: int, noise: float) -> np.ndarray:
    j = np.minimum(np.arange(n), len(path) - 1)
    return path[j] + rng.normal(0.0, noise, size=(n, 2))


def _setup(model="paper", **params):
    perc = HumanPerception(GRID, params=PerceptionParams(**params), model=model)
    perc.set_leg(0, 0, (12, 3), [(3, 12), (20, 12), (12, 20)])
    perc.set_leg(1, 2, (5, 5), [(18, 18), (5, 18)])
    perc.set_idle(2, (18, 4))
    return perc


def _positions(rng, n_steps):
    p0 = _walk(rng, astar(GRID, (12, 3), (20, 12)), n_steps, 0.6)
    p1 = np.vstack([[[5.0, 5.0]] * 2, _walk(rng, astar(GRID, (5, 5), (5, 18)), n_steps - 2, 0.6)])
    p2 = np.array([18.0, 4.0]) + rng.normal(0, 0.7, size=(n_steps, 2))
    return np.clip(np.stack([p0, p1, p2], axis=1), 0, 23)  # (n_steps, 3, 2)


# --------------------------------------------------------------- Eq. 17 online


@pytest.mark.parametrize("model", ["paper", "nearest", "boltzmann"])
def test_online_probabilities_match_offline_model(model: str) -> None:
    rng = np.random.default_rng(1)
    perc = _setup(model, N_p=4)
    offline = {
        "paper": PaperIntention(GRID, window=4),
        "nearest": NearestPointIntention(GRID, window=4),
        "boltzmann": BoltzmannIntention(GRID),
    }[model]
    pos = _positions(rng, 12)
    for k in range(12):
        perc.update(k, pos[k])
        want0 = offline.goal_probabilities(pos[: k + 1, 0], np.array([12, 3]),
                                           np.array([[3, 12], [20, 12], [12, 20]]))
        np.testing.assert_allclose(perc.probabilities(0), want0, rtol=1e-9, atol=1e-12)
        if k >= 2:
            want1 = offline.goal_probabilities(pos[2 : k + 1, 1], np.array([5, 5]),
                                               np.array([[18, 18], [5, 18]]))
            np.testing.assert_allclose(perc.probabilities(1), want1, rtol=1e-9, atol=1e-12)
    assert perc.probabilities(2).shape == (0,)
    assert int(np.argmax(perc.probabilities(0))) == 1  # walked towards (20, 12)
    assert int(np.argmax(perc.probabilities(1))) == 1  # walked towards (5, 18)


def test_single_candidate_and_new_leg() -> None:
    perc = HumanPerception(GRID)
    perc.set_leg(0, 0, (2, 2), [(2, 15)])
    perc.update(0, [[9.0, 9.0]])
    assert perc.probabilities(0).tolist() == [1.0]
    perc.set_leg(0, 1, (2, 15), [(15, 15), (2, 2)])  # a transition fired: new candidates
    np.testing.assert_allclose(perc.probabilities(0), [0.5, 0.5])
    perc.update(1, [[2.0, 15.0]])
    perc.update(2, [[3.0, 15.0]])
    assert perc.probabilities(0)[0] > 0.5


# ---------------------------------------------------------- Eq. 15 loop by loop


def _alpha_loop(records, d, n_p, outside, prior, w0):
    """Eq. 15 by hand: records[k] = list of (cell, desired, class, weight) of one human."""
    b = defaultdict(float)
    for step in records[-n_p:]:
        for cell, desired, cls, w in step:
            i = round(cell[0]) - desired[0]
            j = round(cell[1]) - desired[1]
            if abs(i) > d or abs(j) > d:
                if outside == "drop":
                    continue
                i, j = max(-d, min(d, i)), max(-d, min(d, j))
            b[(cls, i, j)] += w
    out = np.zeros((3, 2 * d + 1, 2 * d + 1))
    for cls in range(3):
        tot = sum(v for (c, _, _), v in b.items() if c == cls)
        for i in range(-d, d + 1):
            for j in range(-d, d + 1):
                pr = prior[i + d, j + d]
                if w0 + tot == 0:
                    out[cls, i + d, j + d] = pr
                else:
                    out[cls, i + d, j + d] = (w0 * pr + b[(cls, i, j)]) / (w0 + tot)
    return out


def _cls(v):
    return (v[0] != 0) + (v[1] != 0)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.integers(0, 2),
    n_p=st.integers(1, 9),
    outside=st.sampled_from(["clip", "drop"]),
    w0=st.sampled_from([0.0, 1.5]),
    prior=st.sampled_from(["gaussian", "uniform"]),
)
def test_alpha_matches_loop_transcription(seed, d, n_p, outside, w0, prior) -> None:
    rng = np.random.default_rng(seed)
    perc = HumanPerception(
        GRID,
        PerceptionParams(d=d, n_p=n_p, N_p=3, outside=outside, prior_weight=w0, prior=prior,
                         prior_sigma=0.8),
    )
    cands = [(3, 12), (20, 12)]
    perc.set_leg(0, 0, (12, 3), cands)
    paths = [astar(GRID, (12, 3), c).tolist() for c in cands]
    records = []
    for k in range(14):
        pos = np.clip(np.array(paths[1][min(k, len(paths[1]) - 1)]) +
                      rng.normal(0, 1.5, 2), 0, 23)
        perc.update(k, pos[None])
        pr = perc.probabilities(0)
        step = []
        for c, path in enumerate(paths):
            des = path[min(k, len(path) - 1)]
            nxt = path[min(k + 1, len(path) - 1)]
            step.append((pos.tolist(), des, _cls((nxt[0] - des[0], nxt[1] - des[1])), pr[c]))
        records.append(step)
    pri = prior_histogram(d, prior, 0.8)
    want = _alpha_loop(records, d, n_p, outside, pri, w0)
    np.testing.assert_allclose(perc.alpha(0), want, rtol=1e-9, atol=1e-12)


def test_alpha_before_any_visit_is_the_prior() -> None:
    perc = HumanPerception(GRID, PerceptionParams(d=1, prior="gaussian", prior_sigma=1.0))
    perc.set_idle(0, (5, 5))
    g = np.array([[math.exp(-(i * i + j * j) / 2) for j in (-1, 0, 1)] for i in (-1, 0, 1)])
    for cls in range(3):
        np.testing.assert_allclose(perc.alpha(0)[cls], g / g.sum())
    uni = HumanPerception(GRID, PerceptionParams(d=2, prior="uniform", prior_weight=0.0))
    uni.set_idle(0, (5, 5))
    np.testing.assert_allclose(uni.alpha(0), np.full((3, 5, 5), 1 / 25))


def test_visits_outside_the_mns_are_clipped_or_dropped() -> None:
    for outside, want_corner in (("clip", 1.0), ("drop", None)):
        perc = HumanPerception(GRID, PerceptionParams(d=1, outside=outside, prior_weight=0.0,
                                                      prior="uniform"))
        perc.set_idle(0, (10, 10))
        perc.update(0, [[16.0, 3.0]])  # offset (6, -7): outside the 3x3 MNS
        a = perc.alpha(0)[0]  # stay class
        if want_corner is None:
            np.testing.assert_allclose(a, np.full((3, 3), 1 / 9))  # nothing counted: prior
        else:
            assert a[2, 0] == want_corner  # clipped to offset (+1, -1)


# ------------------------------------------------------------------- heat map


def _heat_loop(perc, grid, k, n_tau, legs):
    """Eq. 22 (human part) by hand: legs[h] = (k_dep, [path, ...]) with paths as lists."""
    d = perc.params.d
    heat = np.zeros((n_tau, grid.n_x, grid.n_y))
    for h, (k_dep, paths) in legs.items():
        pr = perc.probabilities(h)
        if pr.size == 0:  # idle: one "candidate", the workstation itself
            pr = [1.0]
        alpha = perc.alpha(h)
        for c, path in enumerate(paths):
            for tau in range(1, n_tau + 1):
                j = max(0, k - k_dep + tau)
                cen = path[min(j, len(path) - 1)]
                nxt = path[min(j + 1, len(path) - 1)]
                cls = _cls((nxt[0] - cen[0], nxt[1] - cen[1]))
                for i in range(-d, d + 1):
                    for jj in range(-d, d + 1):
                        x, y = cen[0] + i, cen[1] + jj
                        if 0 <= x < grid.n_x and 0 <= y < grid.n_y:
                            heat[tau - 1, x, y] += pr[c] * alpha[cls, i + d, jj + d]
    return heat


def test_heatmap_matches_loop_and_has_unit_mass_per_human() -> None:
    rng = np.random.default_rng(7)
    perc = _setup("paper", d=2, n_p=6, N_p=4, prior_weight=0.5)
    pos = _positions(rng, 9)
    for k in range(9):
        perc.update(k, pos[k])
    legs = {
        0: (0, [astar(GRID, (12, 3), c).tolist() for c in [(3, 12), (20, 12), (12, 20)]]),
        1: (2, [astar(GRID, (5, 5), c).tolist() for c in [(18, 18), (5, 18)]]),
        2: (0, [[[18, 4]]]),
    }
    heat = perc.heatmap(8, 6)
    assert heat.shape == (6, 24, 24)
    np.testing.assert_allclose(heat, _heat_loop(perc, GRID, 8, 6, legs), atol=1e-12)
    # Every MNS here is inside the grid (all desired cells are >= 2 from the edge).
    np.testing.assert_allclose(heat.sum(axis=(1, 2)), 3.0, rtol=1e-12)
    assert (heat >= 0).all()


def test_heatmap_of_an_idle_human_is_its_stay_alpha() -> None:
    perc = HumanPerception(GRID, PerceptionParams(d=1))
    perc.set_idle(0, (0, 5))  # on the western edge: a third of the MNS is off the grid
    perc.update(0, [[0.0, 6.0]])
    heat = perc.heatmap(0, 3)
    a = perc.alpha(0)[0]
    for t in range(3):
        np.testing.assert_allclose(heat[t, 0:2, 4:7], a[1:, :])
        assert heat[t].sum() == pytest.approx(a[1:, :].sum())
    assert heat.sum(axis=(1, 2))[0] < 1.0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), model=st.sampled_from(["paper", "nearest", "boltzmann"]))
def test_online_invariants(seed, model) -> None:
    rng = np.random.default_rng(seed)
    perc = _setup(model, d=1, n_p=5, N_p=3)
    for k in range(10):
        pos = rng.uniform(-0.49, 23.49, size=(3, 2))
        perc.update(k, pos)
        for h in (0, 1):
            p = perc.probabilities(h)
            assert np.isfinite(p).all() and abs(p.sum() - 1) < 1e-9
    heat = perc.heatmap(10, 4)
    assert np.isfinite(heat).all() and (heat >= 0).all()
    assert (heat.sum(axis=(1, 2)) <= 3 + 1e-9).all()
    np.testing.assert_allclose(perc.alpha().sum(axis=(2, 3)), 1.0)


# --------------------------------------------------------------------- errors


def test_bad_observations_raise_or_are_skipped() -> None:
    perc = _setup()
    good = np.array([[12.0, 3.0], [5.0, 5.0], [18.0, 4.0]])
    perc.update(0, good)
    bad = good.copy()
    bad[1] = [np.nan, 3.0]
    with pytest.raises(ObservationError, match=r"human 1 at step 1 is NaN"):
        perc.update(1, bad)
    bad[1] = [30.0, 3.0]
    with pytest.raises(ObservationError, match=r"human 1 at step 1 is off the 24x24 grid"):
        perc.update(1, bad)
    with pytest.raises(ObservationError, match="shape"):
        perc.update(1, good[:2])

    skip = _setup(missing="skip", N_p=5)
    ref = _setup(N_p=5)
    skip.update(0, good)
    ref.update(0, good)
    moved = np.array([[13.0, 4.0], [np.nan, np.nan], [18.0, 4.0]])
    skip.update(1, moved)
    before = skip.probabilities(1)
    np.testing.assert_allclose(before, ref.probabilities(1))  # human 1 not updated
    ref.update(1, np.where(np.isnan(moved), good, moved))
    np.testing.assert_allclose(skip.probabilities(0), ref.probabilities(0))  # others are


def test_misuse_raises_perception_errors() -> None:
    perc = HumanPerception(GRID)
    perc.set_leg(1, 0, (2, 2), [(5, 5)])
    with pytest.raises(PerceptionError, match="human 0"):
        perc.update(0, [[0.0, 0.0], [2.0, 2.0]])
    with pytest.raises(PerceptionError, match="candidates of human 3"):
        perc.set_leg(3, 0, (2, 2), np.zeros((0, 2)))
    with pytest.raises(PerceptionError, match="human 7"):
        perc.probabilities(7)
    with pytest.raises(PerceptionError, match="N_p"):
        PerceptionParams(N_p=0)
    with pytest.raises(PerceptionError, match="outside"):
        PerceptionParams(outside="wrap")  # type: ignore[arg-type]
    with pytest.raises(PerceptionError, match="prior"):
        PerceptionParams(prior="flat")  # type: ignore[arg-type]
    obs = np.zeros((24, 24), dtype=bool)
    obs[10, :] = True
    with pytest.raises(NoPathError):
        HumanPerception(Grid(24, 24, obstacles=obs)).set_leg(0, 0, (2, 2), [(20, 2)])


def test_model_instance_keeps_its_window() -> None:
    rng = np.random.default_rng(4)
    model = NearestPointIntention(GRID, window=2, scale=2.0)
    perc = HumanPerception(GRID, PerceptionParams(N_p=7), model=model)
    perc.set_leg(0, 0, (12, 3), [(3, 12), (20, 12)])
    obs = np.clip(_walk(rng, astar(GRID, (12, 3), (3, 12)), 6, 1.0), 0, 23)
    for k in range(6):
        perc.update(k, obs[k][None])
    want = model.goal_probabilities(obs, np.array([12, 3]), np.array([[3, 12], [20, 12]]))
    np.testing.assert_allclose(perc.probabilities(0), want, rtol=1e-12)


def test_visits_before_the_departure_count_as_standing() -> None:
    """A human waiting at its origin has desired velocity 0: its visits belong to the
    'stay' histogram, as heatmap() reads them; update() filed them under the class of
    the path's first move (an audit)."""
    from uascollab.perception import HumanPerception, PerceptionParams
    from uascollab.workplace import Grid

    grid = Grid(10, 10)
    params = PerceptionParams(d=1, n_p=10, N_p=5, prior_weight=0.0)
    fresh = HumanPerception(grid, params)
    fresh.set_leg(0, 5, (0, 0), [(5, 0)])
    perc = HumanPerception(grid, params)
    perc.set_leg(0, 5, (0, 0), [(5, 0)])  # departs at k = 5; first move straight (+x)
    for k in range(3):  # waiting one cell beside its origin
        perc.update(k, np.array([[1.0, 0.0]]))
    before, after = fresh.alpha(0), perc.alpha(0)
    stay, straight = 0, 1
    assert np.array_equal(after[straight], before[straight])  # untouched: no straight move
    assert after[stay][2, 1] > before[stay][2, 1]  # the offset (+1, 0) seen while waiting


def test_perception_params_refuse_what_the_schema_refuses() -> None:
    """From Python, ``prior_weight=inf`` made alpha inf/inf and every heat map NaN (only a
    RuntimeWarning), ``N_p=2.5`` changed the probabilities silently and ``d=True`` was
    taken as 1; the scenario schema refuses all three."""
    for kwargs, text in (({"prior_weight": float("inf")}, "prior_weight must be finite"),
                         ({"prior_weight": float("nan")}, "prior_weight must be finite"),
                         ({"N_p": 2.5}, "N_p must be an integer"),
                         ({"n_p": 5.0}, "n_p must be an integer"),
                         ({"d": True}, "d must be an integer")):
        with pytest.raises(PerceptionError, match=text):
            PerceptionParams(**kwargs)
    assert PerceptionParams(d=np.int64(2), N_p=3).d == 2
