"""OnlinePlanner: the planner fed with observations reproduces the simulation."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import ObservationError, UascollabError
from uascollab.scenario import load_embedded, scenario_from_document
from uascollab.sim import simulate
from uascollab.sim.online import OnlinePlanner


def test_observations_from_a_simulated_run_give_its_actions() -> None:
    """Second method: replay the simulation's human cells into OnlinePlanner."""
    s = load_embedded("paper")
    ref = simulate(s, seed=2, track=False)
    op = OnlinePlanner(s)
    departed = [False] * len(s.humans)
    for k in range(len(ref.k) - 1):
        for h in range(len(s.humans)):
            origin = ref.human_origin[k][h]
            if origin and not departed[h]:
                op.human_departs(h, origin, ref.human_candidates[k][h])
                departed[h] = True
            if departed[h] and not origin:
                leg = next(g for g in ref.legs if g.human == h)
                op.human_arrives(h, leg.destination)
                departed[h] = False
        step = op.step(ref.uas_cells[k], ref.human_cells[k])
        assert op.last is not None and op.last.action == ref.actions[k], k
        stays = tuple(step.next_cell) == tuple(ref.uas_cells[k])
        assert step.action == ref.actions[k] or (stays and ref.actions[k] == 8)
        assert tuple(step.next_cell) == tuple(ref.uas_cells[k + 1])


def test_bad_observations() -> None:
    s = load_embedded("paper")
    op = OnlinePlanner(s)
    humans = np.array([s.cell(h.start) for h in s.humans], dtype=float)
    with pytest.raises(ObservationError, match="expected 5"):
        op.step(s.cell(21), humans[:3])
    humans[2, 0] = np.nan
    with pytest.raises(ObservationError):
        op.step(s.cell(21), humans)
    with pytest.raises(UascollabError, match="out of range"):
        op.human_departs(9, "1")
    with pytest.raises(UascollabError, match="unknown workstation"):
        op.human_departs(0, "99")


def test_supervisor_reads_humans_at_the_goal_from_observations() -> None:
    from test_closed_loop import _supervisor_doc

    s = scenario_from_document(_supervisor_doc(1000), "<test>")
    op = OnlinePlanner(s)
    humans = np.array([s.cell("G"), s.cell("G")])
    uas = np.array(s.cell("U"))
    for _ in range(25):
        step = op.step(uas, humans)
        uas = np.array(step.next_cell)
        assert tuple(uas) != s.cell("G")
