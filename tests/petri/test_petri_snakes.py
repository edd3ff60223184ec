"""Cross-check against SNAKES: structure after our PNML export, and reachable-marking counts.

SNAKES' PNML loader (``snakes.pnml.loads``) reads our standard P/T export as a
black-token net named by PNML ids; it ignores the uascollab ``<toolspecific>``
elements, so it sees total weights and total markings. The two-kind nets are also
rebuilt in SNAKES as coloured nets (tokens "human" / "uas") from the exported XML by
an independent reader written here with ``xml.etree``, and SNAKES' ``StateGraph``
counts their reachable markings.

Rule 4 (a dependency may consume co-workers of either kind) is not encoded in the
coloured SNAKES net: each transition consumes its own kind. In the paper net only
humans can reach the input places of its dependency transitions (16, 17, 24, 25), so
both semantics have the same reachable markings there.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Any

import pytest
from petri_test_nets import build_dining_philosophers, build_paper_net, build_token_ring

from uascollab.petri import PetriNet, explore, write_pnml

sn = pytest.importorskip("snakes.nets")
snakes_pnml = pytest.importorskip("snakes.pnml")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _independent_read(text: str) -> dict[str, Any]:
    """Names, per-kind markings and per-kind arcs from the XML (not our reader)."""
    root = ET.fromstring(text)
    names, marks, arcs = {}, {}, []
    for el in root.iter():
        tag = _local(el.tag)
        if tag in ("place", "transition"):
            name = next(c for c in el if _local(c.tag) == "name")
            names[el.get("id")] = next(c for c in name if _local(c.tag) == "text").text
        if tag == "place":
            tok = next(e for e in el.iter() if _local(e.tag) == "tokens")
            marks[el.get("id")] = (int(tok.get("human")), int(tok.get("uas")))
        if tag == "arc":
            w = next(e for e in el.iter() if _local(e.tag) == "weights")
            arcs.append(
                (el.get("source"), el.get("target"), int(w.get("human")), int(w.get("uas")))
            )
    return {"names": names, "marks": marks, "arcs": arcs}


def _coloured_snakes_net(text: str) -> Any:
    data = _independent_read(text)
    names, net = data["names"], sn.PetriNet("xcheck")
    places = set(data["marks"])
    for pid, (h, u) in data["marks"].items():
        net.add_place(sn.Place(names[pid], ["human"] * h + ["uas"] * u))
    made: set[str] = set()
    for src, tgt, wh, wu in data["arcs"]:
        for kind, w in (("human", wh), ("uas", wu)):
            if not w:
                continue
            t = tgt if src in places else src
            tname = f"{names[t]}@{kind}"
            if tname not in made:
                net.add_transition(sn.Transition(tname))
                made.add(tname)
            label = sn.Value(kind) if w == 1 else sn.MultiArc([sn.Value(kind)] * w)
            if src in places:
                net.add_input(names[src], tname, label)
            else:
                net.add_output(names[tgt], tname, label)
    return net


def _count(snakes_net: Any) -> int:
    graph = sn.StateGraph(snakes_net)
    graph.build()
    return len(graph)


def _weight(label: Any) -> int:
    return len(label) if isinstance(label, sn.MultiArc) else 1


def _check_structure(net: PetriNet) -> Any:
    """SNAKES' own PNML import of our export has our places, transitions, arcs, marking."""
    text = write_pnml(net)
    theirs = snakes_pnml.loads(text)
    names = _independent_read(text)["names"]
    assert {names[p.name] for p in theirs.place()} == set(net.places)
    assert {names[t.name] for t in theirs.transition()} == set(net.transitions)
    their_arcs = set()
    for t in theirs.transition():
        for place, label in t.input():
            their_arcs.add((names[place.name], names[t.name], _weight(label)))
        for place, label in t.output():
            their_arcs.add((names[t.name], names[place.name], _weight(label)))
    totals: dict[tuple[str, str], int] = {}
    for kind in ("human", "uas"):
        for s, d, w in net.arcs(kind):
            totals[(s, d)] = totals.get((s, d), 0) + w
    assert their_arcs == {(s, d, w) for (s, d), w in totals.items()}
    marking = theirs.get_marking()
    their_tokens = {names[p]: len(marking(p)) for p in marking}
    m0 = net.initial_marking
    ours = {p: int(h + u) for p, h, u in zip(net.places, m0.human, m0.uas, strict=True) if h + u}
    assert their_tokens == ours
    return theirs


@pytest.mark.parametrize("n", [3, 4, 5])
def test_dining_philosophers_against_snakes(n: int) -> None:
    net = build_dining_philosophers(n)
    theirs = _check_structure(net)
    assert explore(net).n_markings == _count(theirs)


def test_token_ring_against_snakes() -> None:
    net = build_token_ring(7, 3)
    theirs = _check_structure(net)
    assert explore(net).n_markings == _count(theirs) == 84


def test_uas_ring_against_coloured_snakes() -> None:
    net = build_token_ring(6, 2, kind="uas")
    assert explore(net).n_markings == _count(_coloured_snakes_net(write_pnml(net)))


def test_paper_net_structure_against_snakes() -> None:
    _check_structure(build_paper_net())


def _paper_variant(humans: list[str]) -> PetriNet:
    full = build_paper_net()
    return PetriNet(
        full.places,
        full.transitions,
        full.arcs("human"),
        full.arcs("uas"),
        {h: 1 for h in humans},
        {"21": 1},
        name="paper-variant",
    )


@pytest.mark.parametrize("humans", [["4", "5"], ["1", "2", "4"]])
def test_paper_net_variants_count_against_snakes(humans: list[str]) -> None:
    # the paper net with fewer humans: same arcs, so every construct is still exercised
    net = _paper_variant(humans)
    assert explore(net).n_markings == _count(_coloured_snakes_net(write_pnml(net)))


@pytest.mark.slow
@pytest.mark.skipif(
    not os.environ.get("UASCOLLAB_SLOW_TESTS"),
    reason="SNAKES needs about 45 s for the full paper net; set UASCOLLAB_SLOW_TESTS=1",
)
def test_full_paper_net_count_against_snakes() -> None:
    net = build_paper_net()
    assert explore(net).n_markings == _count(_coloured_snakes_net(write_pnml(net)))
