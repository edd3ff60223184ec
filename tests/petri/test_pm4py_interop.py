"""PNML interoperability with pm4py, the process-mining library (not written here).

Both directions are measured against pm4py's own objects and results:

* our export read by pm4py (``pm4py.read_pnml``): the same places, transitions, arcs
  with weights, initial and final markings (totals ``M_H + M_U``, ``W_H + W_U``), and
  pm4py's reachable markings equal ours on the one-kind nets;
* files pm4py writes (``pm4py.write_pnml`` of nets built with its API, discovered by
  its inductive, alpha and heuristics miners from a small event log, and random nets
  drawn by hypothesis) read by ours: the same structure, the same reachable markings
  as pm4py's reachability (``marking_flow_petri``, the marking graph
  ``construct_reachability_graph`` is built from), and the same enabled transitions
  and successors along random firing sequences (pm4py's ``semantics``);
* the round trip pm4py -> ours -> our export -> pm4py.

What pm4py reads differently is documented in docs/petri.md ("pm4py") and pinned here:
inhibitor arcs of weight above 1, several final markings, the kinds, extended arcs.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from petri_test_nets import build_dining_philosophers, build_paper_net, build_token_ring

from extras import needs_pm4py
from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import ExtendedArc, Kind, PetriNet, explore, read_pnml, write_pnml

pm4py = needs_pm4py()

import pandas as pd  # noqa: E402  (a dependency of pm4py)
from pm4py.objects.petri_net import semantics as classic  # noqa: E402
from pm4py.objects.petri_net.exporter.variants import pnml as pm4py_pnml_out  # noqa: E402
from pm4py.objects.petri_net.importer.variants import pnml as pm4py_pnml_in  # noqa: E402
from pm4py.objects.petri_net.inhibitor_reset import semantics as inhibitor_reset  # noqa: E402
from pm4py.objects.petri_net.obj import (  # noqa: E402
    InhibitorNet,
    Marking,
    ResetInhibitorNet,
    ResetNet,
)
from pm4py.objects.petri_net.obj import PetriNet as PmNet  # noqa: E402
from pm4py.objects.petri_net.utils.petri_utils import add_arc_from_to  # noqa: E402
from pm4py.objects.petri_net.utils.reachability_graph import (  # noqa: E402
    construct_reachability_graph,
    marking_flow_petri,
)
from pm4py.util import constants as pm4py_constants  # noqa: E402

#: XML 1.0's white space, which a reader strips from either end of a name.
XML_SPACE = " \t\r\n"

#: A marking as a comparable value: ``{place id: tokens}`` without the empty places.
Counts = frozenset[tuple[str, int]]


# ---------------------------------------------------------------- pm4py's side
def pm4py_read(path: Path) -> tuple[Any, Marking, Marking | None]:
    """``pm4py.read_pnml`` without its warning about a missing final marking."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pm4py.read_pnml(str(path))


def pm4py_semantics(net: Any) -> Any:
    """pm4py's semantics for ``net``: inhibitor/reset arcs need ``InhibitorResetSemantics``
    (its default ``ClassicSemantics`` fires an inhibitor arc as an input arc)."""
    if isinstance(net, InhibitorNet | ResetNet):
        return inhibitor_reset.InhibitorResetSemantics()
    return classic.ClassicSemantics()


def pm4py_reachable(net: Any, initial: Marking, names: dict[Any, str]) -> set[Counts]:
    """pm4py's reachable markings, with places named by ``names``."""
    incoming, _, _ = marking_flow_petri(
        net, initial, parameters={"petri_semantics": pm4py_semantics(net)}
    )
    graph = construct_reachability_graph(
        net, initial, parameters={"petri_semantics": pm4py_semantics(net)}
    )
    assert len(graph.states) == len(incoming)  # the marking graph pm4py builds from them
    return {pm4py_counts(m, names) for m in incoming}


def pm4py_counts(marking: Marking, names: dict[Any, str]) -> Counts:
    """A pm4py marking with its places named by ``names``."""
    return frozenset((names[p], int(n)) for p, n in marking.items() if n)


