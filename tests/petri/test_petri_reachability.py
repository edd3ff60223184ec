"""Breadth-first reachability and the Rule-5 verdict, against independent methods."""

from __future__ import annotations

import math

import numpy as np
import pytest
from petri_test_nets import (
    build_dining_philosophers,
    build_paper_net,
    build_token_ring,
    naive_reachable,
    paper_naive,
    random_net,
    violates_rule5,
)

from uascollab.errors import PetriNetError
from uascollab.petri import Kind, PetriNet, check_safety, explore


def _state_set(net: PetriNet, supervised: bool = False) -> set[tuple[int, ...]]:
    graph = explore(net, supervised=supervised)
    return {tuple(int(x) for x in row) for row in graph.states}


@pytest.mark.parametrize("supervised", [False, True])
def test_paper_net_matches_naive_bfs(supervised: bool) -> None:
    net = build_paper_net()
    assert _state_set(net, supervised) == set(paper_naive(supervised))


def test_paper_net_unsafe_with_shortest_counterexample(paper_net: PetriNet) -> None:
    report = check_safety(paper_net)
    assert report.safe is False and not report.truncated
    naive = paper_naive(False)
    n = paper_net.n_places
    shortest = min(d for s, d in naive.items() if violates_rule5(s, n))
    assert report.counterexample is not None
    assert len(report.counterexample) == shortest
    m = paper_net.initial_marking
    for t, k in report.counterexample:  # the sequence is legal and ends in the violation
        m = paper_net.fire(m, t, k)
    assert m == report.violation_marking
    assert paper_net.rule5_violations(m) == report.violation_places == ["22"]
    assert int(m.uas[paper_net.places.index("22")]) == 1
    assert int(m.human[paper_net.places.index("22")]) == 2


def test_paper_net_supervised_is_safe(paper_net: PetriNet) -> None:
    report = check_safety(paper_net, supervised=True)
    assert report.safe is True and report.counterexample is None
    assert report.graph is not None
    assert not report.graph.rule5_violating().any()
    # the supervisor removes exactly the violating markings: every marking it keeps is
    # one the unsupervised net reaches without violation (it only prunes)
    free = _state_set(paper_net)
    kept = _state_set(paper_net, supervised=True)
    assert kept <= free
    n = paper_net.n_places
    assert all(not violates_rule5(s, n) for s in kept)


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_dining_philosophers_count_is_lucas_number(n: int) -> None:
    # reachable markings <-> sets of non-adjacent eating philosophers on a cycle C_n,
    # counted by the Lucas number L_n = phi^n + psi^n
    phi, psi = (1 + math.sqrt(5)) / 2, (1 - math.sqrt(5)) / 2
    expected = round(phi**n + psi**n)
    assert check_safety(build_dining_philosophers(n)).n_markings == expected


@pytest.mark.parametrize(("length", "tokens"), [(5, 3), (8, 4), (12, 2)])
def test_token_ring_count_is_binomial(length: int, tokens: int) -> None:
    graph = explore(build_token_ring(length, tokens))
    assert graph.n_markings == math.comb(length + tokens - 1, tokens)
    assert graph.depth.max() == tokens * (length - 1)  # all tokens to the last place


