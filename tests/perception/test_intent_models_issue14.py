"""Issue 14 models: velocity baselines, heading (online κ), ray-voronoi, logit; hand-computed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uascollab.errors import PerceptionError
from uascollab.evaluation import prefix_probabilities
from uascollab.perception import MODEL_NAMES, make_intention_model
from uascollab.perception.heading import HeadingIntention
from uascollab.perception.logit import (
    FEATURES,
    TIMED_FEATURES,
    LogitIntention,
    TimedLogitIntention,
    fit_logit_weights,
    fit_timed_logit,
    timed_design,
)
from uascollab.perception.motion import ConstantVelocityIntention, ExtrapolationIntention
from uascollab.perception.voronoi import RayVoronoiIntention
from uascollab.workplace import Grid

GRID = Grid(40, 40)
ORIGIN = np.array([0, 0])


# ------------------------------------------------------------------- baselines


def test_cv_heading_and_extrapolation_by_hand() -> None:
    # Last position (20, 20), last velocity (1, 0). Relative to it:
    #   G1 = (+10, +3): cos = 10/sqrt(109) = 0.958, distance to the ray = 3
    #   G2 = (+2, +1):  cos = 2/sqrt(5)    = 0.894, distance to the ray = 1
    #   G3 = (-1, +0.5) -> cell (19, 21) is (-1, +1): behind, cos < 0, distance sqrt(2)
    obs = np.array([[17.0, 23.0], [19.0, 20.0], [20.0, 20.0]])
    goals = np.array([[30, 23], [22, 21], [19, 21]])
    cv = ConstantVelocityIntention(GRID).goal_probabilities(obs, ORIGIN, goals)
    ex = ExtrapolationIntention(GRID).goal_probabilities(obs, ORIGIN, goals)
    assert cv.tolist() == [1.0, 0.0, 0.0]
    assert ex.tolist() == [0.0, 1.0, 0.0]
    # A goal behind is measured from the position: (19, 20) is 1 away, as is (30, 21)
    # from the ray; the two tie.
    two = np.array([[30, 21], [19, 20]])
    tie = ExtrapolationIntention(GRID).goal_probabilities(obs, ORIGIN, two)
    np.testing.assert_allclose(tie, [0.5, 0.5])


def test_baselines_share_ties_and_are_uniform_before_moving() -> None:
    obs = np.array([[10.0, 10.0], [11.0, 10.0]])  # velocity (1, 0)
    mirror = np.array([[20, 15], [20, 5]])  # symmetric about the heading
    for cls in (ConstantVelocityIntention, ExtrapolationIntention):
        np.testing.assert_allclose(cls(GRID).goal_probabilities(obs, ORIGIN, mirror), [0.5, 0.5])
        one = cls(GRID).goal_probabilities(obs[:1], ORIGIN, np.array([[0, 5], [9, 9], [3, 3]]))
        np.testing.assert_allclose(one, np.full(3, 1 / 3))
        still = cls(GRID).goal_probabilities(np.array([[4.0, 4.0], [4.0, 4.0]]), ORIGIN, mirror)
        np.testing.assert_allclose(still, [0.5, 0.5])


# --------------------------------------------------------------------- heading


def test_heading_single_kappa_is_a_von_mises_softmax() -> None:
    # One step (1, 0) from (10, 10); goal A straight ahead (cos 1), B at 90° (cos 0).
    obs = np.array([[10.0, 10.0], [11.0, 10.0]])
    goals = np.array([[20, 10], [10, 20]])
    p = HeadingIntention(GRID, kappas=[2.0]).goal_probabilities(obs, ORIGIN, goals)
    e2 = math.exp(2.0)
    np.testing.assert_allclose(p, [e2 / (e2 + 1), 1 / (e2 + 1)], rtol=1e-12)


def test_heading_marginalises_kappa_with_the_von_mises_normaliser() -> None:
    obs = np.array([[10.0, 10.0], [11.0, 10.0]])
    goals = np.array([[20, 10], [10, 20]])
    i0_1, i0_2 = 1.2660658777520082, 2.2795853023360673  # I0(1), I0(2), tables
    w_a = math.exp(1) / (2 * math.pi * i0_1) + math.exp(2) / (2 * math.pi * i0_2)
    w_b = 1 / (2 * math.pi * i0_1) + 1 / (2 * math.pi * i0_2)
    model = HeadingIntention(GRID, kappas=[1.0, 2.0])
    np.testing.assert_allclose(
        model.goal_probabilities(obs, ORIGIN, goals), [w_a / (w_a + w_b), w_b / (w_a + w_b)]
    )
    # P(κ | ξ) ∝ Σ_g P(θ | g, κ): κ = 2 explains a step straight at a goal better.
    b = model.kappa_belief(obs, ORIGIN, goals)
    k1 = (math.exp(1) + 1) / (2 * math.pi * i0_1)
    k2 = (math.exp(2) + 1) / (2 * math.pi * i0_2)
    np.testing.assert_allclose(b, [k1 / (k1 + k2), k2 / (k1 + k2)])


def test_heading_forgets_old_steps() -> None:
    # Step 1 heads at B (cos_A 0, cos_B 1), step 2 at A: S = λ ℓ_1 + ℓ_2, κ = 1.
    obs = np.array([[10.0, 10.0], [10.0, 11.0], [11.0, 11.0]])
    goals = np.array([[30, 11], [10, 31]])
    lam = 0.5
    p = HeadingIntention(GRID, kappas=[1.0], forget=lam).goal_probabilities(obs, ORIGIN, goals)
    # cos of step 1 (0, 1) towards A from (10, 10): (20, 1)/|.| -> 1/sqrt(401)
    # cos of step 1 towards B from (10, 10): (0, 21) -> 1; step 2 (1, 0) from (10, 11):
    # towards A (20, 0) -> 1; towards B (0, 20) -> 0.
    s_a = lam * (1 / math.sqrt(401)) + 1.0
    s_b = lam * 1.0 + 0.0
    np.testing.assert_allclose(p[0], math.exp(s_a) / (math.exp(s_a) + math.exp(s_b)))


def test_heading_uses_the_geodesic_direction_around_a_wall() -> None:
    # A wall at x = 10 from y = 0 to 14: to reach (15, 5) from (5, 5) one goes up first.
    obs_map = np.zeros((21, 21), dtype=bool)
    obs_map[10, 0:15] = True
    grid = Grid(21, 21, obstacles=obs_map)
    model = HeadingIntention(grid, kappas=[4.0])
    assert model.metric == "geodesic"
    assert HeadingIntention(GRID).metric == "euclidean"
    up = np.array([[5.0, 5.0], [5.0, 6.0], [5.0, 7.0]])  # walking up, along the wall
    goals = np.array([[15, 5], [1, 5]])  # behind the wall, or to the left
    p = model.goal_probabilities(up, np.array([5, 0]), goals)
    assert p[0] > p[1]
    flat = HeadingIntention(GRID, kappas=[4.0]).goal_probabilities(up, np.array([5, 0]), goals)
    # Euclidean: both goals lie about 90° off the walk, so the evidence is weak.
    assert p[0] > 0.95 > flat[0]


def test_heading_rejects_bad_parameters() -> None:
    with pytest.raises(PerceptionError, match="forget"):
        HeadingIntention(GRID, forget=0.0)
    with pytest.raises(PerceptionError, match="kappas"):
        HeadingIntention(GRID, kappas=[-1.0])
    with pytest.raises(PerceptionError, match="metric"):
        HeadingIntention(GRID, metric="manhattan")  # type: ignore[arg-type]


# ----------------------------------------------------------------- ray-voronoi


def test_ray_voronoi_is_the_length_of_the_ray_in_each_cell() -> None:
    # Walker on x = 10 heading +y, grid 21 x 21 (y up to 20.5 before rounding off it).
    # Nearest centre along the ray: origin (10, 0) below y = 10; B (20, 10) for
    # 10 < y < 11.8; A (4, 20) above 11.8 (the bisectors, solved by hand).
    grid = Grid(21, 21)
    obs = np.array([[10.0, 1.0], [10.0, 2.0]])
    goals = np.array([[4, 20], [20, 10]])
    model = RayVoronoiIntention(grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000)
    p = model.goal_probabilities(obs, np.array([10, 0]), goals)
    np.testing.assert_allclose(p, [8.7 / 10.5, 1.8 / 10.5], atol=3e-3)
    # The scale-free prior (walked 1 cell, a = 2) favours the nearer cell, B:
    # ∫ a/(a+ρ)² over ρ in (8, 9.8) vs (9.8, 18.5) -> 2/10 - 2/11.8 vs 2/11.8 - 2/20.5.
    near = RayVoronoiIntention(grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000,
                               remaining="scale-free")  # fmt: skip
    w_b = 2 / 10 - 2 / 11.8
    w_a = 2 / 11.8 - 2 / 20.5
    np.testing.assert_allclose(
        near.goal_probabilities(obs, np.array([10, 0]), goals),
        [w_a / (w_a + w_b), w_b / (w_a + w_b)],
        atol=3e-3,
    )


def test_ray_voronoi_near_is_the_scale_free_prior_by_hand() -> None:
    # The registered "ray-voronoi-near" is the same walk with Gott's prior: walked 1 cell
    # (a = 2), B's cell for ρ in (8, 9.8), A's for (9.8, 18.5) (bisectors as above).
    grid = Grid(21, 21)
    obs = np.array([[10.0, 1.0], [10.0, 2.0]])
    goals = np.array([[4, 20], [20, 10]])
    model = make_intention_model("ray-voronoi-near", grid, sigma=0.0, eps=0.0, n_dir=1,
                                 n_dist=4000)  # fmt: skip
    w_b = 2 / 10 - 2 / 11.8
    w_a = 2 / 11.8 - 2 / 20.5
    p = model.goal_probabilities(obs, np.array([10, 0]), goals)
    np.testing.assert_allclose(p, [w_a / (w_a + w_b), w_b / (w_a + w_b)], atol=3e-3)
    assert p[1] > 1.8 / 10.5  # the nearer cell gains against the uniform prior's share


def test_ray_exit_by_hand() -> None:
    # The same walk: on the grid up to y = 20.5 (rint(y) <= 20), so rho_exit = 18.5 cells;
    # the origin's cell for rho in (0, 8), B's for (8, 9.8), A's for (9.8, 18.5); the exit
    # (y = 20.5) is in A's cell. "exit" prior, w = 1/2: half uniform on (0, 18.5), half at
    # the exit -> A: 0.5 * 8.7 / 18.5 + 0.5, B: 0.5 * 1.8 / 18.5 (the origin's share dropped).
    grid = Grid(21, 21)
    obs = np.array([[10.0, 1.0], [10.0, 2.0]])
    goals = np.array([[4, 20], [20, 10]])
    model = make_intention_model("ray-exit", grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000)
    w_a, w_b = 0.5 * 8.7 / 18.5 + 0.5, 0.5 * 1.8 / 18.5
    p = model.goal_probabilities(obs, np.array([10, 0]), goals)
    np.testing.assert_allclose(p, [w_a / (w_a + w_b), w_b / (w_a + w_b)], atol=3e-3)
    # w = 0 is the uniform prior (one heading direction: the same normalisation) ...
    flat = make_intention_model("ray-exit", grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000,
                                exit_weight=0.0)  # fmt: skip
    np.testing.assert_allclose(flat.goal_probabilities(obs, np.array([10, 0]), goals),
                               [8.7 / 10.5, 1.8 / 10.5], atol=3e-3)  # fmt: skip
    # ... w = 1 the region the ray ends in; a wall at y = 12 ends it in B's cell.
    end = make_intention_model("ray-exit", grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000,
                               exit_weight=1.0)  # fmt: skip
    np.testing.assert_allclose(end.goal_probabilities(obs, np.array([10, 0]), goals), [1, 0])
    walls = np.zeros((21, 21), dtype=bool)
    walls[:, 12] = True
    walled = make_intention_model("ray-exit", Grid(21, 21, obstacles=walls), sigma=0.0,
                                  eps=0.0, n_dir=1, n_dist=4000, exit_weight=1.0)  # fmt: skip
    np.testing.assert_allclose(walled.goal_probabilities(obs, np.array([10, 0]), goals), [0, 1])


def test_ray_exit_weights_each_heading_alike() -> None:
    # Two heading nodes (sigma chosen so they are +-45 deg from +x), from (1, 8) on a
    # 21 x 21 grid: the upper ray leaves at (13.5, 20.5) after 12.5*sqrt(2) cells, the
    # lower at (9.5, -0.5) after 8.5*sqrt(2). With w = 1 each direction puts its
    # quadrature weight (1/2) on the cell it ends in, whatever its length.
    grid = Grid(21, 21)
    obs = np.array([[0.0, 8.0], [1.0, 8.0]])
    goals = np.array([[13, 20], [9, 0]])
    z, _ = np.polynomial.hermite_e.hermegauss(2)
    model = make_intention_model("ray-exit", grid, sigma=float(np.pi / 4 / abs(z[0])), eps=0.0,
                                 n_dir=2, n_dist=4000, exit_weight=1.0)  # fmt: skip
    np.testing.assert_allclose(model.goal_probabilities(obs, np.array([0, 8]), goals),
                               [0.5, 0.5], atol=1e-9)  # fmt: skip


@pytest.mark.parametrize("bad", [{"exit_weight": -0.1}, {"exit_weight": 1.5},
                                 {"remaining": "nope"}])  # fmt: skip
def test_ray_exit_parameters_are_checked(bad: dict[str, object]) -> None:
    with pytest.raises(PerceptionError, match=r"exit_weight|remaining"):
        make_intention_model("ray-exit", Grid(5, 5), **bad)


def test_ray_voronoi_stops_at_walls() -> None:
    obs_map = np.zeros((21, 21), dtype=bool)
    obs_map[:, 12] = True  # a wall across the ray at y = 12
    grid = Grid(21, 21, obstacles=obs_map)
    obs = np.array([[10.0, 1.0], [10.0, 2.0]])
    goals = np.array([[4, 20], [20, 10]])
    p = RayVoronoiIntention(grid, sigma=0.0, eps=0.0, n_dir=1, n_dist=4000).goal_probabilities(
        obs, np.array([10, 0]), goals
    )
    # Only y in (10, 11.5) is reachable: all of it in B's cell.
    np.testing.assert_allclose(p, [0.0, 1.0], atol=1e-9)


# ----------------------------------------------------------------------- logit


def test_logit_fit_recovers_known_weights() -> None:
    rng = np.random.default_rng(3)
    w_true = rng.normal(0, 1, len(FEATURES))
    feats, truth = [], []
    for _ in range(3000):
        n_g = int(rng.integers(2, 5))
        f = rng.normal(0, 1, (n_g, len(FEATURES)))
        z = f @ w_true
        p = np.exp(z - z.max())
        feats.append(f)
        truth.append(int(rng.choice(n_g, p=p / p.sum())))
    w = fit_logit_weights(feats, truth, l2=0.0)
    np.testing.assert_allclose(w, w_true, atol=0.2)


def test_logit_features_by_hand() -> None:
    # Origin (0, 0); goals (10, 0) and (0, 10): leg scale r = 10. Walk (0,0)->(1,0)->(2,0).
    obs = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    goals = np.array([[10, 0], [0, 10]])
    f = LogitIntention(GRID).features(obs, ORIGIN, goals)[-1]  # after the 3 positions
    col = {n: f[:, i] for i, n in enumerate(FEATURES)}
    np.testing.assert_allclose(col["cos_last"], [1.0, -2 / math.hypot(2, 10)])
    np.testing.assert_allclose(col["ray"], [0.0, -math.hypot(2, 10) / 10])  # B is behind
    np.testing.assert_allclose(col["progress"], [0.2, (10 - math.hypot(2, 10)) / 10])
    np.testing.assert_allclose(col["proximity"], [-0.8, -math.hypot(2, 10) / 10])
    # Mean over the 2 steps of cos(step, goal - previous position):
    np.testing.assert_allclose(col["cos_mean"], [1.0, (0.0 - 1 / math.hypot(1, 10)) / 2])


def test_logit_time_by_hand() -> None:
    """logit-time on the walk above: design, standardisation and softmax transcribed.

    Only the hand-computable features get weight (the stop features 7-10 get 0), so
    the posterior is a two-term softmax computed here with plain floats.
    """
    obs = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    goals = np.array([[10, 0], [0, 10]])
    d_b = math.hypot(2, 10)  # distance from x_e = (2, 0) to B = (0, 10)
    # lateness: walked 2, mean distance to the goals (8 + d_b) / 2, plus 1
    late = 2 / (2 + (8 + d_b) / 2 + 1)
    hand = {  # per goal (A, B): features 0 (cos_last), 3 (progress), 4 (proximity)
        "cos_last": (1.0, -2 / d_b),
        "progress": (0.2, (10 - d_b) / 10),
        "proximity": (-0.8, -d_b / 10),
    }
    w = np.zeros(len(TIMED_FEATURES))
    center = np.zeros(len(TIMED_FEATURES))
    scale = np.ones(len(TIMED_FEATURES))
    idx = {n: i for i, n in enumerate(TIMED_FEATURES)}
    w[idx["cos_last"]], w[idx["progress"]], w[idx["proximity*late"]] = 1.5, -0.7, 2.0
    center[idx["cos_last"]], scale[idx["cos_last"]] = 0.25, 0.5
    scale[idx["proximity*late"]] = 0.4
    model = TimedLogitIntention(GRID, weights=w, center=center, scale=scale)
    u = [1.5 * (hand["cos_last"][g] - 0.25) / 0.5 - 0.7 * hand["progress"][g]
         + 2.0 * hand["proximity"][g] * late / 0.4 for g in (0, 1)]  # fmt: skip
    p_a = 1.0 / (1.0 + math.exp(u[1] - u[0]))
    np.testing.assert_allclose(model.goal_probabilities(obs, ORIGIN, goals), [p_a, 1 - p_a],
                               rtol=1e-12)  # fmt: skip
    f = model.features(obs, ORIGIN, goals)
    np.testing.assert_allclose(f[-1, :, -1], [late, late], rtol=1e-12)


def test_fit_timed_logit_recovers_known_weights_and_standardises() -> None:
    rng = np.random.default_rng(7)
    n_f = len(TIMED_FEATURES)
    w_true = rng.normal(0, 0.8, n_f)
    feats, truth, groups = [], [], []
    for i in range(4000):
        n_g = int(rng.integers(2, 4))
        f = np.concatenate([rng.normal(1.0, 2.0, (n_g, 11)),
                            np.full((n_g, 1), rng.uniform())], axis=1)  # fmt: skip
        feats.append(f)
        groups.append(i // 4)
    rows = np.concatenate([timed_design(f) for f in feats])
    mu, sd = rows.mean(axis=0), rows.std(axis=0)
    for f in feats:
        z = ((timed_design(f) - mu) / sd) @ w_true
        p = np.exp(z - z.max())
        truth.append(int(rng.choice(len(f), p=p / p.sum())))
    fit = fit_timed_logit(feats, truth, groups, l2_grid=(1e-5, 1.0))
    np.testing.assert_allclose(fit["center"], mu, rtol=1e-12)
    np.testing.assert_allclose(fit["scale"], sd, rtol=1e-12)
    assert fit["l2"] == 1e-5  # a strong penalty is worse on held-out walkers here
    np.testing.assert_allclose(fit["weights"], w_true, atol=0.25)


def test_logit_rejects_bad_weights() -> None:
    with pytest.raises(PerceptionError, match="weights"):
        LogitIntention(GRID, weights=[1.0, 2.0])


# -------------------------------------------------------------------- batching


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_prefix_probabilities_equal_per_prefix_calls(name: str) -> None:
    """The evaluation's batched prefixes equal ``goal_probabilities`` on each prefix."""
    rng = np.random.default_rng(0)
    track = np.cumsum(rng.normal(0.6, 0.8, (14, 2)), axis=0) + 5.0
    goals = np.array([[30, 30], [35, 5], [5, 35]])
    model = make_intention_model(name, GRID)
    batch = prefix_probabilities(model, track, ORIGIN, goals)
    for e in range(len(track)):
        np.testing.assert_allclose(
            batch[e], model.goal_probabilities(track[: e + 1], ORIGIN, goals), atol=1e-12
        )


