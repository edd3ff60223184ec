"""``fidelity: paper`` is the printed equations; each departure is a switch of its own.

The references below are transcriptions of the printed Eqs. 15, 17 and 22 written from
the paper's text, not from the library's code: plain loops over steps, offsets and
candidates.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uascollab.config import FIDELITY_PRESETS, SWITCHES
from uascollab.perception import HumanPerception, PerceptionParams
from uascollab.scenario import apply_overrides, load_embedded, scenario_from_document
from uascollab.sim import simulate
from uascollab.sim.core import Departure, LoopCore
from uascollab.workplace import Grid, astar

GRID = Grid(16, 10)
ORIGIN = (2, 5)


def _walk(rng: np.random.Generator, path: np.ndarray, steps: int, d: int) -> np.ndarray:
    """A walker on ``path`` (one cell a step) with a random offset inside the MNS."""
    j = np.minimum(np.arange(steps), len(path) - 1)
    return path[j] + rng.integers(-d, d + 1, size=(steps, 2))


def test_paper_preset_sets_every_switch_and_each_can_be_set_alone() -> None:
    s = load_embedded("paper")
    assert s.switches == FIDELITY_PRESETS["corrected"]
    p = apply_overrides(s, {"fidelity": "paper"})
    assert p.switches == FIDELITY_PRESETS["paper"]
    assert set(SWITCHES) == set(FIDELITY_PRESETS["paper"])
    one = apply_overrides(p, {"safety.mns_shield": True})  # one departure back on
    assert one.switches == {**FIDELITY_PRESETS["paper"], "mns_shield": True}
    core = LoopCore(p, planner=None)
    assert core.heat_offset == 0 and not core.mns_shield
    assert core.perception.params.prior_weight == 0.0
    assert core.perception.params.window == "printed"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_printed_eq17_window_k_minus_Np_to_k_minus_1(seed: int) -> None:
    """Pr_k(p') ∝ Σ_{τ=k-N_p}^{k-1} exp(-‖r_h(τ) - r̄_{p,p'}(τ)‖), uniform before any τ."""
    rng = np.random.default_rng(seed)
    goals = [(13, 2), (13, 8)]
    n_p = 4
    paths = [astar(GRID, ORIGIN, g) for g in goals]
    obs = _walk(rng, paths[int(rng.integers(2))], 12, 1).astype(float)
    perc = HumanPerception(GRID, PerceptionParams(d=1, N_p=n_p, window="printed",
                                                  prior_weight=0.0))
    perc.set_leg(0, 0, ORIGIN, goals)
    for k in range(len(obs)):
        perc.update(k, obs[k : k + 1])
        w = []
        for path in paths:
            total = 0.0
            for tau in range(max(0, k - n_p), k):  # the printed window
                desired = path[min(tau, len(path) - 1)]
                total += math.exp(-math.dist(obs[tau], desired))
            w.append(total)
        want = [1 / len(goals)] * len(goals) if k == 0 else [x / sum(w) for x in w]
        np.testing.assert_allclose(perc.probabilities(0), want, rtol=1e-12, atol=1e-15)


def test_corrected_eq17_window_includes_the_current_step() -> None:
    rng = np.random.default_rng(5)
    goals = [(13, 2), (13, 8)]
    paths = [astar(GRID, ORIGIN, g) for g in goals]
    obs = _walk(rng, paths[0], 8, 1).astype(float)
    perc = HumanPerception(GRID, PerceptionParams(d=1, N_p=3))
    perc.set_leg(0, 0, ORIGIN, goals)
    for k in range(len(obs)):
        perc.update(k, obs[k : k + 1])
        w = [sum(math.exp(-math.dist(obs[t], p[min(t, len(p) - 1)]))
                 for t in range(max(0, k - 2), k + 1)) for p in paths]
        np.testing.assert_allclose(perc.probabilities(0), [x / sum(w) for x in w],
                                   rtol=1e-12)


def _speed_class(v: tuple[int, int]) -> int:
    n = abs(v[0]) + abs(v[1])
    return 0 if n == 0 else (1 if n == 1 else 2)


@pytest.mark.parametrize("aligned", [False, True])
def test_printed_eq15_and_eq22_on_one_walker(aligned: bool) -> None:
    """α = b / Σ b (no prior), heat[τ-1] = Σ_p' Pr α(· - r̄(k + τ)) with r̄ indexed from
    departure: the paper preset's heat map at step k, through the closed-loop core;
    with ``heat_aligned`` alone switched on, r̄(k + τ - 1)."""
    doc = {
        "name": "one-walker", "fidelity": "paper",
        "grid": {"n_x": 16, "n_y": 10},
        "workstations": [{"id": "A", "cell": [3, 6]}, {"id": "B", "cell": [14, 6]},
                         {"id": "U", "cell": [1, 1]}, {"id": "G", "cell": [16, 1]}],
        "petri": {"transitions": ["tAB", "tUG"], "human_arcs": [["A", "tAB"], ["tAB", "B"]],
                  "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
                  "marking": {"human": {"A": 1}, "uas": {"U": 1}}},
        "humans": [{"name": "h", "start": "A", "destination": "B"}],
        "uas": {"start": "U", "goal": "G"},
        "perception": {"d": 1, "n_p": 6, "N_p": 3, "heat_aligned": aligned},
        "planner": {"n_tau": 5},
    }
    s = scenario_from_document(doc, "<one-walker>")
    core = LoopCore(s, planner=None)
    path = astar(core.grid, (2, 5), (13, 5))  # straight: every desired step is (1, 0)
    rng = np.random.default_rng(11)
    obs = _walk(rng, path, 9, 1)
    d, n_p, n_tau = 1, 6, 5
    for k in range(len(obs)):
        o = core.observation(k, (0, 0), obs[k : k + 1].astype(float),
                             departures=[Departure(0, (2, 5), ((13, 5),))] if k == 0 else ())
        heat = core.sense(o).heat
        # Eq. 15 as printed: counts of offsets from r̄ over the last n_p steps, per class.
        counts = np.zeros((3, 2 * d + 1, 2 * d + 1))
        for t in range(max(0, k - n_p + 1), k + 1):
            j = min(t, len(path) - 1)
            nxt = path[min(j + 1, len(path) - 1)]
            cls = _speed_class((int(nxt[0] - path[j][0]), int(nxt[1] - path[j][1])))
            off = obs[t] - path[j]
            counts[cls, off[0] + d, off[1] + d] += 1.0
        np.testing.assert_allclose(core.perception.alpha(0)[1],
                                   counts[1] / counts[1].sum(), rtol=1e-12)
        # Eq. 22 as printed (one candidate, Pr = 1): layer τ-1 from r̄(k + τ).
        want = np.zeros((n_tau, 16, 10))
        alpha = core.perception.alpha(0)
        for tau in range(1, n_tau + 1):
            j = min(max(k + tau - int(aligned), 0), len(path) - 1)
            nxt = path[min(j + 1, len(path) - 1)]
            cls = _speed_class((int(nxt[0] - path[j][0]), int(nxt[1] - path[j][1])))
            for a in range(-d, d + 1):
                for b in range(-d, d + 1):
                    x, y = path[j][0] + a, path[j][1] + b
                    if 0 <= x < 16 and 0 <= y < 10:
                        want[tau - 1, x, y] += alpha[cls, a + d, b + d]
        np.testing.assert_allclose(heat, want, rtol=1e-12, atol=1e-15)


def test_metrics_record_the_preset_and_every_switch() -> None:
    s = apply_overrides(load_embedded("paper"), {"fidelity": "paper"})
    m = simulate(s, seed=1, track=False).metrics
    assert m["fidelity"] == "paper"
    for key, value in FIDELITY_PRESETS["paper"].items():
        assert m[f"fidelity_{key}"] == value
    assert m["shield_holds"] == 0  # the printed planner has no shield


def test_fidelity_option_of_run(tmp_path: Path) -> None:
    import json

    from uascollab.cli import main

    out = tmp_path / "run"
    assert main(["run", "paper", "--fidelity", "paper", "--no-plots", "--quiet",
                 "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["fidelity"] == "paper" and m["fidelity_mns_shield"] is False
    assert main(["run", "paper", "--fidelity", "exact", "--out", str(tmp_path / "x")]) == 2
