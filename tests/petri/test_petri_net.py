"""PetriNet construction, derived sets (Defs. 1-5), constructs and firing Rules 1-5."""

from __future__ import annotations

import numpy as np
import pytest
from petri_test_nets import R_H_PAPER, build_paper_net

from uascollab.errors import PetriNetError, RuleViolation
from uascollab.petri import Kind, Marking, PetriNet, rule5_mask

# ---------------------------------------------------------------- construction


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"places": ["a", "a"]}, "duplicate node id 'a'"),
        ({"transitions": ["a"]}, "duplicate node id 'a'"),
        ({"places": ["a", ""]}, "non-empty"),
        ({"human_arcs": [("a", "zz", 1)]}, "unknown node 'zz'"),
        ({"human_arcs": [("a", "b", 1)]}, "joins two places"),
        ({"uas_arcs": [("t", "t", 1)]}, "joins two transitions"),
        ({"human_arcs": [("a", "t", 0)]}, "weight 0"),
        ({"human_arcs": [("a", "t", 1.5)]}, "weight 1.5"),
        ({"human_arcs": [("a", "t", 1), ("a", "t", 2)]}, "given twice"),
        ({"human_arcs": [("a", "t")]}, "must be"),
        ({"marking_human": {"a": -1}}, "never negative"),
        ({"marking_uas": {"q": 1}}, "unknown place 'q'"),
        ({"marking_human": {"a": 1.0}}, "integer"),
    ],
)
def test_construction_errors(kwargs: dict, match: str) -> None:
    base: dict = {
        "places": ["a", "b"],
        "transitions": ["t"],
        "human_arcs": [],
        "uas_arcs": [],
        "marking_human": {},
        "marking_uas": {},
    }
    base.update(kwargs)
    with pytest.raises(PetriNetError, match=match):
        PetriNet(**base)


def test_incidence_matrices_per_kind() -> None:
    net = PetriNet(
        ["a", "b"],
        ["t", "s"],
        [("a", "t", 2), ("t", "b", 1)],
        [("b", "s", 1), ("s", "a", 3)],
        {"a": 2},
        {"b": 1},
    )
    np.testing.assert_array_equal(net.pre(Kind.HUMAN), [[2, 0], [0, 0]])
    np.testing.assert_array_equal(net.post(Kind.HUMAN), [[0, 0], [1, 0]])
    np.testing.assert_array_equal(net.incidence(Kind.UAS), [[0, 3], [0, -1]])
    assert sorted(net.arcs(Kind.UAS)) == [("b", "s", 1), ("s", "a", 3)]


# ---------------------------------------------------------------- derived sets


def test_paper_net_derived_sets(paper_net: PetriNet) -> None:
    for p, expected in R_H_PAPER.items():
        assert paper_net.R_H(p) == expected
        assert set(paper_net.N_H(p)) == {f"h{p}_{q}" for q in expected}
        assert paper_net.R_U(p) == ()
    assert paper_net.R_U("21") == ("22",)
    # Def. 2 read as out-neighbours: transitions leaving 22 for a UAS, not entering it.
    assert set(paper_net.N_U("22")) == {"c22u", "u22_28"}
    assert paper_net.R_U("22") == ("28",)  # the cyclic arc c22u is in E', not in R_U
    assert paper_net.R_H("14") == ("22",)  # c14 is cyclic, h14_22 leads on
    assert paper_net.R_H("23") == ("24", "25")
    assert paper_net.R_H("27") == ()
    assert set(paper_net.cyclic_arcs(Kind.HUMAN)) == {(str(q), f"c{q}") for q in range(6, 21)}
    assert paper_net.cyclic_arcs(Kind.UAS) == (("22", "c22u"),)


def test_transition_to(paper_net: PetriNet) -> None:
    assert paper_net.transition_to("4", "14", Kind.HUMAN) == "h4_14"
    assert paper_net.transition_to("21", "22", "uas") == "u21_22"
    with pytest.raises(PetriNetError, match=r"no human transition leads from place '1' to"):
        paper_net.transition_to("1", "7", Kind.HUMAN)
    with pytest.raises(PetriNetError, match="no uas transition"):
        paper_net.transition_to("14", "22", Kind.UAS)