def written_names(net: Any) -> dict[Any, str]:
    """Our id of each pm4py place and transition, by the import rule of docs/petri.md.

    pm4py writes a place's name (its ``place_name_tag`` property or its ``name``) and a
    transition's label (its ``name`` when silent) as ``<name><text>``, and ``name`` as
    the PNML id. We take the names (XML white space stripped) when they are all
    non-empty and unique, the ids otherwise.
    """
    nodes: dict[Any, tuple[str, str]] = {}
    for p in net.places:
        nodes[p] = (p.name, p.properties.get(pm4py_constants.PLACE_NAME_TAG, p.name))
    for t in net.transitions:
        nodes[t] = (t.name, t.label if t.label is not None else t.name)
    shown = {node: text.strip(XML_SPACE) for node, (_, text) in nodes.items()}
    named = all(shown.values()) and len(set(shown.values())) == len(shown)
    return {node: shown[node] if named else ident for node, (ident, _) in nodes.items()}


def pm4py_arcs(net: Any, names: dict[Any, str]) -> tuple[set[tuple[str, str, int]], set]:
    """Ordinary arcs ``(source, target, weight)`` and extended ``(type, place, t, w)``."""
    ordinary, extended = set(), set()
    for a in net.arcs:
        ends = (names[a.source], names[a.target])
        if isinstance(a, InhibitorNet.InhibitorArc):
            extended.add(("inhibitor", *ends, a.weight))
        elif isinstance(a, ResetNet.ResetArc):
            extended.add(("reset", *ends, a.weight))
        else:
            ordinary.add((*ends, a.weight))
    return ordinary, extended


# ---------------------------------------------------------------- our side
def our_reachable(net: PetriNet) -> set[Counts]:
    """Our reachable markings; the nets compared with pm4py hold human tokens only."""
    states = explore(net).states
    n = net.n_places
    assert not states[:, n:].any()
    return {frozenset((net.places[i], int(row[i])) for i in range(n) if row[i]) for row in states}


def totals(net: PetriNet, marking: Any) -> Counts:
    """Our marking as another tool sees it: ``M_H + M_U`` per place."""
    return frozenset(
        (p, int(marking.human[i] + marking.uas[i]))
        for i, p in enumerate(net.places)
        if marking.human[i] + marking.uas[i]
    )


def summed_arcs(net: PetriNet) -> set[tuple[str, str, int]]:
    """The arcs another tool sees in our export: one per pair, weight ``W_H + W_U``."""
    weight: dict[tuple[str, str], int] = {}
    for kind in (Kind.HUMAN, Kind.UAS):
        for s, d, w in net.arcs(kind):
            weight[(s, d)] = weight.get((s, d), 0) + w
    return {(s, d, w) for (s, d), w in weight.items()}


def assert_same_structure(ours: PetriNet, theirs: Any, im: Marking, fm: Marking | None) -> None:
    """pm4py's net (with ``names``) and ours: nodes, arcs, weights, markings."""
    names = written_names(theirs)
    assert set(ours.places) == {names[p] for p in theirs.places}
    assert set(ours.transitions) == {names[t] for t in theirs.transitions}
    ordinary, extended = pm4py_arcs(theirs, names)
    assert set(ours.arcs(Kind.HUMAN)) == ordinary and not ours.arcs(Kind.UAS)
    assert {(a.type, a.place, a.transition, a.weight) for a in ours.extended_arcs} == extended
    assert totals(ours, ours.initial_marking) == pm4py_counts(im, names)
    if fm is None or not fm:
        assert ours.final_markings == ()
    else:
        assert [totals(ours, m) for m in ours.final_markings] == [pm4py_counts(fm, names)]


def assert_same_firing(
    ours: PetriNet, theirs: Any, im: Marking, seed: int, runs: int = 4, steps: int = 12
) -> int:
    """Random firing sequences: the same enabled transitions and successors at every
    step, pm4py's ``semantics.enabled_transitions``/``execute`` against ours. Returns
    the number of steps compared.

    A transition without arcs is always enabled for pm4py (and changes nothing); we
    never enable it, since no co-worker has an arc at it (docs/petri.md, "pm4py").
    """
    names = written_names(theirs)
    semantics = pm4py_semantics(theirs)
    isolated = {t for t in theirs.transitions if not t.in_arcs and not t.out_arcs}
    rng = random.Random(seed)
    compared = 0
    for _ in range(runs):
        m_theirs, m_ours = Marking(im), ours.initial_marking
        for _ in range(steps):
            enabled_theirs = {names[t]: t for t in semantics.enabled_transitions(theirs, m_theirs)
                              if t not in isolated}
            enabled_ours = ours.enabled(m_ours)
            assert all(k is Kind.HUMAN for _, k in enabled_ours)
            assert {t for t, _ in enabled_ours} == set(enabled_theirs)
            compared += 1
            if not enabled_ours:
                break
            name = rng.choice(sorted(enabled_theirs))
            m_theirs = semantics.execute(enabled_theirs[name], theirs, m_theirs)
            m_ours = ours.fire(m_ours, name, Kind.HUMAN)
            assert totals(ours, m_ours) == pm4py_counts(m_theirs, names)
    return compared


