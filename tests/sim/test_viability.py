"""The multi-step viability test of the reachable-set shield and the seeds it fixed.

Every expected value here is computed a second way: dense sampling for the moving-box
distance, ``scipy.ndimage`` for the reachable parts, enumeration of every move sequence
for the backward recursion, and the run's own trace (ticks and human cells,
interpolated here with ``np.interp``) for the separations of the closed-loop seeds.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import ndimage

from extras import needs_social_force
from uascollab.perception.reachable import ReachParams, moving_box_distance
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate
from uascollab.sim.outcome import COLLISION_DISTANCE_M
from uascollab.sim.safety import ReachableShield, _chain_pairs
from uascollab.workplace import ACTION_DELTAS, Grid


def _sampled(a, b, lo0, hi0, lo1, hi1, n=4001):  # type: ignore[no-untyped-def]
    s = np.linspace(0.0, 1.0, n)[:, None, None, None]
    u = a[None, :, None] + s * b[None, :, None]
    lo = (1 - s) * lo0[None, None] + s * lo1[None, None]
    hi = (1 - s) * hi0[None, None] + s * hi1[None, None]
    gap = np.maximum(np.maximum(lo - u, u - hi), 0.0)
    return np.sqrt((gap * gap).sum(-1)).min(axis=0)


def test_moving_box_distance_is_the_exact_minimum() -> None:
    rng = np.random.default_rng(3)
    m, p = 60, 20
    a, b = rng.uniform(-3, 3, (m, 2)), rng.uniform(-2, 2, (m, 2))
    lo0 = rng.uniform(-3, 3, (p, 2))
    hi0 = lo0 + rng.uniform(0, 2, (p, 2))
    lo1 = lo0 + rng.uniform(-3, 3, (p, 2))
    hi1 = lo1 + rng.uniform(0, 2, (p, 2))
    exact = moving_box_distance(a, b, lo0, hi0, lo1, hi1)
    sampled = _sampled(a, b, lo0, hi0, lo1, hi1)
    # Never above any sampled value, and within the sampling resolution of the minimum
    # (relative speeds below 8 m per unit s, samples 2.5e-4 apart).
    assert (exact <= sampled + 1e-12).all()
    assert np.abs(exact - sampled).max() < 2e-3
    assert (exact == 0).any() and (exact > 0).any()
    # By hand: a unit box at rest; a point passing through it, and one passing above.
    box = np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]])
    through = moving_box_distance([[3.0, 0.5]], [[-4.0, 0.0]], *box, *box)
    above = moving_box_distance([[2.0, 3.0]], [[2.0, 0.0]], *box, *box)
    assert through[0, 0] == 0.0
    assert above[0, 0] == pytest.approx(np.hypot(1.0, 2.0), abs=1e-15)


def _reference_pairs(future: np.ndarray, p: tuple[int, int], reach: int) -> set[tuple[int, ...]]:
    """Parts by scipy.ndimage on the whole grid, reachability by explicit sets."""
    def parts(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
        lab, _ = ndimage.label(mask, structure=np.ones((3, 3)))
        return [(sl[0].start, sl[1].start, sl[0].stop - 1, sl[1].stop - 1)
                for sl in ndimage.find_objects(lab)]

    def gap(b0: tuple[int, ...], b1: tuple[int, ...]) -> int:
        return max(max(b1[0] - b0[2], b0[0] - b1[2], 0), max(b1[1] - b0[3], b0[1] - b1[3], 0))

    out: set[tuple[int, ...]] = set()
    prev = [(p[0], p[1], p[0], p[1])]
    for j in range(len(future)):
        cur = parts(future[j])
        pairs = [(b0, b1) for b0 in prev for b1 in cur if gap(b0, b1) <= reach]
        if j > 0:
            out |= {(j - 1, *b0, *b1) for b0, b1 in pairs}
        prev = sorted({b1 for _, b1 in pairs})
    return out


def test_reachable_parts_match_ndimage() -> None:
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        future = np.zeros((4, 30, 30), dtype=bool)
        for j in range(4):
            for _ in range(rng.integers(1, 4)):  # a few MNS boxes per step, 3 x 3 cells
                x, y = rng.integers(1, 28, size=2)
                future[j, x - 1:x + 2, y - 1:y + 2] = True
        p = (int(rng.integers(0, 30)), int(rng.integers(0, 30)))
        rows = _chain_pairs(future, p[0], p[1], 3)
        got = {tuple(int(v) for v in r) for r in rows}
        ref = _reference_pairs(future, p, 3)
        # The kernel only labels the window within reach of the parts kept; parts cut by
        # that window's edge would differ, so compare where the reference has none.
        assert got == ref or any(
            max(r[5] - r[7], r[6] - r[8]) > 0 for r in ref)
        checked += got == ref
        assert len(rows) == len(got)  # no pair twice
    assert checked >= 30


def _brute_viable(shield: ReachableShield, uas: np.ndarray, boxes: list[tuple[int, ...]],
                  h: int) -> np.ndarray:
    """V_0 by enumerating every sequence of h moves (boxes[j]: the human at k + 1 + j)."""
    g = shield.grid

    def clear(c: np.ndarray, d: np.ndarray, j: int) -> bool:
        if not g.move_allowed(c, d):
            return False
        b0, b1 = boxes[j], boxes[j + 1]
        m = g.to_metres(np.array([b0[:2], b0[2:], b1[:2], b1[2:]]))
        dist = moving_box_distance(g.to_metres(c)[None], (d * g.cell_size)[None],
                                   m[0:1], m[1:2], m[2:3], m[3:4])
        return bool(dist[0, 0] >= shield.required_m)

    out = np.zeros(9, dtype=bool)
    for i, d0 in enumerate(ACTION_DELTAS):
        if not g.move_allowed(uas, d0):
            continue
        start = uas + d0
        for seq in itertools.product(range(9), repeat=h):
            c, ok = start, True
            for j, mv in enumerate(seq):
                if not clear(c, ACTION_DELTAS[mv], j):
                    ok = False
                    break
                c = c + ACTION_DELTAS[mv]
            if ok:
                out[i] = True
                break
    return out


@pytest.mark.parametrize("human_x", [5, 6])
def test_viable_steps_equals_enumeration_of_move_sequences(human_x: int) -> None:
    """A walker's MNS box sweeps west along a corridor towards the UAS."""
    grid = Grid(12, 7, obstacles=np.pad(np.zeros((12, 3), bool), ((0, 0), (2, 2)),
                                        constant_values=True))
    h = 3
    shield = ReachableShield(grid, 1, ReachParams(dt=5.0, v_floor=0.6), margin_m=0.3,
                             viability_steps=h, step_reach_cells=3)
    future = np.zeros((h + 1, 1, 12, 7), dtype=bool)
    boxes = []
    for j in range(h + 1):  # MNS box of degree 1 around (human_x - 1 - j, 3)
        cx = human_x - 1 - j
        future[j, 0, max(cx - 1, 0):cx + 2, 2:5] = True
        boxes.append((max(cx - 1, 0), 2, min(cx + 1, 11), 4))
    shield.observe(np.array([[human_x, 3]]), future=future)
    mixed = dead_end = False
    for ux in (1, 2, 3):
        uas = np.array([ux, 3])
        got = shield.viable_steps(uas)
        want = _brute_viable(shield, uas, boxes, h)
        assert (got == want).all(), (ux, got, want)
        legal = grid.move_allowed(uas[None], ACTION_DELTAS)
        mixed |= bool(want.any() and (legal & ~want).any())
        dead_end |= not want.any()
    if human_x == 5:  # the box pins the UAS against the corridor's west end
        assert dead_end
    else:  # not a trivial case: some legal moves viable, some not
        assert mixed