def test_bench_perception_times_every_requested_model(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from uascollab.bench import perception as bench

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(
        ["--humans", "2", "--steps", "5", "--repeat", "1", "--models", "heading,logit"]
    )
    assert bench.main(args) == 0
    out = capsys.readouterr().out
    table = out.split("per intention model")[1].split("\n\n")[0]
    rows = [line.split() for line in table.splitlines()[2:] if line.strip()]
    assert [r[0] for r in rows] == ["heading", "logit"]
    for r in rows:
        assert float(r[1]) > 0 and float(r[2]) > 0 and r[3] in ("yes", "no")
    banks = out.split("online banks")[1].splitlines()[2:]
    assert [r.split()[0] for r in banks if r.strip()] == ["heading", "logit"]
    assert all(float(r.split()[3]) > 0 for r in banks if r.strip())


@pytest.mark.parametrize("obstacles", [False, True])
def test_heading_bank_equals_the_stateless_model(obstacles: bool) -> None:
    from uascollab.perception.heading_bank import HeadingBank

    occ = np.zeros((40, 40), dtype=bool)
    if obstacles:
        occ[20, 5:30] = True
    grid = Grid(40, 40, obstacles=occ)
    rng = np.random.default_rng(4)
    n_h, steps = 4, 12
    cands = [np.array([[35, 35], [5, 35], [35, 5]]), np.array([[30, 2], [2, 30]])] * 2
    walk = np.clip(np.cumsum(rng.normal(0.7, 0.6, (steps, n_h, 2)), axis=0) + 3, 0, 39)
    bank = HeadingBank(grid, n_h, 3)
    for h in range(n_h):
        bank.set_leg(h, cands[h])
    ref = HeadingIntention(grid)
    for k in range(steps):
        bank.update(walk[k])
        every = bank.all_probabilities()
        for h in range(n_h):
            want = ref.goal_probabilities(walk[: k + 1, h], ORIGIN, cands[h])
            np.testing.assert_allclose(bank.probabilities(h), want, atol=1e-12)
            np.testing.assert_allclose(every[h, : len(cands[h])], want, atol=1e-12)


def test_bench_perception_says_when_no_model_asked_for_has_a_bank(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import argparse

    from uascollab.bench import perception as bench

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(["--humans", "2", "--steps", "5", "--repeat", "1",
                              "--models", "paper,nearest"])
    assert bench.main(args) == 0
    out = capsys.readouterr().out
    assert "online banks: none of the models asked for has one" in out
    assert "loop ms" not in out  # no empty table