def test_paper_constructs(paper_net: PetriNet) -> None:
    cons = paper_net.constructs()
    names = {c.name for c in cons}
    assert names == {"cyclic", "sequential", "conflict", "dependency", "concurrency"}
    conflicts = {c.places[0]: c for c in cons if c.name == "conflict"}
    assert set(conflicts) == set(R_H_PAPER)
    for p, targets in R_H_PAPER.items():
        assert conflicts[p].places[1:] == targets
        assert conflicts[p].kinds == (Kind.HUMAN,)
    deps = {c.transitions[0]: c.places for c in cons if c.name == "dependency"}
    assert deps == {"d16_17": ("16", "17", "23"), "j24_25": ("24", "25", "26")}
    conc = [c for c in cons if c.name == "concurrency"]
    assert [(c.transitions, c.places) for c in conc] == [(("f23",), ("23", "24", "25"))]
    seq = {c.transitions[0] for c in cons if c.name == "sequential"}
    ring = {"u22_28", "u33_22"} | {f"u{i}_{i + 1}" for i in range(28, 33)}
    assert seq == {"h14_22", "h20_22", "h26_27", "u21_22"} | ring
    cyclic = [c for c in cons if c.name == "cyclic"]
    assert len(cyclic) == 16  # c6..c20 and c22u


def test_conflict_needs_two_targets_and_concurrency_one_kind() -> None:
    """Section II's conflict is |R_H(p)| > 1: two transitions from p to one q are one
    possible target (sequential), not a conflict; concurrency is one co-worker starting
    several tasks, so a human output and a UAS output of one transition are not one."""
    def net(places: list[str], ts: list[str], human: list[tuple[str, str, int]],
            uas: list[tuple[str, str, int]] | None = None) -> PetriNet:
        return PetriNet(places, ts, human, uas or [], {}, {})

    same_target = net(["p", "q"], ["t1", "t2"],
                      [("p", "t1", 1), ("t1", "q", 1), ("p", "t2", 1), ("t2", "q", 1)])
    cons = same_target.constructs()
    assert [c.name for c in cons] == ["sequential"]
    assert (cons[0].places, cons[0].transitions) == (("p", "q"), ("t1", "t2"))
    two_targets = net(["p", "q", "r"], ["t1", "t2"],
                      [("p", "t1", 1), ("t1", "q", 1), ("p", "t2", 1), ("t2", "r", 1)])
    (conflict,) = two_targets.constructs()
    assert (conflict.name, conflict.places) == ("conflict", ("p", "q", "r"))
    mixed = net(["p", "q", "r", "s"], ["t"], [("p", "t", 1), ("t", "q", 1)],
                [("r", "t", 1), ("t", "s", 1)])
    assert {c.name for c in mixed.constructs()} == {"dependency"}
    fork = net(["p", "q", "r", "s"], ["t"], [("p", "t", 1), ("t", "q", 1), ("t", "r", 1)],
               [("t", "s", 1)])
    conc = [c for c in fork.constructs() if c.name == "concurrency"]
    assert [c.kinds for c in conc] == [(Kind.HUMAN,)]


# ---------------------------------------------------------------- firing


def test_rule1_marking_never_negative() -> None:
    with pytest.raises(RuleViolation, match="Rule 1"):
        Marking([0, -1], [0, 0])


def test_rule2_rule3_messages(paper_net: PetriNet) -> None:
    m0 = paper_net.initial_marking
    with pytest.raises(RuleViolation, match=r"Rule 2: transition 'h14_22'.*place '14'.*M_H=0"):
        paper_net.fire(m0, "h14_22", Kind.HUMAN)
    with pytest.raises(RuleViolation, match=r"Rule 3: transition 'u22_28'.*place '22'.*M_U=0"):
        paper_net.fire(m0, "u22_28", Kind.UAS)
    with pytest.raises(RuleViolation, match=r"Rule 3: transition 'h1_6' has no uas arcs"):
        paper_net.fire(m0, "h1_6", Kind.UAS)
    with pytest.raises(PetriNetError, match="unknown transition 'nope'"):
        paper_net.fire(m0, "nope", Kind.HUMAN)


def test_firing_moves_only_its_kind(paper_net: PetriNet) -> None:
    m = paper_net.fire(paper_net.initial_marking, "u21_22", Kind.UAS)
    assert m.as_dict(paper_net.places)["uas"] == {"22": 1}
    assert m.human.tolist() == paper_net.initial_marking.human.tolist()
    m2 = paper_net.fire(m, "h1_6", "human")
    assert m2.as_dict(paper_net.places)["human"] == {"6": 1, "2": 1, "3": 1, "4": 1, "5": 1}
    # a cyclic transition leaves the marking unchanged
    assert paper_net.fire(m2, "c6", Kind.HUMAN) == m2


def _dependency_net() -> PetriNet:
    # d joins a and b into c with human arcs; the UAS arcs make b reachable by a UAS.
    return PetriNet(
        ["a", "b", "c", "s"],
        ["d", "fly"],
        [("a", "d", 1), ("b", "d", 1), ("d", "c", 1)],
        [("s", "fly", 1), ("fly", "b", 1)],
        {"a": 1},
        {"s": 1},
    )


