"""PNML from the tools people use: ISO pages, pm4py, WoPeD, SNAKES, PIPE, TAPAAL.

Each test net is described here as plain Python data (:class:`Spec`), written in each
dialect by a small template that follows the dialect's documentation, read by
:func:`read_pnml`, and its reachable markings counted two ways: by our explorer and
by :func:`plain_count`, a loop-by-loop breadth-first search over the Python
description with the textbook semantics of ordinary, inhibitor, read and reset arcs
(none of our code). SNAKES nets are built with SNAKES and counted by SNAKES.
Exports are read back and must give the same net and the same count.
"""

from __future__ import annotations

import os
import stat
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import PetriNetError
from uascollab.petri import ExtendedArc, Kind, PetriNet, explore, read_pnml, write_pnml


@dataclass
class Trans:
    pre: dict[str, int] = field(default_factory=dict)
    post: dict[str, int] = field(default_factory=dict)
    inhibitor: dict[str, int] = field(default_factory=dict)
    read: dict[str, int] = field(default_factory=dict)
    reset: set[str] = field(default_factory=set)


@dataclass
class Spec:
    places: list[str]
    marking: dict[str, int]
    transitions: dict[str, Trans]
    final: dict[str, int] | None = None


def plain_count(spec: Spec, cap: int = 200_000) -> int | None:
    """Reachable markings by the textbook firing rule, written out (None past ``cap``)."""
    idx = {p: i for i, p in enumerate(spec.places)}
    start = tuple(spec.marking.get(p, 0) for p in spec.places)
    seen = {start}
    queue = deque([start])
    while queue:
        m = queue.popleft()
        for t in spec.transitions.values():
            if any(m[idx[p]] < w for p, w in t.pre.items()):
                continue
            if any(m[idx[p]] >= w for p, w in t.inhibitor.items()):
                continue
            if any(m[idx[p]] < w for p, w in t.read.items()):
                continue
            new = list(m)
            for p, w in t.pre.items():
                new[idx[p]] -= w
            for p in t.reset:
                new[idx[p]] = 0
            for p, w in t.post.items():
                new[idx[p]] += w
            s = tuple(new)
            if s not in seen:
                seen.add(s)
                queue.append(s)
                if len(seen) > cap:
                    return None
    return len(seen)


def producer_consumer() -> Spec:
    """Producer and consumer around a buffer of capacity 4: 2 x 2 x 5 = 20 markings."""
    return Spec(
        ["ready_p", "produced", "buf", "free", "ready_c", "got"],
        {"ready_p": 1, "free": 4, "ready_c": 1},
        {
            "produce": Trans(pre={"ready_p": 1}, post={"produced": 1}),
            "put": Trans(pre={"produced": 1, "free": 1}, post={"buf": 1, "ready_p": 1}),
            "take": Trans(pre={"ready_c": 1, "buf": 1}, post={"got": 1, "free": 1}),
            "consume": Trans(pre={"got": 1}, post={"ready_c": 1}),
        },
        final={"ready_p": 1, "free": 4, "ready_c": 1},
    )


def inhibitor_net() -> Spec:
    """Workers move a -> b -> c -> a and a -> d -> a; b -> c waits while 2 sit at c
    (so c never holds 3), and a -> d while anyone is at b."""
    return Spec(
        ["a", "b", "c", "d"],
        {"a": 4},
        {
            "ab": Trans(pre={"a": 1}, post={"b": 1}),
            "bc": Trans(pre={"b": 1}, post={"c": 1}, inhibitor={"c": 2}),
            "ca": Trans(pre={"c": 1}, post={"a": 1}),
            "ad": Trans(pre={"a": 1}, post={"d": 1}, inhibitor={"b": 1}),
            "da": Trans(pre={"d": 1}, post={"a": 1}),
        },
    )


def extended_net() -> Spec:
    """Inhibitor, read and reset arcs together (a counter reset while a switch is on)."""
    return Spec(
        ["on", "off", "count", "src"],
        {"off": 1, "src": 3},
        {
            "inc": Trans(pre={"src": 1}, post={"count": 1, "src": 1}, inhibitor={"count": 4}),
            "switch_on": Trans(pre={"off": 1}, post={"on": 1}),
            "switch_off": Trans(pre={"on": 1}, post={"off": 1}),
            "clear": Trans(read={"on": 1}, reset={"count"}, pre={"src": 1}, post={"src": 1}),
        },
    )