def test_long_ring_explored_level_by_level_is_exact() -> None:
    """A ring of 2,000 places and 2,000 transitions with 2 tokens at p0, explored to
    3,000 markings: each marking's depth is the sum of its tokens' positions, and depth
    d holds floor(d / 2) + 1 markings. Few modes are enabled per level: each level is a
    sparse filter of the 4,000 modes, not 4,000 firing passes (an audit's 4,000-place
    ring took 58 ms a level, 117 s for `petri check --limit 1000`)."""
    n = 2000
    net = build_token_ring(n, 2)
    g = explore(net, limit=3000)
    assert g.truncated and g.n_markings == 3000
    # both tokens start at p0 and only move forward (never around the ring here)
    states = g.states[:, :n].astype(np.int64)
    pos = [np.repeat(np.arange(n), row) for row in states]
    assert all(len(p) == 2 for p in pos)
    assert [int(p.sum()) for p in pos] == g.depth.tolist()
    d = np.repeat(np.arange(200), [k // 2 + 1 for k in range(200)])[:3000]
    assert g.depth.tolist() == d.tolist()


def test_uas_ring_rule5_and_supervisor() -> None:
    # three UAS on a ring: any place holding all three breaks Regulation 3
    net = build_token_ring(4, 3, kind="uas")
    report = check_safety(net)
    assert report.safe is False and report.counterexample == []  # initial marking
    net2 = build_token_ring(4, 2, kind="uas")
    assert check_safety(net2).safe is True


def test_limit_truncates_and_reports_unknown() -> None:
    net = build_token_ring(10, 4)  # 715 markings
    full = explore(net)
    assert full.n_markings == 715 and not full.truncated
    assert not explore(net, limit=715).truncated
    report = check_safety(net, limit=100)
    assert report.truncated and report.n_markings == 100 and report.safe is None
    assert "limit of 100 markings reached" in report.message
    assert "UNKNOWN" in report.message
    with pytest.raises(PetriNetError, match="limit must be an integer >= 1"):
        explore(net, limit=0)


def test_unbounded_net_is_reported() -> None:
    net = PetriNet(["p"], ["src"], [("src", "p", 1000)], [], {}, {})
    with pytest.raises(PetriNetError, match=r"more than 32767.*unbounded"):
        explore(net, limit=10**6)
    assert explore(net, limit=5).truncated


def test_path_to_every_marking_is_a_shortest_legal_sequence(paper_net: PetriNet) -> None:
    graph = explore(paper_net)
    naive = paper_naive(False)
    rng = np.random.default_rng(0)
    for i in rng.choice(graph.n_markings, size=40, replace=False):
        path = graph.path_to(int(i))
        m = paper_net.initial_marking
        for t, k in path:
            m = paper_net.fire(m, t, k)
        assert m == graph.marking(int(i))
        assert len(path) == graph.depth[i] == naive[tuple(int(x) for x in graph.states[i])]


@pytest.mark.parametrize("seed", range(25))
def test_random_nets_match_naive_bfs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    net = random_net(rng, n_places=int(rng.integers(2, 5)), n_transitions=int(rng.integers(1, 5)))
    for supervised in (False, True):
        naive = naive_reachable(net, supervised, cap=3000)
        graph = explore(net, limit=3000, supervised=supervised)
        if naive is None:
            assert graph.truncated
            continue
        assert not graph.truncated
        assert {tuple(int(x) for x in r) for r in graph.states} == set(naive)
        assert graph.depth.tolist() == [naive[tuple(int(x) for x in r)] for r in graph.states]


def test_modes_listed_per_kind(paper_net: PetriNet) -> None:
    kinds = {(paper_net.transitions[m.transition], m.kind) for m in paper_net.modes}
    assert ("u21_22", Kind.UAS) in kinds and ("u21_22", Kind.HUMAN) not in kinds
    assert len(kinds) == len(paper_net.transitions)  # every paper transition has one kind


def test_a_full_place_no_firing_adds_to_is_not_an_overflow() -> None:
    """A place at the int16 maximum that no firing adds to (or one a cycle only refills
    to its old count) is bounded: explored completely (an audit found these refused as
    "unbounded" because the largest count and the largest output weight were added
    across different places)."""
    ring = [("a", "t", 1), ("t", "b", 1), ("b", "r", 1), ("r", "a", 1)]
    static = PetriNet(["store", "a", "b"], ["t", "r"], ring, [], {"store": 32767, "a": 1}, {})
    g = explore(static, limit=1000)
    assert (g.n_markings, g.truncated, g.overflow) == (2, False, "")  # a or b holds the 1
    cycle = PetriNet(["store", "c"], ["take", "back"],
                     [("store", "take", 1), ("take", "c", 1), ("c", "back", 1),
                      ("back", "store", 1)], [], {"store": 32767}, {})
    g = explore(cycle, limit=10**5)
    assert (g.n_markings, g.truncated) == (32768, False)  # store + c = 32767: c in 0..32767
    spin = PetriNet(["store"], ["spin"], [("store", "spin", 1), ("spin", "store", 1)], [],
                    {"store": 32767}, {})
    assert explore(spin, limit=1000).n_markings == 1
    heavy = PetriNet(["store", "a", "b"], ["t", "r"],
                     [("a", "t", 800), ("t", "b", 800), ("b", "r", 800), ("r", "a", 800)],
                     [], {"store": 32000, "a": 800}, {})
    assert explore(heavy, limit=1000).n_markings == 2


def test_overflow_stops_check_safety_and_keeps_a_proof_of_unsafe() -> None:
    """A source transition pumping humans into a UAS's workstation: Rule 5 breaks after
    two arrivals (two humans with the UAS, hand count), long before 32767 humans. The
    exploration stops at the token bound, and the verdict is still UNSAFE."""
    net = PetriNet(["ws"], ["arrive"], [("arrive", "ws", 1)], [], {}, {"ws": 1})
    with pytest.raises(PetriNetError, match="more than 32767 human tokens on place 'ws'"):
        explore(net, limit=10**6)
    g = explore(net, limit=10**6, on_overflow="stop")
    assert g.truncated and "32767" in g.overflow
    assert g.n_markings == 32768  # 0..32767 humans at ws, each one marking
    rep = check_safety(net, limit=10**6)
    assert rep.safe is False and rep.truncated and rep.overflow
    assert [t for t, _ in rep.counterexample or []] == ["arrive", "arrive"]
    assert rep.as_dict()["overflow"] == rep.overflow
    # without a violation the verdict is UNKNOWN, and says why
    quiet = PetriNet(["ws"], ["arrive"], [("arrive", "ws", 1)], [], {}, {})
    rep = check_safety(quiet, limit=10**6)
    assert rep.safe is None and "int16 token bound" in rep.message


def test_a_firing_the_supervisor_disables_is_no_overflow() -> None:
    """The one firing that would pass 32767 humans also breaks Rule 5 (hand count: two
    or more humans with the UAS), so under the supervisor it never happens and the
    supervised net is explored completely; unsupervised, it is the overflow."""
    net = PetriNet(["ws"], ["arrive"], [("arrive", "ws", 32767)], [], {"ws": 1}, {"ws": 1})
    g = explore(net, limit=100, supervised=True)
    assert (g.n_markings, g.truncated, g.overflow) == (1, False, "")
    assert explore(net, limit=100, on_overflow="stop").overflow