# ---------------------------------------------------------------- nets
def _scenario_net(name: str) -> PetriNet:
    from uascollab.scenario import load_any

    return load_any(name).petri_net()


def _weighted_two_kind() -> PetriNet:
    """Arcs of both kinds on one pair (weights summed), weights 2-3, extended arcs and
    one final marking."""
    return PetriNet(
        ["a", "b", "c"],
        ["go", "fly"],
        [("a", "go", 2), ("go", "b", 3), ("c", "fly", 1)],
        [("a", "go", 1), ("b", "fly", 2), ("fly", "c", 1)],
        {"a": 4},
        {"a": 1, "b": 2},
        extended_arcs=[ExtendedArc("inhibitor", "c", "go", 2, Kind.HUMAN),
                       ExtendedArc("reset", "b", "fly", 1, Kind.UAS)],
        final_markings=[({"b": 3}, {"c": 1})],
        name="weighted",
    )


EXPORTED: dict[str, Callable[[], PetriNet]] = {
    "paper": build_paper_net,
    "philosophers-4": lambda: build_dining_philosophers(4),
    "uas-ring": lambda: build_token_ring(5, 2, "uas"),
    "scenario-warehouse": lambda: _scenario_net("warehouse"),
    "scenario-warehouse-fleet": lambda: _scenario_net("warehouse-fleet"),
    "scenario-paper-fleet": lambda: _scenario_net("paper-fleet"),
    "weighted-two-kind": _weighted_two_kind,
}


# ---------------------------------------------------------------- 1. our export -> pm4py
@pytest.mark.parametrize("name", sorted(EXPORTED))
def test_pm4py_reads_our_export(name: str, tmp_path: Path) -> None:
    net = EXPORTED[name]()
    path = tmp_path / "ours.pnml"
    write_pnml(net, path)
    theirs, im, fm = pm4py_read(path)
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in theirs.places}
    by_name |= {t: t.label for t in theirs.transitions}
    assert sorted(by_name[p] for p in theirs.places) == sorted(net.places)
    assert sorted(by_name[t] for t in theirs.transitions) == sorted(net.transitions)
    assert all(t.label is not None for t in theirs.transitions)  # all visible
    ordinary, extended = pm4py_arcs(theirs, by_name)
    assert ordinary == summed_arcs(net)
    assert not extended and type(theirs) is PmNet  # extended arcs are ours only
    assert pm4py_counts(im, by_name) == totals(net, net.initial_marking)
    if net.final_markings:  # pm4py saw none (None) before <finalmarkings> was written
        assert fm is not None
        assert [pm4py_counts(fm, by_name)] == [totals(net, m) for m in net.final_markings]
    else:
        assert fm is None


@pytest.mark.parametrize(
    "name", ["philosophers-4", "uas-ring", "scenario-warehouse", "scenario-warehouse-fleet"]
)
def test_pm4py_reaches_our_markings_on_one_kind_exports(name: str, tmp_path: Path) -> None:
    """No place has arcs of both kinds: pm4py's plain net reaches what we reach."""
    net = EXPORTED[name]()
    write_pnml(net, tmp_path / "ours.pnml")
    theirs, im, _ = pm4py_read(tmp_path / "ours.pnml")
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in theirs.places}
    states = explore(net).states
    n = net.n_places
    ours = {frozenset((net.places[i], int(r[i] + r[n + i])) for i in range(n) if r[i] + r[n + i])
            for r in states}
    assert pm4py_reachable(theirs, im, by_name) == ours


def test_pm4py_counts_the_summed_net_of_a_two_kind_export(tmp_path: Path) -> None:
    """A place with arcs of both kinds: pm4py's tokens take either kind's transitions.

    A human ring and a UAS ring share place x: we reach 4 markings (each co-worker on
    its own ring), pm4py the 6 placements of two anonymous tokens on h, x and u, as our
    explorer does on the one-kind net with the summed arcs.
    """
    net = PetriNet(
        ["h", "x", "u"], ["h_x", "x_h", "u_x", "x_u"],
        [("h", "h_x", 1), ("h_x", "x", 1), ("x", "x_h", 1), ("x_h", "h", 1)],
        [("u", "u_x", 1), ("u_x", "x", 1), ("x", "x_u", 1), ("x_u", "u", 1)],
        {"h": 1}, {"u": 1},
    )
    write_pnml(net, tmp_path / "ours.pnml")
    theirs, im, _ = pm4py_read(tmp_path / "ours.pnml")
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in theirs.places}
    summed = PetriNet(net.places, net.transitions, sorted(summed_arcs(net)), [],
                      {"h": 1, "u": 1}, {})
    assert explore(net).states.shape[0] == 4
    assert pm4py_reachable(theirs, im, by_name) == our_reachable(summed)
    assert len(our_reachable(summed)) == 6