def test_rule4_dependency_either_kind() -> None:
    net = _dependency_net()
    assert net.is_dependency("d") and not net.is_dependency("fly")
    m0 = net.initial_marking
    with pytest.raises(RuleViolation, match=r"Rule 4: dependency transition 'd'.*place 'b'"):
        net.fire(m0, "d", Kind.HUMAN)
    m1 = net.fire(m0, "fly", Kind.UAS)  # the UAS brings the input to b
    assert ("d", Kind.HUMAN) in net.enabled(m1)
    m2 = net.fire(m1, "d", Kind.HUMAN)
    # human from a and UAS from b consumed; the human carries on to c
    assert m2.as_dict(net.places) == {"human": {"c": 1}, "uas": {}}


def test_rule4_needs_own_kind_among_inputs() -> None:
    net = PetriNet(
        ["a", "b", "c"],
        ["d"],
        [("a", "d", 1), ("b", "d", 1), ("d", "c", 1)],
        [],
        {},
        {"a": 1, "b": 1},
    )
    with pytest.raises(RuleViolation, match=r"Rule 4: .*needs a human co-worker"):
        net.fire(net.initial_marking, "d", Kind.HUMAN)


def test_enabled_agrees_with_fire(paper_net: PetriNet) -> None:
    m = paper_net.initial_marking
    rng = np.random.default_rng(3)
    for _ in range(12):
        enabled = set(paper_net.enabled(m))
        for t in paper_net.transitions:
            for kind in Kind:
                if (t, kind) in enabled:
                    paper_net.fire(m, t, kind)
                else:
                    with pytest.raises(RuleViolation):
                        paper_net.fire(m, t, kind)
        choices = sorted(enabled)
        if not choices:
            break
        t, kind = choices[int(rng.integers(len(choices)))]
        m = paper_net.fire(m, t, kind)


# ---------------------------------------------------------------- Rule 5


@pytest.mark.parametrize(
    ("h", "u", "bad"),
    [(5, 0, False), (1, 1, False), (2, 1, True), (0, 2, False), (0, 3, True), (1, 2, True)],
)
def test_rule5_regulations(h: int, u: int, bad: bool) -> None:
    # Regulation 1: any humans without a UAS; 2: UAS + humans <= 2; 3: at most 2 UAS alone.
    assert bool(rule5_mask(np.array([h]), np.array([u]))[0]) is bad


def test_supervisor_blocks_only_the_violating_firing(paper_net: PetriNet) -> None:
    net = paper_net
    m = net.initial_marking
    for t, k in [("u21_22", "uas"), ("h5_20", "human"), ("h20_22", "human"), ("h4_14", "human")]:
        m = net.fire(m, t, k, supervised=True)
    assert net.rule5_ok(m)
    assert net.would_violate_rule5(m, "h14_22", Kind.HUMAN)
    assert not net.would_violate_rule5(m, "u22_28", Kind.UAS)
    assert ("h14_22", Kind.HUMAN) in net.enabled(m)
    assert ("h14_22", Kind.HUMAN) not in net.enabled(m, supervised=True)
    assert set(net.enabled(m)) - set(net.enabled(m, supervised=True)) == {("h14_22", Kind.HUMAN)}
    with pytest.raises(RuleViolation, match=r"Rule 5: firing 'h14_22'.*M_H=2, M_U=1 at place '22'"):
        net.fire(m, "h14_22", Kind.HUMAN, supervised=True)
    bad = net.fire(m, "h14_22", Kind.HUMAN)  # unsupervised, the violation happens
    assert net.rule5_violations(bad) == ["22"]
    # the UAS leaving 22 is allowed and then the human may enter
    m2 = net.fire(m, "u22_28", Kind.UAS, supervised=True)
    assert net.rule5_ok(net.fire(m2, "h14_22", Kind.HUMAN, supervised=True))
    with pytest.raises(RuleViolation, match="Rule 2"):
        net.would_violate_rule5(net.initial_marking, "h14_22", Kind.HUMAN)


def test_marking_from_mappings_and_equality() -> None:
    net = build_paper_net()
    m = net.marking(human={"1": 1, "2": 1, "3": 1, "4": 1, "5": 1}, uas={"21": 1})
    assert m == net.initial_marking and hash(m) == hash(net.initial_marking)
    with pytest.raises(RuleViolation, match="unknown place 'x'"):
        net.marking(human={"x": 1})
    with pytest.raises(PetriNetError, match="does not fit"):
        net.enabled(Marking([1], [0]))