def without_extended(spec: Spec) -> Spec:
    """The same net read as an ordinary net by a tool that drops the extended arcs."""
    return Spec(
        spec.places,
        spec.marking,
        {n: Trans(pre=t.pre, post=t.post) for n, t in spec.transitions.items()},
    )


# ------------------------------------------------------------------ dialect writers
def _arcs(spec: Spec) -> list[tuple[str, str, int, str]]:
    out = []
    for name, t in spec.transitions.items():
        out += [(p, name, w, "normal") for p, w in t.pre.items()]
        out += [(name, p, w, "normal") for p, w in t.post.items()]
        out += [(p, name, w, "inhibitor") for p, w in t.inhibitor.items()]
        out += [(p, name, w, "read") for p, w in t.read.items()]
        out += [(p, name, 1, "reset") for p in t.reset]
    return out


def iso(spec: Spec) -> str:
    """ISO/IEC 15909-2 P/T net: nested pages, reference nodes, another tool's block."""
    ns = "http://www.pnml.org/version-2009/grammar/pnml"
    half = len(spec.places) // 2
    lines = [
        f'<pnml xmlns="{ns}"><net id="iso" type="http://www.pnml.org/version-2009/grammar/ptnet">'
    ]
    lines.append("<name><text>iso net</text></name>")
    lines.append('<page id="top"><name><text>top</text></name>')
    lines.append(
        '<toolspecific tool="Other" version="2"><place id="ghost"/>'
        '<arc id="g" source="x" target="y"/></toolspecific>'
    )
    for p in spec.places[:half]:
        m = spec.marking.get(p, 0)
        lines.append(
            f'<place id="{p}"><name><text>{p}</text>'
            '<graphics><offset x="0" y="0"/></graphics></name>'
            + (f"<initialMarking><text>{m}</text></initialMarking>" if m else "")
            + '<graphics><position x="10" y="10"/></graphics></place>'
        )
    lines.append('<page id="mid"><page id="deep">')
    for p in spec.places[half:]:
        m = spec.marking.get(p, 0)
        lines.append(
            f'<place id="{p}"><name><text>{p}</text></name>'
            + (f"<initialMarking><text>{m}</text></initialMarking>" if m else "")
            + "</place>"
        )
    for t in spec.transitions:
        lines.append(f'<transition id="{t}"><name><text>{t}</text></name></transition>')
    lines.append("</page>")
    # arcs on the middle page, to places of the top page through reference places
    for p in spec.places[:half]:
        lines.append(f'<referencePlace id="ref_{p}" ref="{p}"/>')
    for i, (s, d, w, typ) in enumerate(_arcs(spec)):
        assert typ == "normal", "ISO P/T nets have ordinary arcs only"
        s = f"ref_{s}" if s in spec.places[:half] else s
        d = f"ref_{d}" if d in spec.places[:half] else d
        lines.append(
            f'<arc id="a{i}" source="{s}" target="{d}">'
            + (f"<inscription><text>{w}</text></inscription>" if w != 1 else "")
            + "</arc>"
        )
    lines.append("</page></page></net></pnml>")
    return "\n".join(lines)