def test_several_final_markings_pm4py_merges(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """pm4py keeps one final marking: it merges the <marking>s of <finalmarkings>
    (each place with its count in the last marking naming it); export says so."""
    net = PetriNet(["a", "b", "c"], ["t"], [("a", "t", 1), ("t", "b", 1)], [], {"a": 1}, {},
                   final_markings=[({"b": 1, "c": 1}, {}), ({"a": 1, "b": 2}, {})])
    path = tmp_path / "ours.pnml"
    assert main(["petri", "export", _written(net, tmp_path / "in.pnml"), "-o", str(path)]) == 0
    assert "the net has 2 final markings: pm4py reads a single one" in capsys.readouterr().err
    theirs, _, fm = pm4py_read(path)
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in theirs.places}
    assert pm4py_counts(fm, by_name) == {("a", 1), ("b", 2), ("c", 1)}
    assert read_pnml(path).final_markings == net.final_markings  # ours keeps both


def _written(net: PetriNet, path: Path) -> str:
    write_pnml(net, path)
    return str(path)


# ---------------------------------------------------------------- 2. pm4py's files -> ours
TRACES = ["abcd", "acbd", "abce", "aed", "abcbcd", "acd"]


def event_log() -> pd.DataFrame:
    """A small synthetic event log: 12 cases over activities a-e, with a b/c loop."""
    start = pd.Timestamp("2026-01-05 08:00")
    rows = [
        {"case:concept:name": f"case{i}", "concept:name": activity,
         "time:timestamp": start + pd.Timedelta(minutes=60 * i + 5 * j)}
        for i, trace in enumerate(TRACES * 2)
        for j, activity in enumerate(trace)
    ]
    return pd.DataFrame(rows)


MINERS = {
    "inductive": lambda log: pm4py.discover_petri_net_inductive(log),
    "alpha": lambda log: pm4py.discover_petri_net_alpha(log),
    "heuristics": lambda log: pm4py.discover_petri_net_heuristics(log),
}


@pytest.mark.parametrize("miner", sorted(MINERS))
def test_discovered_nets_read_as_pm4py_sees_them(miner: str, tmp_path: Path) -> None:
    theirs, im, fm = MINERS[miner](event_log())
    path = tmp_path / f"{miner}.pnml"
    pm4py.write_pnml(theirs, im, fm, str(path))
    ours = read_pnml(path)
    assert_same_structure(ours, theirs, im, fm)
    names = written_names(theirs)
    reach = pm4py_reachable(theirs, im, names)
    assert our_reachable(ours) == reach and len(reach) > 5
    assert assert_same_firing(ours, theirs, im, seed=len(miner)) > 10
    if miner == "inductive":  # silent transitions: skip_*, tau*
        assert any(t.label is None for t in theirs.transitions)
        assert {names[t] for t in theirs.transitions if t.label is None} < set(ours.transitions)


def test_cli_check_and_export_of_a_discovered_net(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``petri check`` counts pm4py's markings; ``petri export`` gives pm4py its net back."""
    theirs, im, fm = pm4py.discover_petri_net_inductive(event_log())
    path = tmp_path / "inductive.pnml"
    pm4py.write_pnml(theirs, im, fm, str(path))
    names = written_names(theirs)
    reach = pm4py_reachable(theirs, im, names)
    assert main(["petri", "check", str(path), "--json"]) == 0  # humans only: safe
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["n_markings"] == len(reach)
    (final,) = doc["final_markings"]
    assert final["reachable"] is (pm4py_counts(fm, names) in reach) is True
    out = tmp_path / "ours.pnml"
    assert main(["petri", "export", str(path), "-o", str(out)]) == 0
    back, im2, fm2 = pm4py_read(out)
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in back.places}
    by_name |= {t: t.label for t in back.transitions}
    assert pm4py_arcs(back, by_name) == pm4py_arcs(theirs, names)
    assert pm4py_counts(im2, by_name) == pm4py_counts(im, names)
    assert fm2 is not None and pm4py_counts(fm2, by_name) == pm4py_counts(fm, names)
    assert pm4py_reachable(back, im2, by_name) == reach
    # silence does not survive: our nets have no labels, so the export labels every
    # transition with its id and pm4py reads them back as visible
    assert all(t.label is not None for t in back.transitions)