def _separation_from_trace(res) -> float:  # type: ignore[no-untyped-def]
    """Closest UAS-human approach: step cells, and every control tick against the humans
    interpolated linearly between their step cells (computed here, not by the monitor)."""
    cs = res.grid.cell_size
    hum = (res.human_cells.astype(float) + 1.0) * cs  # cell centres, metres
    uas = (res.uas_cells.astype(float) + 1.0) * cs
    steps = np.sqrt(((hum - uas[:, None]) ** 2).sum(-1)).min()
    t_steps = np.arange(len(res.k)) * res.scenario.clock.dt
    tt = np.clip(res.t, t_steps[0], t_steps[-1])
    ticks = np.inf
    for h in range(hum.shape[1]):
        hx = np.interp(tt, t_steps, hum[:, h, 0])
        hy = np.interp(tt, t_steps, hum[:, h, 1])
        ticks = min(ticks, float(np.hypot(res.r[:, 0] - hx, res.r[:, 1] - hy).min()))
    return float(min(steps, ticks))


# Seeds of the `paper` scenario on which the reachable layer collided before the
# viability test (docs/safety.md): the UAS entered the crossing near cell (13, 6).
FIXED_SEEDS = (1195, 2217, 3235)


@pytest.mark.parametrize("seed", FIXED_SEEDS)
def test_previously_colliding_seeds_are_safe(seed: int) -> None:
    s = apply_overrides(load_embedded("paper"), {"safety.mode": "reachable"})
    res = simulate(s, seed=seed)
    sep = _separation_from_trace(res)
    assert res.status == "reached_goal"
    assert sep >= COLLISION_DISTANCE_M
    assert res.metrics["min_separation_m"] == pytest.approx(sep, abs=1e-9)


