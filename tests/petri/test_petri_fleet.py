"""Several UAS tokens (issue 17): reachability, Rule 5, both supervisors, per-UAS report.

Every figure is checked against plain-Python references that share no code with the
package: ``petri_test_nets.naive_reachable`` (a loop-by-loop transcription of Rules
2-5), the synthesis fixpoint as a ``while`` loop over a dict, a breadth-first search
of the closed loop, and per-transition counts by direct enumeration.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from petri_test_nets import _naive_compile, build_paper_net, naive_reachable, violates_rule5
from test_petri_uas_supervisor import (
    closed_loop_bfs,
    crossing_rings,
    graph_bad_set,
    naive_synthesis,
)

from uascollab.cli import main
from uascollab.petri import (
    Kind,
    PetriNet,
    check_safety,
    explore,
    synthesize_uas_supervisor,
    write_pnml,
)

State = tuple[int, ...]


def paper_fleet(humans: dict[str, int], uas: dict[str, int]) -> PetriNet:
    """The Fig. 3 net with other co-workers: a few humans and 2-4 UAS."""
    net = build_paper_net()
    return PetriNet(
        net.places,
        net.transitions,
        net.arcs(Kind.HUMAN),
        net.arcs(Kind.UAS),
        humans,
        uas,
        name="paper-fleet",
    )


def shared_goal_net(n_uas: int) -> PetriNet:
    """UAS fly s_i -> g (a shared goal) -> s_i; a human walks w -> g -> w."""
    places = ["w", "g"] + [f"s{i}" for i in range(n_uas)]
    human = [("w", "hin", 1), ("hin", "g", 1), ("g", "hout", 1), ("hout", "w", 1)]
    uas: list[tuple[str, str, int]] = []
    transitions = ["hin", "hout"]
    for i in range(n_uas):
        transitions += [f"in{i}", f"out{i}"]
        uas += [(f"s{i}", f"in{i}", 1), (f"in{i}", "g", 1), ("g", f"out{i}", 1)]
        uas += [(f"out{i}", f"s{i}", 1)]
    return PetriNet(
        places, transitions, human, uas, {"w": 1}, {f"s{i}": 1 for i in range(n_uas)}, name="goal"
    )


def random_fleet_net(rng: np.random.Generator, n_uas: int) -> PetriNet:
    """A random token-conserving two-kind net with ``n_uas`` UAS tokens."""
    places = [f"p{i}" for i in range(5)]
    transitions = [f"t{j}" for j in range(6)]
    arcs: dict[str, list[tuple[str, str, int]]] = {"human": [], "uas": []}
    for t in transitions:
        a, b = rng.choice(places, size=2, replace=False)
        for kind in [["human"], ["uas"], ["human", "uas"]][int(rng.integers(3))]:
            arcs[kind] += [(str(a), t, 1), (t, str(b), 1)]
    mh = {str(rng.choice(places)): 1, str(rng.choice(places)): 1}
    mu: dict[str, int] = {}
    for _ in range(n_uas):
        p = str(rng.choice(places))
        mu[p] = mu.get(p, 0) + 1
    return PetriNet(places, transitions, arcs["human"], arcs["uas"], mh, mu, name="random-fleet")


def naive_closed_loop(start: State, succ: dict, bad: set) -> set[State]:
    """Humans free, UAS firings only into markings outside ``bad``."""
    seen, stack = {start}, [start]
    while stack:
        s = stack.pop()
        for (_, k), s2 in succ[s]:
            if (k == "human" or s2 not in bad) and s2 not in seen:
                seen.add(s2)
                stack.append(s2)
    return seen


def naive_per_uas(net: PetriNet, succ: dict, bad: set, closed: set) -> dict:
    """Per UAS transition: (enabled, disabled) over the safe markings and the closed loop."""
    out: dict[str, list[int]] = {}
    for s, moves in succ.items():
        for (t, k), s2 in moves:
            if k != "uas":
                continue
            c = out.setdefault(t, [0, 0, 0, 0])
            if s not in bad:
                c[0] += 1
                c[1] += s2 in bad
            if s in closed:
                c[2] += 1
                c[3] += s2 in bad
    return out


def _check_fleet(net: PetriNet) -> None:
    n = net.n_places
    assert int(net.initial_marking.uas.sum()) >= 2
    # reachability, plain and guarded
    for supervised in (False, True):
        ref = naive_reachable(net, supervised)
        assert ref is not None
        graph = explore(net, supervised=supervised)
        assert {tuple(int(x) for x in r) for r in graph.states} == set(ref)
        report = check_safety(net, supervised=supervised)
        bad_depths = [d for s, d in ref.items() if violates_rule5(s, n)]
        assert report.safe is (not bad_depths)
        if bad_depths:  # shortest counterexample, and it really breaks Rule 5
            assert report.counterexample is not None
            assert len(report.counterexample) == min(bad_depths)
            m = net.initial_marking
            for t, k in report.counterexample:
                m = net.fire(m, t, k, supervised=supervised)
            assert not net.rule5_ok(m)
            assert report.violation_places == net.rule5_violations(m)
    # UAS-only synthesis
    sup = synthesize_uas_supervisor(net)
    succ, bad = naive_synthesis(net)
    assert graph_bad_set(sup) == bad
    start = tuple(int(x) for x in net.initial_marking.stacked())
    assert sup.exists is (start not in bad)
    closed = naive_closed_loop(start, succ, bad)
    assert {tuple(int(x) for x in r) for r in sup.graph.states[sup.closed_loop]} == closed
    if sup.exists:
        assert closed == closed_loop_bfs(net, sup) and sup.verified
        assert not any(violates_rule5(s, n) for s in closed)
    ref_per = naive_per_uas(net, succ, bad, closed)
    got: dict[str, list[int]] = {}
    for e in sup.per_uas():
        got[str(e["transition"])] = [
            int(e["enabled_safe"]),  # type: ignore[call-overload]
            int(e["disabled_safe"]),  # type: ignore[call-overload]
            int(e["enabled_closed_loop"]),  # type: ignore[call-overload]
            int(e["disabled_closed_loop"]),  # type: ignore[call-overload]
        ]
    for t in set(ref_per) | set(got):
        assert got.get(t, [0, 0, 0, 0]) == ref_per.get(t, [0, 0, 0, 0]), t
    init_disabled = {str(e["transition"]) for e in sup.per_uas() if e["disabled_at_initial"]}
    if sup.exists:
        assert init_disabled == set(sup.disabled(net.initial_marking))


@pytest.mark.parametrize(
    "uas",
    [{"21": 2}, {"21": 1, "30": 1}, {"28": 1, "31": 1, "33": 1}],
    ids=["2-at-21", "2-apart", "3-in-ring"],
)
def test_paper_net_with_several_uas(uas: dict[str, int]) -> None:
    _check_fleet(paper_fleet({"4": 1, "5": 1}, uas))


@pytest.mark.parametrize("n_uas", [2, 3, 4])
@pytest.mark.parametrize("spread", [False, True])
def test_crossing_rings_with_several_uas(n_uas: int, spread: bool) -> None:
    net = crossing_rings(4, 2, 5, n_uas)  # all UAS at u1: from 3 on, Rule 5 fails at once
    if spread:
        uas = {f"u{i}": 1 for i in range(1, n_uas + 1)}
        net = PetriNet(
            net.places, net.transitions, net.arcs(Kind.HUMAN), net.arcs(Kind.UAS), {"h1": 2}, uas
        )
    _check_fleet(net)


@pytest.mark.parametrize("n_uas", [2, 3, 4])
def test_shared_goal_with_several_uas(n_uas: int) -> None:
    net = shared_goal_net(n_uas)
    _check_fleet(net)
    sup = synthesize_uas_supervisor(net)
    # two co-workers in g are fine, a third is not: each UAS must sometimes wait to enter
    assert sup.exists is True
    entries = {str(e["transition"]): e for e in sup.per_uas()}
    waits = [int(entries[f"in{i}"]["disabled_closed_loop"]) for i in range(n_uas)]  # type: ignore[call-overload]
    assert min(waits) > 0


@pytest.mark.parametrize("seed", range(12))
def test_random_fleets(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    _check_fleet(random_fleet_net(rng, 2 + seed % 3))


def test_cli_reports_per_uas(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    net = shared_goal_net(3)
    path = tmp_path / "goal.pnml"
    write_pnml(net, path)
    main(["petri", "check", str(path)])
    out = capsys.readouterr().out
    assert "per UAS position (3 UAS)" in out
    for i in range(3):
        assert f"in{i}" in out
    main(["petri", "check", str(path), "--json"])
    doc = json.loads(capsys.readouterr().out)
    per = doc["uas_supervisor"]["per_uas"]
    assert doc["uas_supervisor"]["n_uas"] == 3
    assert {e["place"] for e in per} == {"s0", "s1", "s2", "g"}
    assert {e["transition"] for e in per if e["place"] == "g"} == {"out0", "out1", "out2"}
    assert all(e["uas_at_initial"] == 1 for e in per if e["place"] != "g")


def test_naive_compile_sees_every_uas_mode() -> None:
    """The reference transcription covers the same firing modes as the package."""
    net = shared_goal_net(4)
    modes = {(t, k) for t, k, *_ in _naive_compile(net)}
    ours = {(net.transitions[m.transition], m.kind.value) for m in net.modes}
    assert modes == ours