def _api_net(net_class: type = PmNet, *, prom5: bool = False) -> tuple[Any, Marking, Marking]:
    """A pm4py net built with its API: weights, a silent transition, a repeated label."""
    net = net_class("api net")
    places = {n: PmNet.Place(n) for n in ("start", "left", "right", "done", "bin")}
    trans = {
        "split": PmNet.Transition("split", "register"),
        "tau": PmNet.Transition("tau_1", None),
        "l": PmNet.Transition("l", "check"),
        "r": PmNet.Transition("r", "check"),  # the same label twice: ids are used
        "join": PmNet.Transition("join", "close"),
    }
    net.places.update(places.values())
    net.transitions.update(trans.values())
    for s, d, w in [("start", "split", 1), ("split", "left", 2), ("split", "right", 1),
                    ("left", "l", 2), ("right", "r", 1), ("l", "done", 1), ("r", "done", 1),
                    ("done", "join", 2), ("join", "bin", 3), ("bin", "tau", 3),
                    ("tau", "start", 1)]:
        ends = [places.get(s) or trans[s], places.get(d) or trans[d]]
        add_arc_from_to(ends[0], ends[1], net, weight=w)
    return net, Marking({places["start"]: 2}), Marking({places["bin"]: 6})


@pytest.mark.parametrize("final", [True, False])
@pytest.mark.parametrize("prom5", [False, True])
def test_api_net_with_weights_and_silent_transitions(
    final: bool, prom5: bool, tmp_path: Path
) -> None:
    theirs, im, fm = _api_net()
    fm = fm if final else Marking()
    path = tmp_path / "api.pnml"
    pm4py_pnml_out.export_net(theirs, im, str(path), final_marking=fm, export_prom5=prom5)
    ours = read_pnml(path)
    assert "check" not in ours.transitions and {"l", "r", "tau_1"} < set(ours.transitions)
    assert_same_structure(ours, theirs, im, fm)
    assert our_reachable(ours) == pm4py_reachable(theirs, im, written_names(theirs))
    assert assert_same_firing(ours, theirs, im, seed=3) > 10


def _inhibitor_reset_net(inhibitor_weight: int) -> tuple[Any, Marking]:
    """A producer that an inhibitor arc stops at ``inhibitor_weight`` items, a reset."""
    net = ResetInhibitorNet("ir")
    idle, items, ready = PmNet.Place("idle"), PmNet.Place("items"), PmNet.Place("ready")
    make, clear, arm = (PmNet.Transition(n, n) for n in ("make", "clear", "arm"))
    net.places.update({idle, items, ready})
    net.transitions.update({make, clear, arm})
    add_arc_from_to(idle, make, net)
    add_arc_from_to(make, idle, net)
    add_arc_from_to(make, items, net)
    add_arc_from_to(items, make, net, weight=inhibitor_weight, type="inhibitor")
    add_arc_from_to(idle, arm, net)
    add_arc_from_to(arm, ready, net)
    add_arc_from_to(ready, clear, net)
    add_arc_from_to(items, clear, net, type="reset")
    add_arc_from_to(clear, idle, net)
    return net, Marking({idle: 1})


def test_inhibitor_and_reset_arcs_pm4py_writes(tmp_path: Path) -> None:
    theirs, im = _inhibitor_reset_net(1)
    path = tmp_path / "ir.pnml"
    pm4py.write_pnml(theirs, im, Marking(), str(path))
    ours = read_pnml(path)
    assert_same_structure(ours, theirs, im, None)
    reach = pm4py_reachable(theirs, im, written_names(theirs))
    assert our_reachable(ours) == reach and len(reach) == 4
    assert assert_same_firing(ours, theirs, im, seed=1) > 10