def test_without_the_viability_test_seed_1195_collides() -> None:
    """The regression above can fail: switching the test off brings the collision back."""
    s = apply_overrides(load_embedded("paper"),
                        {"safety.mode": "reachable", "safety.viability_steps": 0})
    res = simulate(s, seed=1195)
    sep = _separation_from_trace(res)
    assert sep < COLLISION_DISTANCE_M
    assert res.status == "collision"
    assert res.metrics["min_separation_m"] == pytest.approx(sep, abs=1e-9)


def test_social_force_seed_193_needs_reachable_sets_for_everyone() -> None:
    """Trusting the paper's model for a social-force walker seen inside it collided on
    seed 193 (h4 left its prediction next to the UAS); paper-social trusts no model."""
    needs_social_force()
    s = load_embedded("paper-social")
    assert s.safety.trust_model is False
    res = simulate(s, seed=193)
    assert res.status == "reached_goal"
    assert _separation_from_trace(res) >= COLLISION_DISTANCE_M
    trusted = simulate(apply_overrides(s, {"safety.trust_model": True}), seed=193)
    assert trusted.status == "collision"
    assert _separation_from_trace(trusted) < COLLISION_DISTANCE_M


@pytest.mark.parametrize("seed", (618, 989))
def test_social_force_flee_ignores_the_untrusted_mns(seed: int) -> None:
    """With no trusted model, a boxed-in UAS flees by clearance alone (docs/safety.md).

    Preferring moves outside the paper's MNS shield, as a trusted model allows, sent the
    UAS of these paper-social seeds into the cell a social-force walker stepped into
    (shared cell at step 9 of seed 989); the trace is checked independently."""
    needs_social_force()
    res = simulate(load_embedded("paper-social"), seed=seed)
    sep = _separation_from_trace(res)
    assert res.status == "reached_goal"
    assert sep >= COLLISION_DISTANCE_M
    assert res.metrics["min_separation_m"] == pytest.approx(sep, abs=1e-9)
    shared = (res.human_cells == res.uas_cells[:, None, :]).all(axis=-1)
    assert not shared.any()
