"""The PNML reader on what other tools write: findings of reading 28 real files.

The files (pm4py, WoPeD, pnmlframework, TAPAAL, PIPE, PNML.jl, GreatSPN, SNAKES) were
read for measurement only; each finding is reproduced here on a tiny net written by the
test, and the expected values are counted by hand.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from uascollab.errors import PetriNetError
from uascollab.petri import explore, read_pnml
from uascollab.petri.marking import Kind

TAPAAL_OLD = """<pnml><net id="n" type="P/T net">
<place id="P" name="P" initialMarking="3"/><place id="Q" name="Q" initialMarking="0"/>
<transition id="t" name="t"/>
<inputArc source="P" target="t"><inscription><value>1</value></inscription></inputArc>
<outputArc source="t" target="Q"><inscription><value>1</value></inscription></outputArc>
{extra}
</net></pnml>"""


def test_tapaal_input_and_output_arcs_are_arcs() -> None:
    # t moves a token from P (3) to Q: markings (3,0), (2,1), (1,2), (0,3).
    net = read_pnml(TAPAAL_OLD.format(extra=""))
    assert explore(net).n_markings == 4
    assert sorted(net.arcs(Kind.HUMAN)) == [("P", "t", 1), ("t", "Q", 1)]


def test_tapaal_inhibitor_arc_element_is_an_inhibitor() -> None:
    # An inhibitor from Q with weight 2: t fires while Q < 2, so (3,0), (2,1), (1,2).
    extra = ('<inhibitorArc source="Q" target="t"><inscription><value>2</value>'
             "</inscription></inhibitorArc>")  # fmt: skip
    net = read_pnml(TAPAAL_OLD.format(extra=extra))
    assert [(a.type, a.place, a.transition, a.weight) for a in net.extended_arcs] == [
        ("inhibitor", "Q", "t", 2)
    ]
    assert explore(net).n_markings == 3


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ('<transportArc source="P" target="t" inscription="[0,inf):1"/>', "transport arc"),
        ('<arc id="x" source="P" target="t" inscription="[0,inf):1"/>', "transport arc"),
    ],
    ids=["element", "inscription"],
)
def test_transport_arcs_are_refused_not_skipped(extra: str, needle: str) -> None:
    with pytest.raises(PetriNetError, match=needle):
        read_pnml(TAPAAL_OLD.format(extra=extra))


@pytest.mark.parametrize(
    "empty",
    ["<value></value>", "<value/>", "<text></text>", "<text> \n</text>"],
    ids=["pipe", "pipe-selfclosing", "iso", "iso-blank"],
)
def test_an_empty_initial_marking_is_zero_tokens(empty: str) -> None:
    # PIPE 5 writes an empty place as <initialMarking><value></value></initialMarking>.
    text = ('<pnml><net id="n" type="P/T net">'
            '<place id="A"><initialMarking><value>Default,1</value></initialMarking></place>'
            f'<place id="B"><initialMarking>{empty}</initialMarking></place>'
            '<transition id="t"/><arc id="a" source="A" target="t"/>'
            '<arc id="b" source="t" target="B"/></net></pnml>')  # fmt: skip
    net = read_pnml(text)
    assert net.initial_marking.as_dict(net.places) == {"human": {"A": 1}, "uas": {}}
    assert explore(net).n_markings == 2  # (1, 0) and (0, 1)


def test_messages_name_an_arc_without_id_and_use_the_right_article(tmp_path: Path) -> None:
    no_id = ('<pnml><net id="n" type="P/T net"><place id="p"/><transition id="t"/>'
             '<arc source="x" target="t"/></net></pnml>')  # fmt: skip
    with pytest.raises(PetriNetError, match=r"arc 'x'->'t' \(no id\) has unknown source"):
        read_pnml(no_id)
    backwards = ('<pnml><net id="n" type="P/T net"><place id="p"/><transition id="t"/>'
                 '<arc id="a" source="t" target="p" type="inhibitor"/></net></pnml>')  # fmt: skip
    with pytest.raises(PetriNetError, match="an inhibitor arc must go from a place"):
        read_pnml(backwards)


def test_a_bounded_net_above_int16_is_not_called_unbounded_only() -> None:
    text = ('<pnml><net id="n" type="P/T net">'
            '<place id="p"><initialMarking><text>20000</text></initialMarking></place>'
            '<place id="q"><initialMarking><text>20000</text></initialMarking></place>'
            '<transition id="t"/>'
            '<arc id="a" source="p" target="t"><inscription><text>20000</text></inscription></arc>'
            '<arc id="b" source="t" target="q"><inscription><text>20000</text></inscription></arc>'
            "</net></pnml>")  # fmt: skip
    with pytest.raises(PetriNetError, match="more than 32767") as err:
        explore(read_pnml(text))
    assert "bounded above what is supported" in str(err.value)


def test_a_reference_place_to_a_transition_says_so() -> None:
    text = ('<pnml><net id="n" type="P/T net"><page id="g"><place id="p"/>'
            '<transition id="t"/><referencePlace id="r" ref="t"/>'
            '<arc id="a" source="r" target="t"/></page></net></pnml>')  # fmt: skip
    with pytest.raises(PetriNetError, match="reference place 'r' refers to 't', which is a "
                       "transition"):  # fmt: skip
        read_pnml(text)


def test_parallel_arcs_message_says_what_to_do() -> None:
    text = ('<pnml><net id="n" type="P/T net"><place id="p"><initialMarking><text>2'
            '</text></initialMarking></place><transition id="t"/>'
            '<arc id="a" source="p" target="t"/><arc id="b" source="p" target="t"/>'
            "</net></pnml>")  # fmt: skip
    with pytest.raises(PetriNetError, match=r"given twice \(a plain P/T net's arcs are human "
                       r"arcs\); give one arc with the summed weight"):  # fmt: skip
        read_pnml(text)


def test_a_nested_net_without_id_names_its_page() -> None:
    # WoPeD writes a subprocess as a <net> without id inside a <page id=...>.
    text = ('<pnml><net id="n" type="P/T net"><place id="p"/><transition id="t"/>'
            '<page id="sub1"><net><place id="q"/></net></page></net></pnml>')  # fmt: skip
    with pytest.raises(PetriNetError, match=r"nested in a page \(in page 'sub1'"):
        read_pnml(text)


# Findings of a second audit (ProM 5 and 6, PNML.jl, ProM data nets, hostile variants).

BASIC = ('<pnml><net id="workflownet" type="{typ}"><place id="p0"><initialMarking><text>1'
         '</text></initialMarking></place><place id="p1"/><transition id="t0"{guard}/>'
         '<arc id="a0" source="p0" target="t0"/><arc id="a1" source="t0" target="p1"/>'
         "</net></pnml>")  # fmt: skip


@pytest.mark.parametrize("typ", [
    "http://www.informatik.hu-berlin.de/top/pnml/basicPNML.rng",  # ProM 5 PetriNetConvertor
    "http://www.yasper.org/specs/epnml-1.1",  # what ProM 6 writes as "EPNML"
    "http://www.petriweb.org/specs/epnml11",
    "PTNet",
    "ptnet",  # PNML.jl's short names
    "pnmlcore",
])
def test_net_types_prom_and_pnml_jl_write_are_p_t_nets(typ: str) -> None:
    # p0 (1 token) -> t0 -> p1: the two markings (1, 0) and (0, 1)
    net = read_pnml(BASIC.format(typ=typ, guard=""))
    assert explore(net).n_markings == 2
    assert sorted(net.arcs(Kind.HUMAN)) == [("p0", "t0", 1), ("t0", "p1", 1)]


def test_a_trivial_guard_is_no_guard() -> None:
    # ProM data Petri nets write guard="true" on unconstrained transitions
    typ = "http://www.pnml.org/version-2009/grammar/pnmlcoremodel"
    assert explore(read_pnml(BASIC.format(typ=typ, guard=' guard=" TRUE "'))).n_markings == 2
    with pytest.raises(PetriNetError, match="has the guard 'x > 1'; data Petri nets"):
        read_pnml(BASIC.format(typ=typ, guard=' guard="x &gt; 1"'))


def test_a_reference_place_may_not_lead_to_a_transition_through_a_chain() -> None:
    text = ('<pnml><net id="n" type="P/T net"><page id="g"><place id="p1"/>'
            '<transition id="t1"/><referenceTransition id="rt" ref="t1"/>'
            '<referencePlace id="rp" ref="rt"/><arc id="a" source="p1" target="rp"/>'
            "</page></net></pnml>")  # fmt: skip
    with pytest.raises(PetriNetError, match="reference place 'rp' leads through reference "
                       "transition 'rt', which is not a place"):  # fmt: skip
        read_pnml(text)
    # a chain of reference places to a place is read (p1 -> t1 through rp2 -> rp1 -> p1)
    ok = ('<pnml><net id="n" type="P/T net"><place id="p1"><initialMarking><text>1</text>'
          '</initialMarking></place><transition id="t1"/><referencePlace id="rp1" ref="p1"/>'
          '<referencePlace id="rp2" ref="rp1"/><arc id="a" source="rp2" target="t1"/>'
          "</net></pnml>")  # fmt: skip
    assert read_pnml(ok).arcs(Kind.HUMAN) == [("p1", "t1", 1)]


@pytest.mark.parametrize(("arcs", "dup"), [
    ('<arc id="a" source="p0" target="t0"/><arc id="a" source="t0" target="p1"/>', "a"),
    ('<arc id="p1" source="p0" target="t0"/>', "p1"),  # an arc with a place's id
])
def test_duplicate_arc_ids_are_refused(arcs: str, dup: str) -> None:
    text = ('<pnml><net id="n" type="P/T net"><place id="p0"/><place id="p1"/>'
            f'<transition id="t0"/>{arcs}</net></pnml>')
    with pytest.raises(PetriNetError, match=f"duplicate id '{dup}'"):
        read_pnml(text)
    # a node after an arc of its id: refused too, whichever comes first
    late = ('<pnml><net id="n" type="P/T net"><place id="p0"/><transition id="t0"/>'
            '<arc id="x" source="p0" target="t0"/><place id="x"/></net></pnml>')
    with pytest.raises(PetriNetError, match="duplicate id 'x'"):
        read_pnml(late)


def test_other_tools_blocks_are_not_built_in_memory() -> None:
    """600,000 elements of a foreign <toolspecific> and of <graphics> are never built:
    the net reads the same, and tracemalloc's peak stays near the input's size (a
    whole tree of this 2.4 MB document peaks at about 52 MB; an audit's 50 MB padded
    file took 1.3 GB)."""
    import tracemalloc

    from uascollab.petri.pnml_read import read_pnml_bytes

    pad = '<toolspecific tool="WoPeD">' + "<a/>" * 500_000 + "</toolspecific>"
    doc = ('<pnml><net id="n" type="P/T net"><place id="p"><graphics>' + "<b/>" * 100_000
           + "</graphics><initialMarking><text>1</text></initialMarking></place>"
           '<transition id="t"/><arc id="a" source="p" target="t"/>' + pad
           + "</net></pnml>").encode()  # fmt: skip
    tracemalloc.start()
    try:
        net = read_pnml_bytes(doc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert explore(net).n_markings == 2 and net.arcs(Kind.HUMAN) == [("p", "t", 1)]
    assert peak < 4 * len(doc), peak
    # our own <toolspecific> is still read (the per-kind split of a marking)
    ours = ('<pnml><net id="n" type="P/T net"><place id="p"><initialMarking><text>2</text>'
            '</initialMarking><toolspecific tool="uascollab" version="1"><tokens human="1" '
            'uas="1"/></toolspecific></place><transition id="t"/></net></pnml>')
    m = read_pnml(ours).initial_marking
    assert (int(m.human.sum()), int(m.uas.sum())) == (1, 1)