def test_inhibitor_weight_above_one_pm4py_fires_as_weight_one(tmp_path: Path) -> None:
    """pm4py writes an inhibitor arc's weight, and its semantics tests ``M(p) > 0``
    whatever the weight; we read the weight as written (``M(p) < w``, the textbook
    rule, as TAPAAL and PIPE): the producer makes 3 items before it stops, not 1."""
    theirs, im = _inhibitor_reset_net(3)
    path = tmp_path / "ir3.pnml"
    pm4py.write_pnml(theirs, im, Marking(), str(path))
    ours = read_pnml(path)
    assert ExtendedArc("inhibitor", "items", "make", 3, Kind.HUMAN) in ours.extended_arcs
    names = written_names(theirs)
    as_pm4py_fires = pm4py_reachable(theirs, im, names)
    weight_one, im1 = _inhibitor_reset_net(1)
    assert as_pm4py_fires == pm4py_reachable(weight_one, im1, written_names(weight_one))
    textbook = {frozenset({("idle", 1)} | ({("items", k)} if k else set())) for k in range(4)}
    textbook |= {frozenset({("ready", 1)} | ({("items", k)} if k else set())) for k in range(4)}
    assert our_reachable(ours) == textbook and len(as_pm4py_fires) == 4


def test_a_transition_without_arcs_pm4py_enables_we_do_not() -> None:
    """pm4py (the textbook rule: an empty preset) enables a transition without arcs at
    every marking, and firing it changes nothing; our firings are a co-worker's, and no
    co-worker has an arc at it, so it is never enabled. The markings are the same."""
    theirs = PmNet("idle")
    p, busy, idle = PmNet.Place("p"), PmNet.Transition("busy", "busy"), PmNet.Transition("i", "i")
    theirs.places.add(p)
    theirs.transitions.update({busy, idle})
    add_arc_from_to(p, busy, theirs)
    im = Marking({p: 1})
    ours = read_pnml(pm4py_pnml_out.export_petri_as_string(theirs, im).decode())
    assert {t.label for t in classic.enabled_transitions(theirs, im)} == {"busy", "i"}
    assert classic.execute(idle, theirs, im) == im
    assert ours.enabled(ours.initial_marking) == [("busy", Kind.HUMAN)]
    assert our_reachable(ours) == pm4py_reachable(theirs, im, written_names(theirs))


def test_reset_and_input_arc_on_one_place_as_pm4py_reachability_fires_it() -> None:
    """An input arc and a reset arc from one place to one transition: we take the
    input's tokens, then empty the place (0 left), as pm4py's reachability does
    (``weak_execute``). pm4py's ``execute`` may reset first and then subtract, leaving
    -1 tokens, depending on the order of a set of arcs (a flaky hypothesis example)."""
    theirs = ResetNet("reset and input")
    p, q, t = PmNet.Place("p"), PmNet.Place("q"), PmNet.Transition("t", "t")
    theirs.places.update({p, q})
    theirs.transitions.add(t)
    add_arc_from_to(p, t, theirs)
    add_arc_from_to(p, t, theirs, type="reset")
    add_arc_from_to(t, q, theirs)
    im = Marking({p: 3})
    ours = read_pnml(pm4py_pnml_out.export_petri_as_string(theirs, im).decode())
    after = ours.fire(ours.initial_marking, "t", Kind.HUMAN)
    reach = pm4py_reachable(theirs, im, written_names(theirs))
    by_name = {p: "p", q: "q"}
    assert totals(ours, after) == pm4py_counts(inhibitor_reset.weak_execute(t, im), by_name)
    assert our_reachable(ours) == reach == {frozenset({("p", 3)}), frozenset({("q", 1)})}
    assert inhibitor_reset.execute(t, theirs, im) in (Marking({q: 1}), Marking({p: -1, q: 1}))


def test_pm4py_files_we_refuse_exit_2_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """pm4py reads these files; they break ISO/IEC 15909-2 or are ambiguous, and we
    refuse them with one line naming the file and what collides (exit 2)."""
    def net_with(place: str, transition: str, net_name: str = "n", twice: bool = False,
                 weight: int = 1) -> Any:
        net = PmNet(net_name)
        p, q, t = PmNet.Place(place), PmNet.Place("q"), PmNet.Transition(transition, "a")
        net.places.update({p, q})
        net.transitions.add(t)
        add_arc_from_to(p, t, net, weight=weight)
        if twice:  # pm4py keeps two arcs p -> t: it tests each, consumes both
            add_arc_from_to(p, t, net, weight=2)
        add_arc_from_to(t, q, net)
        return net, Marking({p: 2})

    cases = {
        "same-id": (net_with("x", "x"), "duplicate id 'x' (a transition's, and already a "
                                        "place's"),
        "page-id": (net_with("n0", "t"), "duplicate id 'n0' (a place's, and already a page's"),
        "net-id": (net_with("p", "t", net_name="p"),
                   "duplicate id 'p' (a place's, and already the net's"),
        "parallel": (net_with("p", "t", twice=True), "arc 'p'->'a' is given twice"),
        "heavy": (net_with("p", "t", weight=40_000), "is 40000; at most 32767 is supported"),
    }
    for name, ((net, im), message) in cases.items():
        path = tmp_path / f"{name}.pnml"
        pm4py.write_pnml(net, im, Marking(), str(path))
        with pytest.raises(PetriNetError, match=f"PNML file '{path}'"):
            read_pnml(path)
        assert main(["petri", "check", str(path)]) == 2, name
        err = capsys.readouterr().err
        assert message in err and str(path) in err and "Traceback" not in err, err


