"""PNML export/import: round trips, the human/UAS encoding, plain nets, malformed input."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from petri_test_nets import build_dining_philosophers, build_paper_net, random_net

from uascollab.errors import PetriNetError
from uascollab.petri import Kind, PetriNet, check_safety, read_pnml, write_pnml

NS = "{http://www.pnml.org/version-2009/grammar/pnml}"


def _same_net(a: PetriNet, b: PetriNet) -> None:
    assert a.places == b.places
    assert a.transitions == b.transitions
    for kind in Kind:
        assert sorted(a.arcs(kind)) == sorted(b.arcs(kind))
        np.testing.assert_array_equal(a.pre(kind), b.pre(kind))
        np.testing.assert_array_equal(a.post(kind), b.post(kind))
    assert a.initial_marking == b.initial_marking


def test_paper_net_round_trip(tmp_path: Path) -> None:
    net = build_paper_net()
    path = tmp_path / "paper.pnml"
    text = write_pnml(net, path)
    assert path.read_text(encoding="utf-8") == text
    back = read_pnml(path)
    _same_net(net, back)
    assert back.name == "paper-fig3"
    assert check_safety(back).n_markings == check_safety(net).n_markings
    _same_net(net, read_pnml(text))  # from text as well


@pytest.mark.parametrize("seed", range(10))
def test_random_two_kind_round_trip(seed: int) -> None:
    net = random_net(np.random.default_rng(seed), n_places=5, n_transitions=5, max_weight=3)
    _same_net(net, read_pnml(write_pnml(net)))


def test_export_is_plain_ptnet_readable_by_an_independent_reader() -> None:
    # a plain reader (standard elements only) sees total weights and total markings
    net = PetriNet(
        ["a", "b"], ["t"], [("a", "t", 1), ("t", "b", 2)], [("a", "t", 1)], {"a": 2}, {"a": 1}
    )
    root = ET.fromstring(write_pnml(net))
    net_el = root.find(f"{NS}net")
    assert net_el is not None
    assert net_el.get("type") == "http://www.pnml.org/version-2009/grammar/ptnet"
    names = {el.get("id"): el.findtext(f"{NS}name/{NS}text") for el in root.iter(f"{NS}place")}
    names |= {
        el.get("id"): el.findtext(f"{NS}name/{NS}text") for el in root.iter(f"{NS}transition")
    }
    marks = {
        names[el.get("id")]: el.findtext(f"{NS}initialMarking/{NS}text")
        for el in root.iter(f"{NS}place")
    }
    assert marks == {"a": "3", "b": None}
    arcs = {
        (names[el.get("source")], names[el.get("target")]): el.findtext(f"{NS}inscription/{NS}text")
        for el in root.iter(f"{NS}arc")
    }
    assert arcs == {("a", "t"): "2", ("t", "b"): "2"}


PLAIN = """<?xml version="1.0"?>
<pnml xmlns="http://www.pnml.org/version-2009/grammar/pnml">
 <net id="n1" type="http://www.pnml.org/version-2009/grammar/ptnet">
  <page id="top">
   <place id="P1"><initialMarking><text>2</text></initialMarking></place>
   <page id="inner">
    <place id="P2"/>
    <transition id="T1"/>
   </page>
   <arc id="A1" source="P1" target="T1"><inscription><text>2</text></inscription></arc>
   <arc id="A2" source="T1" target="P2"/>
  </page>
 </net>