def pm4py(spec: Spec) -> str:
    """pm4py's pnmlcoremodel: a page n0, ProM blocks, <arctype>, <finalmarkings>."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<pnml>"]
    lines.append('<net id="net1" type="http://www.pnml.org/version-2009/grammar/pnmlcoremodel">')
    lines.append('<page id="n0">')
    for p in spec.places:
        m = spec.marking.get(p, 0)
        lines.append(
            f'<place id="{p}"><name><text>{p}</text></name>'
            + (f"<initialMarking><text>{m}</text></initialMarking>" if m else "")
            + "</place>"
        )
    for t in spec.transitions:
        lines.append(
            f'<transition id="{t}"><name><text>{t}</text></name>'
            '<toolspecific tool="ProM" version="6.4" activity="$invisible$" '
            'localNodeID="5a1f"/></transition>'
        )
    for i, (s, d, w, typ) in enumerate(_arcs(spec)):
        assert typ in ("normal", "inhibitor", "reset")
        lines.append(
            f'<arc id="{1000 + i}" source="{s}" target="{d}">'
            + (f"<inscription><text>{w}</text></inscription>" if w > 1 else "")
            + (f"<arctype><text>{typ}</text></arctype>" if typ != "normal" else "")
            + "</arc>"
        )
    lines.append("</page>")
    if spec.final:
        lines.append("<finalmarkings><marking>")
        for p, n in spec.final.items():
            lines.append(f'<place idref="{p}"><text>{n}</text></place>')
        lines.append("</marking></finalmarkings>")
    lines.append("</net></pnml>")
    return "\n".join(lines)


def woped(spec: Spec) -> str:
    """WoPeD: the PNML 2004 P/T type, graphics and WoPeD blocks everywhere."""
    ptb = "http://www.informatik.hu-berlin.de/top/pntd/ptNetb"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<pnml>", f'<net type="{ptb}" id="noID">']
    for p in spec.places:
        m = spec.marking.get(p, 0)
        lines.append(
            f'<place id="{p}"><name><text>{p}</text><graphics><offset x="40" y="80"/>'
            '</graphics></name><graphics><position x="40" y="40"/><dimension x="40" y="40"/>'
            "</graphics>"
            + (f"<initialMarking><text>{m}</text></initialMarking>" if m else "")
            + "</place>"
        )
    for t in spec.transitions:
        lines.append(
            f'<transition id="{t}"><name><text>{t}</text></name><graphics>'
            '<position x="100" y="40"/></graphics><toolspecific tool="WoPeD" version="1.0">'
            "<time>0</time><timeUnit>1</timeUnit><orientation>1</orientation>"
            "</toolspecific></transition>"
        )
    for i, (s, d, w, typ) in enumerate(_arcs(spec)):
        assert typ == "normal", "WoPeD nets have ordinary arcs only"
        lines.append(
            f'<arc id="a{i}" source="{s}" target="{d}"><inscription><text>{w}</text>'
            '</inscription><graphics/><toolspecific tool="WoPeD" version="1.0">'
            "<probability>1.0</probability><displayProbabilityOn>false</displayProbabilityOn>"
            "</toolspecific></arc>"
        )
    lines.append(
        '<toolspecific tool="WoPeD" version="1.0"><bounds><position x="2" y="25"/>'
        '<dimension x="600" y="400"/></bounds><scale>100</scale><resources>'
        '<role Name="clerk"/><resource Name="Ann"/><resourceMapping resourceClassID="clerk" '
        'resourceID="Ann"/></resources><simulations/><partnerLinks/><variables/>'
        "</toolspecific>"
    )
    lines.append("</net></pnml>")
    return "\n".join(lines)


def pipe(spec: Spec) -> str:
    """PIPE: type 'P/T net', <value> labels, 'Default,n', <type value=...>, a token class."""
    lines = ['<?xml version="1.0" encoding="ISO-8859-1"?>', "<pnml>"]
    lines.append('<net id="Net-One" type="P/T net">')
    lines.append('<token id="Default" enabled="true" red="0" green="0" blue="0"/>')
    for p in spec.places:
        m = spec.marking.get(p, 0)
        lines.append(
            f'<place id="{p}"><graphics><position x="45.0" y="90.0"/></graphics>'
            f'<name><value>{p}</value><graphics><offset x="0.0" y="0.0"/></graphics></name>'
            f"<initialMarking><value>Default,{m}</value><graphics/></initialMarking>"
            "<capacity><value>0</value></capacity></place>"
        )
    for t in spec.transitions:
        lines.append(
            f'<transition id="{t}"><name><value>{t}</value></name><orientation><value>0'
            "</value></orientation><rate><value>1.0</value></rate><timed><value>false"
            "</value></timed><infiniteServer><value>false</value></infiniteServer>"
            "<priority><value>1</value></priority></transition>"
        )
    for s, d, w, typ in _arcs(spec):
        assert typ in ("normal", "inhibitor")
        lines.append(
            f'<arc id="{s} to {d}" source="{s}" target="{d}"><graphics/><inscription>'
            f"<value>Default,{w}</value><graphics/></inscription><tagged><value>false"
            f'</value></tagged><arcpath id="000" x="0" y="0" curvePoint="false"/>'
            f'<type value="{typ}"/></arc>'
        )
    lines.append("</net></pnml>")
    return "\n".join(lines)


def tapaal(spec: Spec) -> str:
    """TAPAAL (untimed): attributes for names, markings and weights; tapnInhibitor arcs."""
    ns = "http://www.informatik.hu-berlin.de/top/pnml/ptNetb"
    lines = [f'<pnml xmlns="{ns}"><net active="true" id="TAPN1" type="P/T net">']
    for p in spec.places:
        lines.append(
            f'<place displayName="true" id="{p}" initialMarking="{spec.marking.get(p, 0)}" '
            f'invariant="&lt; inf" name="{p}" nameOffsetX="0" nameOffsetY="0" '
            'positionX="100" positionY="100"/>'
        )
    for t in spec.transitions:
        lines.append(
            f'<transition angle="0" displayName="true" id="{t}" infiniteServer="false" '
            f'name="{t}" nameOffsetX="0" nameOffsetY="0" player="0" positionX="200" '
            'positionY="100" priority="0" urgent="false"/>'
        )
    for i, (s, d, w, typ) in enumerate(_arcs(spec)):
        assert typ in ("normal", "inhibitor")
        into = s in spec.places
        kind = "tapnInhibitor" if typ == "inhibitor" else ("timed" if into else "normal")
        ins = "[0,inf)" if into else "1"
        lines.append(
            f'<arc id="A{i}" inscription="{ins}" nameOffsetX="0" nameOffsetY="0" '
            f'source="{s}" target="{d}" type="{kind}" weight="{w}"/>'
        )
    lines.append("</net></pnml>")
    return "\n".join(lines)


def _check(text: str, spec: Spec) -> PetriNet:
    net = read_pnml(text)
    assert set(net.places) == set(spec.places)
    assert set(net.transitions) == set(spec.transitions)
    assert explore(net).n_markings == plain_count(spec)
    back = read_pnml(write_pnml(net))
    assert back.places == net.places and back.transitions == net.transitions
    for kind in Kind:
        assert sorted(back.arcs(kind)) == sorted(net.arcs(kind))
    assert sorted(map(repr, back.extended_arcs)) == sorted(map(repr, net.extended_arcs))
    assert back.initial_marking == net.initial_marking
    assert back.final_markings == net.final_markings
    assert explore(back).n_markings == plain_count(spec)
    return net


@pytest.mark.parametrize("make", [producer_consumer, inhibitor_net, extended_net])
def test_reference_counts_see_the_extended_arcs(make: object) -> None:
    """The fixtures are sensitive: dropping the extended arcs changes the count."""
    spec = make()  # type: ignore[operator]
    assert plain_count(producer_consumer()) == 20
    if any(t.inhibitor or t.read or t.reset for t in spec.transitions.values()):
        assert plain_count(without_extended(spec), cap=5000) != plain_count(spec)


def test_iso_nested_pages_and_reference_nodes() -> None:
    net = _check(iso(producer_consumer()), producer_consumer())
    assert net.name == "iso net"
    assert "ghost" not in net.places  # another tool's block is not structure


@pytest.mark.parametrize("make", [producer_consumer, inhibitor_net])
def test_pm4py_pnmlcoremodel(make: object) -> None:
    spec = make()  # type: ignore[operator]
    net = _check(pm4py(spec), spec)
    if spec.final:
        assert [m.as_dict(net.places) for m in net.final_markings] == [
            {"human": spec.final, "uas": {}}
        ]


def test_pm4py_reset_arcs() -> None:
    spec = extended_net()
    spec.transitions["clear"] = Trans(reset={"count"}, pre={"on": 1}, post={"on": 1})
    _check(pm4py(spec), spec)


@pytest.mark.parametrize("spec", [producer_consumer(), without_extended(inhibitor_net())])
def test_woped(spec: Spec) -> None:
    _check(woped(spec), spec)


@pytest.mark.parametrize("make", [producer_consumer, inhibitor_net])
def test_pipe_default_values_and_inhibitors(make: object) -> None:
    spec = make()  # type: ignore[operator]
    _check(pipe(spec), spec)


@pytest.mark.parametrize("make", [producer_consumer, inhibitor_net])
def test_tapaal_attributes_and_inhibitors(make: object) -> None:
    spec = make()  # type: ignore[operator]
    _check(tapaal(spec), spec)


def test_snakes_producer_consumer_against_snakes() -> None:
    sn = pytest.importorskip("snakes.nets")
    snakes_pnml = pytest.importorskip("snakes.pnml")
    spec = producer_consumer()
    net = sn.PetriNet("pc")
    for p in spec.places:
        net.add_place(sn.Place(p, [sn.dot] * spec.marking.get(p, 0)))
    for name, t in spec.transitions.items():
        net.add_transition(sn.Transition(name))
        for p, w in t.pre.items():
            net.add_input(
                p, name, sn.Value(sn.dot) if w == 1 else sn.MultiArc([sn.Value(sn.dot)] * w)
            )
        for p in t.post:
            net.add_output(p, name, sn.Value(sn.dot))
    graph = sn.StateGraph(net)
    graph.build()
    text = snakes_pnml.dumps(net)
    assert "<multiset>" in text  # SNAKES' own marking encoding
    ours = read_pnml(text)
    assert explore(ours).n_markings == len(graph) == 20


def test_snakes_test_and_inhibitor_arcs_against_snakes() -> None:
    sn = pytest.importorskip("snakes.nets")
    snakes_pnml = pytest.importorskip("snakes.pnml")
    net = sn.PetriNet("ti")
    net.add_place(sn.Place("a", [sn.dot] * 3))
    net.add_place(sn.Place("b", []))
    net.add_place(sn.Place("c", []))
    net.add_transition(sn.Transition("ab"))
    net.add_input("a", "ab", sn.Value(sn.dot))
    net.add_output("b", "ab", sn.Value(sn.dot))
    net.add_input("c", "ab", sn.Inhibitor(sn.Value(sn.dot)))  # a -> b only while c is empty
    net.add_transition(sn.Transition("bc"))
    net.add_input("b", "bc", sn.Value(sn.dot))
    net.add_output("c", "bc", sn.Value(sn.dot))
    net.add_input("a", "bc", sn.Test(sn.Value(sn.dot)))  # needs a token left in a
    graph = sn.StateGraph(net)
    graph.build()
    ours = read_pnml(snakes_pnml.dumps(net))
    assert {a.type for a in ours.extended_arcs} == {"inhibitor", "read"}
    assert explore(ours).n_markings == len(graph)


def test_two_kind_extended_arcs_round_trip() -> None:
    net = PetriNet(
        ["a", "b", "x"],
        ["go", "fly"],
        [("a", "go", 1), ("go", "b", 1)],
        [("b", "fly", 1), ("fly", "a", 1)],
        {"a": 2},
        {"b": 1},
        extended_arcs=[
            ExtendedArc("inhibitor", "x", "go", 1, Kind.UAS),
            ExtendedArc("read", "b", "go", 1, Kind.UAS),
            ExtendedArc("reset", "x", "fly", 1, Kind.HUMAN),
        ],
        final_markings=[({"b": 2}, {"a": 1})],
    )
    back = read_pnml(write_pnml(net))
    assert back.extended_arcs == net.extended_arcs
    assert back.final_markings == net.final_markings
    np.testing.assert_array_equal(explore(back).states, explore(net).states)


# ------------------------------------------------------------------ random nets
@st.composite
def specs(draw: st.DrawFn) -> Spec:
    n_p = draw(st.integers(2, 4))
    places = [f"p{i}" for i in range(n_p)]
    weight = st.integers(1, 2)
    sub = st.dictionaries(st.sampled_from(places), weight, max_size=2)
    transitions = {}
    for j in range(draw(st.integers(1, 4))):
        t = Trans(
            pre=draw(sub),
            post=draw(sub),
            inhibitor=draw(st.dictionaries(st.sampled_from(places), st.integers(1, 3), max_size=1)),
            read=draw(st.dictionaries(st.sampled_from(places), weight, max_size=1)),
            reset=set(draw(st.lists(st.sampled_from(places), max_size=1))),
        )
        transitions[f"t{j}"] = t
    marking = {p: draw(st.integers(0, 2)) for p in places}
    return Spec(places, marking, transitions)


def _to_net(spec: Spec) -> PetriNet:
    arcs, ext = [], []
    for name, t in spec.transitions.items():
        arcs += [(p, name, w) for p, w in t.pre.items()]
        arcs += [(name, p, w) for p, w in t.post.items()]
        ext += [ExtendedArc("inhibitor", p, name, w, Kind.HUMAN) for p, w in t.inhibitor.items()]
        ext += [ExtendedArc("read", p, name, w, Kind.HUMAN) for p, w in t.read.items()]
        ext += [ExtendedArc("reset", p, name, 1, Kind.HUMAN) for p in t.reset]
    return PetriNet(
        spec.places, list(spec.transitions), arcs, [], spec.marking, {}, extended_arcs=ext
    )


@settings(max_examples=60, deadline=None)
@given(specs())
def test_random_extended_nets_match_plain_search(spec: Spec) -> None:
    if plain_count(spec, cap=3000) is None:
        return  # unbounded or too large for the reference
    net = _to_net(spec)
    assert explore(net).n_markings == plain_count(spec)
    assert explore(read_pnml(write_pnml(net))).n_markings == plain_count(spec)


# ------------------------------------------------------------------ refused input
@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            tapaal(inhibitor_net()).replace('type="tapnInhibitor"', 'type="transport"'),
            "type 'transport'",
        ),
        (
            tapaal(producer_consumer()).replace('inscription="[0,inf)"', 'inscription="[2,5]"', 1),
            "time interval",
        ),
        (pipe(producer_consumer()).replace("Default,4", "Default,4,Red,1"), "class 'Red'"),
        (
            pipe(producer_consumer()).replace("<capacity><value>0", "<capacity><value>3", 1),
            "capacity",
        ),
        (
            pm4py(producer_consumer()).replace(
                '<transition id="put"', '<transition guard="x>1" id="put"'
            ),
            "guard",
        ),
        (
            pm4py(producer_consumer()).replace(
                "<text>4</text></initialMarking>", "<text>" + "9" * 30 + "</text></initialMarking>"
            ),
            "30-digit number",
        ),
        (
            pm4py(producer_consumer()).replace(
                "<text>4</text></initialMarking>", "<text>40000</text></initialMarking>"
            ),
            "at most 32767",
        ),
        (
            iso(producer_consumer()).replace('ref="ready_p"', 'ref="nowhere"'),
            "refers to 'nowhere', which is no node",
        ),
        (
            iso(producer_consumer()).replace("grammar/ptnet", "grammar/symmetricnet"),
            "is not a P/T net",
        ),
        (
            woped(producer_consumer()).replace(
                "<transition", '<page id="s"><net id="sub"/></page><transition', 1
            ),
            "nested in a page",
        ),
    ],
)
def test_refused_dialect_features(text: str, match: str) -> None:
    with pytest.raises(PetriNetError, match=match):
        read_pnml(text)


def test_inhibitor_arc_to_a_place_is_refused() -> None:
    text = pm4py(inhibitor_net()).replace(
        'source="ab" target="b">',
        'source="ab" target="b"><arctype><text>inhibitor</text></arctype>',
    )
    with pytest.raises(PetriNetError, match="must go from a place to a transition"):
        read_pnml(text)


def test_coloured_snakes_tokens_are_refused() -> None:
    sn = pytest.importorskip("snakes.nets")
    snakes_pnml = pytest.importorskip("snakes.pnml")
    net = sn.PetriNet("c")
    net.add_place(sn.Place("p", [1, 2]))
    with pytest.raises(PetriNetError, match="coloured SNAKES value"):
        read_pnml(snakes_pnml.dumps(net))


# ------------------------------------------------------------------ hostile files
def test_devices_size_cap_binary_and_encodings(tmp_path: Path) -> None:
    zero = tmp_path / "zero.pnml"
    zero.symlink_to("/dev/zero")
    with pytest.raises(PetriNetError, match="not a regular file"):
        read_pnml(zero)
    with pytest.raises(PetriNetError, match="not a regular file"):
        read_pnml(tmp_path)
    big = tmp_path / "big.pnml"
    big.write_text(pm4py(producer_consumer()), encoding="utf-8")
    with pytest.raises(
        PetriNetError, match=f"PNML file {str(big)!r} has .* bytes, more than the limit of 100"
    ):
        read_pnml(big, max_bytes=100)
    binary = tmp_path / "bin.pnml"
    binary.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(PetriNetError, match=r"bin\.pnml.*not well-formed XML"):
        read_pnml(binary)
    latin = tmp_path / "latin.pnml"
    latin.write_bytes(pipe(producer_consumer()).replace("ready_p", "pr\xeat").encode("latin-1"))
    assert "pr\xeat" in read_pnml(latin).places  # declared ISO-8859-1, as PIPE writes it
    undeclared = tmp_path / "undeclared.pnml"
    undeclared.write_bytes(
        pm4py(producer_consumer()).replace("ready_p", "pr\xeat").encode("latin-1")
    )
    with pytest.raises(PetriNetError, match=r"undeclared\.pnml.*not well-formed XML"):
        read_pnml(undeclared)


def test_export_respects_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        out = tmp_path / "net.pnml"
        write_pnml(_to_net(producer_consumer()), out)
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
        os.umask(0o077)
        write_pnml(_to_net(producer_consumer()), tmp_path / "new.pnml")
        assert stat.S_IMODE((tmp_path / "new.pnml").stat().st_mode) == 0o600
        # a replaced file keeps its own mode, whatever the umask
        write_pnml(_to_net(producer_consumer()), out)
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
    finally:
        os.umask(old)


def test_check_reports_final_markings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from uascollab.cli import main

    spec = producer_consumer()
    spec.final = {"ready_p": 1, "buf": 4, "ready_c": 1}  # buffer full: 8 firings away
    path = tmp_path / "pm4py.pnml"
    path.write_text(pm4py(spec), encoding="utf-8")
    assert main(["petri", "check", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["n_markings"] == 20
    assert doc["final_markings"] == [
        {"marking": {"human": spec.final, "uas": {}}, "reachable": True, "firings": 8}
    ]
    spec.final = {"ready_p": 1, "buf": 5}  # more tokens than the net holds
    path.write_text(pm4py(spec), encoding="utf-8")
    assert main(["petri", "check", str(path)]) == 0
    assert "NOT reachable" in capsys.readouterr().out


def _as_other_tools_read_it(text: str) -> str:
    """Our export without the uascollab blocks: the ordinary net other tools see."""
    import re

    return re.sub(r'<toolspecific tool="uascollab".*?</toolspecific>', "", text, flags=re.S)


def test_what_another_tool_counts_in_our_export() -> None:
    """docs/petri.md: another tool counts the one-kind net (M_H + M_U, W_H + W_U)."""
    sn = pytest.importorskip("snakes.nets")
    snakes_pnml = pytest.importorskip("snakes.pnml")
    from test_petri_uas_supervisor import crossing_rings

    shared = crossing_rings(4, 2, 3, 1)  # human and UAS rings share place x
    text = write_pnml(shared)
    theirs = sn.StateGraph(snakes_pnml.loads(text))
    theirs.build()
    one_kind = read_pnml(_as_other_tools_read_it(text))
    assert explore(one_kind).n_markings == len(theirs)
    assert len(theirs) != explore(shared).n_markings  # humans can take the UAS ring
    # no place with arcs of both kinds, every token on its kind's places: the same count
    apart = PetriNet(
        ["a", "b", "c", "d"],
        ["h1", "h2", "u1", "u2"],
        [("a", "h1", 1), ("h1", "b", 1), ("b", "h2", 1), ("h2", "a", 1)],
        [("c", "u1", 1), ("u1", "d", 1), ("d", "u2", 1), ("u2", "c", 1)],
        {"a": 2},
        {"c": 1},
    )
    text = write_pnml(apart)
    theirs = sn.StateGraph(snakes_pnml.loads(text))
    theirs.build()
    assert len(theirs) == explore(apart).n_markings == 6


def test_paper_export_as_another_tool_counts_it() -> None:
    from petri_test_nets import build_paper_net

    net = build_paper_net()
    one_kind = read_pnml(_as_other_tools_read_it(write_pnml(net)))
    assert explore(net).n_markings == 16_000
    assert explore(one_kind).n_markings == 41_600  # the figure docs/petri.md quotes


@pytest.mark.parametrize(
    ("arc", "match"),
    [
        (ExtendedArc("transport", "a", "ab", 1, Kind.HUMAN), "arc type must be one of"),
        (ExtendedArc("inhibitor", "ab", "a", 1, Kind.HUMAN), "must join a place"),
        (ExtendedArc("read", "a", "ab", 0, Kind.HUMAN), "weights are integers in 1..32767"),
        (ExtendedArc("read", "a", "ab", 40000, Kind.UAS), "weights are integers in 1..32767"),
    ],
)
def test_extended_arc_validation(arc: ExtendedArc, match: str) -> None:
    with pytest.raises(PetriNetError, match=match):
        PetriNet(
            ["a", "b"],
            ["ab"],
            [("a", "ab", 1), ("ab", "b", 1)],
            [],
            {"a": 1},
            {},
            extended_arcs=[arc],
        )
    twice = ExtendedArc("inhibitor", "b", "ab", 1, Kind.HUMAN)
    with pytest.raises(PetriNetError, match="given twice"):
        PetriNet(
            ["a", "b"],
            ["ab"],
            [("a", "ab", 1), ("ab", "b", 1)],
            [],
            {"a": 1},
            {},
            extended_arcs=[twice, twice],
        )


def test_disabled_by_an_inhibitor_arc_names_it() -> None:
    from uascollab.errors import RuleViolation

    net = PetriNet(
        ["a", "b"],
        ["ab"],
        [("a", "ab", 1), ("ab", "b", 1)],
        [],
        {"a": 2, "b": 1},
        {},
        extended_arcs=[ExtendedArc("inhibitor", "b", "ab", 1, Kind.HUMAN)],
    )
    assert net.enabled(net.initial_marking) == []
    with pytest.raises(RuleViolation, match="inhibitor arc from place 'b' needs M_H < 1"):
        net.fire(net.initial_marking, "ab", Kind.HUMAN)


def test_deeply_nested_pages() -> None:
    deep = 20_000
    text = (
        '<pnml><net id="n" type="http://www.pnml.org/version-2009/grammar/ptnet">'
        + "".join(f'<page id="p{i}">' for i in range(deep))
        + '<place id="a"/>'
        + "</page>" * deep
        + "</net></pnml>"
    )
    with pytest.raises(PetriNetError, match="nested too deeply"):
        read_pnml(text)  # deeper than Python's recursion limit
    shallow = text.replace("".join(f'<page id="p{i}">' for i in range(deep)),
                           "".join(f'<page id="p{i}">' for i in range(50))).replace(
        "</page>" * deep, "</page>" * 50
    )
    assert read_pnml(shallow).places == ("a",)


def test_extended_arcs_act_on_their_own_kind() -> None:
    """A UAS inhibitor arc holds a human; a human reset arc fired by the UAS empties b.

    Written out: from {a: human, y: UAS}, the human may go a -> b unless a UAS is at x;
    the UAS flies y -> x and resets the humans at b. Reachable: {a, y}, {b, y},
    {a, x} (the human then waits) and {x} (the human at b was reset): 4 markings.
    """
    net = PetriNet(
        ["a", "b", "x", "y"],
        ["go", "fly"],
        [("a", "go", 1), ("go", "b", 1)],
        [("y", "fly", 1), ("fly", "x", 1)],
        {"a": 1},
        {"y": 1},
        extended_arcs=[
            ExtendedArc("inhibitor", "x", "go", 1, Kind.UAS),
            ExtendedArc("reset", "b", "fly", 1, Kind.HUMAN),
        ],
    )
    got = {
        (tuple(int(v) for v in r[:4]), tuple(int(v) for v in r[4:])) for r in explore(net).states
    }
    assert got == {
        ((1, 0, 0, 0), (0, 0, 0, 1)),
        ((0, 1, 0, 0), (0, 0, 0, 1)),
        ((1, 0, 0, 0), (0, 0, 1, 0)),
        ((0, 0, 0, 0), (0, 0, 1, 0)),
    }
    back = read_pnml(write_pnml(net))
    assert explore(back).n_markings == 4


def test_check_names_the_extended_arcs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from uascollab.cli import main

    path = tmp_path / "ext.pnml"
    write_pnml(_to_net(extended_net()), path)
    assert main(["petri", "check", str(path)]) == 0
    assert "extended arcs (standard semantics): 1 inhibitor" in capsys.readouterr().out
    assert main(["petri", "check", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["extended_arcs"] == {"inhibitor": 1, "read": 1, "reset": 1}  # inc; clear
    assert doc["unsupervised"]["n_markings"] == plain_count(extended_net())