def test_a_weight_below_one_is_written_without_inscription(tmp_path: Path) -> None:
    """pm4py writes an inscription for weights above 1 only: its own reader, and ours,
    read an arc of weight 0 back as weight 1."""
    theirs = PmNet("w0")
    p, q, t = PmNet.Place("p"), PmNet.Place("q"), PmNet.Transition("t", "t")
    theirs.places.update({p, q})
    theirs.transitions.add(t)
    add_arc_from_to(p, t, theirs, weight=0)
    add_arc_from_to(t, q, theirs)
    path = tmp_path / "w0.pnml"
    pm4py.write_pnml(theirs, Marking({p: 1}), Marking(), str(path))
    back, _, _ = pm4py_read(path)
    assert sorted(a.weight for a in back.arcs) == [1, 1]
    assert sorted(read_pnml(path).arcs(Kind.HUMAN)) == [("p", "t", 1), ("t", "q", 1)]


# ---------------------------------------------------------------- random nets (hypothesis)
@st.composite
def bounded_pm4py_nets(draw: st.DrawFn) -> tuple[Any, Marking, Marking]:
    """A random small pm4py net that cannot grow: each transition puts back at most the
    tokens it takes. Weights 1-2, inhibitor arcs of weight 1 (pm4py ignores a larger
    one), reset arcs (from places that are not the transition's inputs: pm4py's
    ``execute`` gets those wrong), labelled and silent transitions, labels that repeat."""
    n_places = draw(st.sampled_from([1, 2, 3, 3, 4, 4]))
    n_trans = draw(st.integers(1, 4))
    extended = draw(st.booleans())
    net = (ResetInhibitorNet if extended else PmNet)(f"random{n_places}x{n_trans}")
    places = [PmNet.Place(f"p{i}") for i in range(n_places)]
    net.places.update(places)
    for j in range(n_trans):
        label = draw(st.sampled_from(["a", "b", "c", None]))
        t = PmNet.Transition(f"t{j}", label)
        net.transitions.add(t)
        inputs = draw(st.lists(st.integers(0, n_places - 1), unique=True,
                               min_size=int(draw(st.integers(0, 5)) > 0), max_size=n_places))
        taken = 0
        for i in inputs:
            w = draw(st.sampled_from([1, 1, 2]))
            taken += w
            add_arc_from_to(places[i], t, net, weight=w)
        outputs: dict[int, int] = {}
        for i in draw(st.lists(st.integers(0, n_places - 1), unique=True, max_size=n_places)):
            w = min(draw(st.sampled_from([1, 1, 2])), taken - sum(outputs.values()))
            if w > 0:
                outputs[i] = w
        if outputs and draw(st.booleans()):  # conservative: put back all it takes
            first = min(outputs)
            outputs[first] += taken - sum(outputs.values())
        for i, w in outputs.items():
            add_arc_from_to(t, places[i], net, weight=w)
        if extended:
            if draw(st.booleans()):
                add_arc_from_to(places[draw(st.integers(0, n_places - 1))], t, net,
                                type="inhibitor")
            free = [i for i in range(n_places) if i not in inputs]  # see the test below
            if free and draw(st.booleans()):
                add_arc_from_to(places[draw(st.sampled_from(free))], t, net, type="reset")
    counts = [draw(st.sampled_from([1, 2, 4]))]  # a token somewhere
    counts += [draw(st.sampled_from([0, 1, 1, 2, 4])) for _ in places[1:]]
    im = Marking({p: n for p, n in zip(places, counts, strict=True) if n})
    fm = Marking({p: n for p in places if (n := draw(st.integers(0, 1)))})
    return net, im, fm


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bounded_pm4py_nets(), st.integers(0, 2**16))
def test_random_pm4py_nets_same_markings_and_round_trip(
    case: tuple[Any, Marking, Marking], seed: int
) -> None:
    theirs, im, fm = case
    text = pm4py_pnml_out.export_petri_as_string(theirs, im, final_marking=fm)
    ours = read_pnml(text.decode("utf-8"))
    assert_same_structure(ours, theirs, im, fm)
    names = written_names(theirs)
    reach = pm4py_reachable(theirs, im, names)
    assert our_reachable(ours) == reach
    assert_same_firing(ours, theirs, im, seed, runs=2, steps=8)
    event("ids are the PNML ids" if set(ours.transitions) == {t.name for t in theirs.transitions}
          else "ids are the names")
    event("markings: 1" if len(reach) == 1 else "markings: 2-9" if len(reach) < 10
          else "markings: 10 or more")
    # round trip: pm4py -> ours -> our export -> pm4py
    with warnings.catch_warnings():  # pm4py's warning about a missing final marking
        warnings.simplefilter("ignore")
        back, im2, fm2 = pm4py_pnml_in.import_net_from_string(
            write_pnml(ours), parameters={"auto_guess_final_marking": False}
        )
    by_name = {p: p.properties[pm4py_constants.PLACE_NAME_TAG] for p in back.places}
    by_name |= {t: t.label for t in back.transitions}
    ordinary, extended = pm4py_arcs(theirs, names)
    assert pm4py_arcs(back, by_name) == (ordinary, set())  # extended arcs: ours only
    assert pm4py_counts(im2, by_name) == pm4py_counts(im, names)
    assert (fm2 is None) == (not fm)
    if fm:
        assert pm4py_counts(fm2, by_name) == pm4py_counts(fm, names)
    event(f"{'with' if extended else 'without'} inhibitor/reset arcs")
    if not extended:
        assert pm4py_reachable(back, im2, by_name) == reach
    else:  # pm4py reads the export as the net without its inhibitor and reset arcs
        plain = PetriNet(ours.places, ours.transitions, ours.arcs(Kind.HUMAN), [],
                         dict(totals(ours, ours.initial_marking)), {})
        assert pm4py_reachable(back, im2, by_name) == our_reachable(plain)