</pnml>
"""


@pytest.mark.parametrize("kind", [Kind.HUMAN, Kind.UAS])
def test_plain_net_tokens_take_the_default_kind(kind: Kind) -> None:
    net = read_pnml(PLAIN, default_kind=kind)
    assert net.places == ("P1", "P2") and net.transitions == ("T1",)  # ids: no names given
    assert net.arcs(kind) == [("P1", "T1", 2), ("T1", "P2", 1)]
    other = Kind.UAS if kind is Kind.HUMAN else Kind.HUMAN
    assert net.arcs(other) == []
    assert net.initial_marking.of(kind).tolist() == [2, 0]
    assert net.name == "n1"


def test_names_used_only_when_unique() -> None:
    text = PLAIN.replace('<place id="P2"/>', '<place id="P2"><name><text>x</text></name></place>')
    assert read_pnml(text).places == ("P1", "P2")  # P1 has no name: ids are used
    both = text.replace(
        '<place id="P1">', '<place id="P1"><name><text>x</text></name>'
    )  # duplicate name x
    assert read_pnml(both).places == ("P1", "P2")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<pnml><net", "not well-formed XML"),
        ("<petri/>", "root element is <petri>"),
        ("<pnml/>", "exactly one <net>, found 0"),
        ('<pnml><net id="a"/><net id="b"/></pnml>', "found 2"),
        (PLAIN.replace("ptnet", "symmetricnet"), "is not a P/T net"),
        (PLAIN.replace('target="T1"', 'target="T9"'), "unknown target 'T9'"),
        (PLAIN.replace('source="T1" target="P2"', 'source="P1" target="P2"'), "same type"),
        (
            PLAIN.replace("<text>2</text></initialMarking>", "<text>-1</text></initialMarking>"),
            "initial marking of place 'P1' is -1",
        ),
        (
            PLAIN.replace("<text>2</text></initialMarking>", "<text>1.5</text></initialMarking>"),
            "must be an integer",
        ),
        (
            PLAIN.replace("<text>2</text></inscription>", "<text>0</text></inscription>"),
            "inscription of arc 'A1' is 0",
        ),
        (PLAIN.replace('<place id="P2"/>', '<place id="P1"/>'), "duplicate id 'P1'"),
        (PLAIN.replace('<place id="P2"/>', "<place/>"), "has no id"),
    ],
)
def test_malformed_pnml(text: str, match: str) -> None:
    with pytest.raises(PetriNetError, match=match):
        read_pnml(text)


def test_inconsistent_uascollab_annotations() -> None:
    net = PetriNet(["a"], ["t"], [("a", "t", 1)], [], {"a": 1}, {})
    text = write_pnml(net)
    bad_tokens = text.replace('human="1" uas="0"', 'human="1" uas="1"')
    with pytest.raises(PetriNetError, match="tokens sum to 2"):
        read_pnml(bad_tokens)
    bad_weight = text.replace('<weights human="1" uas="0"', '<weights human="2" uas="0"')
    with pytest.raises(PetriNetError, match="weights sum to 2"):
        read_pnml(bad_weight)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PetriNetError, match="cannot read PNML file"):
        read_pnml(tmp_path / "nope.pnml")


def test_philosophers_round_trip() -> None:
    net = build_dining_philosophers(4)
    _same_net(net, read_pnml(write_pnml(net)))


# ------------------------------------------------------------------ final markings
def _with_finals(*finals: tuple[dict[str, int], dict[str, int]]) -> PetriNet:
    return PetriNet(["a", "b"], ["t"], [("a", "t", 1), ("t", "b", 1)], [("b", "t", 1)],
                    {"a": 1}, {"b": 1}, final_markings=list(finals))


def test_final_markings_are_also_written_as_pm4py_finalmarkings() -> None:
    """pm4py and ProM read final markings from <finalmarkings> only (pm4py saw none in
    an export): the totals M_H + M_U go there, the split stays in the uascollab block."""
    net = _with_finals(({"b": 2}, {"b": 1}), ({"a": 1}, {}))
    root = ET.fromstring(write_pnml(net))
    (finals,) = root.iter(f"{NS}finalmarkings")
    got = [{p.get("idref"): p.findtext(f"{NS}text") for p in m} for m in finals]
    assert got == [{"p1": "3"}, {"p0": "1"}]
    assert read_pnml(write_pnml(net)).final_markings == net.final_markings
    assert not list(ET.fromstring(write_pnml(_with_finals())).iter(f"{NS}finalmarkings"))


def test_an_export_without_finalmarkings_is_still_read() -> None:
    """Exports from before <finalmarkings> was written carry the uascollab block only."""
    net = _with_finals(({"b": 2}, {"b": 1}))
    old = ET.fromstring(write_pnml(net))
    for parent in old.iter():
        for child in [c for c in parent if c.tag == f"{NS}finalmarkings"]:
            parent.remove(child)
    assert read_pnml(ET.tostring(old, encoding="unicode")).final_markings == net.final_markings


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('<text>3</text>', '<text>4</text>'),
         "final marking 1 of place 'b' is 4 in <finalmarkings> but its uascollab "
         "<finalMarking> has human=2 \\+ uas=1 = 3"),
        (("</finalmarkings>", "<marking/></finalmarkings>"),
         "<finalmarkings> holds 2 marking\\(s\\) but the uascollab block 1"),
    ],
)
def test_finalmarkings_that_disagree_with_the_split_are_refused(
    edit: tuple[str, str], message: str
) -> None:
    text = write_pnml(_with_finals(({"b": 2}, {"b": 1})))
    assert text.count(edit[0]) == 1  # the total 3 is written in <finalmarkings> only
    with pytest.raises(PetriNetError, match=message):
        read_pnml(text.replace(*edit))


def test_export_refuses_a_final_marking_total_over_the_bound() -> None:
    net = _with_finals(({"b": 20_000}, {"b": 20_000}))
    with pytest.raises(PetriNetError, match="final marking 1 puts 20000 human \\+ 20000 UAS = "
                                            "40000 tokens on place 'b'"):
        write_pnml(net)


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ('<net id="n" type="T"><page id="n0"><place id="n0"/></page></net>',
         "duplicate id 'n0' (a place's, and already a page's"),
        ('<net id="p" type="T"><page id="pg"><place id="p"/></page></net>',
         "duplicate id 'p' (a place's, and already the net's"),
        ('<net id="n" type="T"><page id="pg"><place id="x"/><transition id="x"/></page></net>',
         "duplicate id 'x' (a transition's, and already a place's"),
        ('<net id="n" type="T"><page id="pg"><place id="p"/><transition id="t"/>'
         '<arc id="t" source="p" target="t"/></page></net>',
         "duplicate id 't' (an arc's, and already a transition's"),
    ],
)
def test_a_duplicate_id_names_what_already_has_it(doc: str, message: str) -> None:
    """pm4py writes its page as 'n0' and the net with the net's name: a place of that
    name read as "duplicate id 'n0' (a place's ...)" with nothing else called n0."""
    text = ('<pnml xmlns="http://www.pnml.org/version-2009/grammar/pnml">'
            + doc.replace('type="T"', 'type="http://www.pnml.org/version-2009/grammar/ptnet"')
            + "</pnml>")
    with pytest.raises(PetriNetError, match=message.replace("(", "\\(")):
        read_pnml(text)