# ---------------------------------------------------------------- pm4py and global state
_STATE_PROBE = r"""
import json, logging, os, sys, warnings
import matplotlib, numpy, pandas, scipy.optimize, scipy.special  # the project's own
sys.path.insert(0, sys.argv[1])
def state():
    rc = {k: repr(dict.__getitem__(matplotlib.rcParams, k)) for k in dict.keys(matplotlib.rcParams)}
    root = logging.getLogger()
    return {"filters": [repr(f) for f in warnings.filters], "level": root.level,
            "handlers": [repr(h) for h in root.handlers], "disable": logging.root.manager.disable,
            "rc": rc, "np": numpy.geterr(), "recursion": sys.getrecursionlimit(),
            "env": dict(os.environ), "cwd": sorted(set(os.listdir(".")) - {"net.pnml"})}
before = state()
if sys.argv[2] == "plain":
    import pm4py
else:
    from extras import needs_pm4py
    pm4py = needs_pm4py()
    import pm4py.objects.petri_net.inhibitor_reset.semantics
    import pm4py.objects.petri_net.utils.reachability_graph as rg
    log = pandas.DataFrame({"case:concept:name": ["1", "1", "2", "2"],
                            "concept:name": ["a", "b", "a", "c"],
                            "time:timestamp": pandas.to_datetime([1, 2, 3, 4], unit="h")})
    for miner in (pm4py.discover_petri_net_inductive, pm4py.discover_petri_net_alpha,
                  pm4py.discover_petri_net_heuristics):
        net, im, fm = miner(log)
        pm4py.write_pnml(net, im, fm, "net.pnml")
        rg.construct_reachability_graph(net, im)
after = state()
print(json.dumps({k: before[k] == after[k] for k in before}))
"""


def test_pm4py_import_leaves_global_state_alone(tmp_path: Path) -> None:
    """In a fresh interpreter: pm4py imported plainly adds a warnings filter (ignore
    scipy's OptimizeWarning); through ``needs_pm4py``, and after the calls these tests
    make, warnings filters, logging, matplotlib's backend and rcParams, numpy's error
    state, the recursion limit, the environment and the folder are as before."""
    tests = str(Path(__file__).resolve().parents[1])

    def probe(how: str) -> dict[str, bool]:
        run = subprocess.run([sys.executable, "-c", _STATE_PROBE, tests, how], cwd=tmp_path,
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        return json.loads(run.stdout)

    plain = probe("plain")  # the probe sees pm4py's filter (or extras.py's note is stale)
    assert plain.pop("filters") is False and all(plain.values()), plain
    assert all(probe("helper").values())
