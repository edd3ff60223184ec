"""Findings of the third outside PNML audit: verdicts at the memory and token bounds,
TINA time intervals, file modes, a closed standard output, foreign namespaces and
ambiguous values."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
from petri_test_nets import build_paper_net

from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import (
    PetriNet,
    check_safety,
    read_pnml,
    synthesize_uas_supervisor,
    write_pnml,
)


def _flat(text: str) -> str:
    """Console output with rich's line wrapping undone."""
    return " ".join(text.split())


# ------------------------------------------------------------ 1: the memory bound
def _crowd_net(uas_at_b: int = 1) -> PetriNet:
    """The audit's net: two UAS move from ``a`` into ``b``, which holds ``uas_at_b``
    more, beside a 14-place human ring with 6 tokens (8568 ring markings, so the
    exploration is large while the violation is two firings away)."""
    ring = [f"h{i}" for i in range(14)]
    human = []
    for i in range(14):
        human += [(ring[i], f"ht{i}", 1), (f"ht{i}", ring[(i + 1) % 14], 1)]
    return PetriNet(["a", "b", *ring], ["t"] + [f"ht{i}" for i in range(14)], human,
                    [("a", "t", 1), ("t", "b", 1)], {"h0": 6}, {"a": 2, "b": uas_at_b})


MEM = 1 << 20  # 1 MiB: about a thousand markings of this net, far fewer than it has


def test_a_violation_found_before_the_memory_bound_is_still_unsafe() -> None:
    net = _crowd_net()
    full = check_safety(net)  # no memory pressure: the reference verdict
    assert full.safe is False and not full.truncated
    rep = check_safety(net, max_bytes=MEM)
    assert rep.safe is False and rep.truncated and rep.stopped_by == "memory"
    assert rep.n_markings < full.n_markings
    assert rep.counterexample == full.counterexample  # a shortest one: [t, t]
    assert [t for t, _ in rep.counterexample or []] == ["t", "t"]
    assert "over the memory limit" in rep.memory
    assert rep.as_dict()["stopped_by"] == "memory"


def test_without_a_violation_the_memory_bound_is_still_an_error() -> None:
    net = _crowd_net(uas_at_b=0)  # two UAS at b at most: Rule 5 holds
    assert check_safety(net).safe is True
    with pytest.raises(PetriNetError, match="over the memory limit"):
        check_safety(net, max_bytes=MEM)
    rep = check_safety(net, max_bytes=MEM, on_memory="stop")
    assert rep.safe is None and rep.stopped_by == "memory"
    assert "stopped at the memory bound" in rep.message and "limit of 1000000" not in rep.message


def test_check_reports_unsafe_when_the_memory_bound_stops_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """It used to exit 2 ('stopped after N markings ... over the memory limit') though
    a violation had been found: exit 1, UNSAFE, the counterexample."""
    path = tmp_path / "mem.pnml"
    write_pnml(_crowd_net(), path)
    assert main(["petri", "check", str(path), "--max-memory", "1M"]) == 1
    captured = capsys.readouterr()
    out = _flat(captured.out)
    assert "(stopped at the memory bound); Rule 5: UNSAFE" in out
    assert "1. t (uas) 2. t (uas)" in out
    assert "UAS-only supervisor (humans uncontrollable): UNKNOWN (stopped at the memory" in out
    assert "error:" not in captured.err
    assert main(["petri", "check", str(path), "--max-memory", "1M", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["safe"] is False
    assert doc["unsupervised"]["stopped_by"] == "memory"
    assert [s["transition"] for s in doc["unsupervised"]["counterexample"]] == ["t", "t"]
    assert doc["uas_supervisor"]["exists"] is None
    assert doc["uas_supervisor"]["verified"] is None
    # without a violation: the error, exit 2, as before
    quiet = tmp_path / "quiet.pnml"
    write_pnml(_crowd_net(uas_at_b=0), quiet)
    assert main(["petri", "check", str(quiet), "--max-memory", "1M"]) == 2
    assert "over the memory limit" in capsys.readouterr().err


# ------------------------------------------------------ 3: the token bound's cause
def _doubling() -> PetriNet:
    """One place with 1 token; ``t`` takes 1 and returns 2 (unbounded)."""
    return PetriNet(["a"], ["t"], [("a", "t", 1), ("t", "a", 2)], [], {"a": 1}, {})


def test_the_supervisor_names_the_token_bound_not_the_limit(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    net = _doubling()
    plain = check_safety(net)
    assert plain.stopped_by == "token_bound" and plain.n_markings == 32767
    sup = synthesize_uas_supervisor(net, graph=plain.graph)
    assert sup.exists is None
    assert "int16 token bound" in sup.message
    assert "limit of 1000000" not in sup.message
    assert sup.as_dict()["stopped_by"] == "token_bound"
    path = tmp_path / "unb.pnml"
    write_pnml(net, path)
    assert main(["petri", "check", str(path)]) == 1
    out = _flat(capsys.readouterr().out)
    assert ("UAS-only supervisor (humans uncontrollable): UNKNOWN (stopped at the int16 "
            "token bound)") in out
    assert "limit reached" not in out and "limit of 1000000" not in out
    # the limit is still named when it is what stopped it
    small = synthesize_uas_supervisor(net, limit=100)
    assert small.graph.stopped_by == "limit" and "limit of 100 markings reached" in small.message


# ---------------------------------------------------- 4: verified without a decision
def test_verified_is_null_when_nothing_was_decided(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.pnml"
    write_pnml(build_paper_net(), path)
    main(["petri", "check", str(path), "--limit", "100", "--json"])
    doc = json.loads(capsys.readouterr().out)["uas_supervisor"]
    assert doc["exists"] is None and doc["verified"] is None and doc["stopped_by"] == "limit"
    main(["petri", "check", str(path), "--json"])
    doc = json.loads(capsys.readouterr().out)["uas_supervisor"]
    assert doc["exists"] is True and doc["verified"] is True and doc["stopped_by"] is None


# ---------------------------------------------------------- 2: TINA time intervals
def _tina(fast: str, slow: str) -> str:
    """The audit's TINA net: ``fast`` and ``slow`` compete for the token of ``p0``."""
    mathml = "http://www.w3.org/1998/Math/MathML"

    def delay(interval: str) -> str:
        return f'<delay><interval xmlns="{mathml}" {interval}</interval></delay>'

    return (
        '<?xml version="1.0"?><pnml><net id="n" '
        'type="http://www.informatik.hu-berlin.de/top/pnml/basicPNML.rng">'
        '<place id="p0"><initialMarking><text>1</text></initialMarking></place>'
        '<place id="p1"/><place id="p2"/>'
        f'<transition id="fast">{delay(fast)}</transition>'
        f'<transition id="slow">{delay(slow)}</transition>'
        '<arc id="a1" source="p0" target="fast"/><arc id="a2" source="fast" target="p1"/>'
        '<arc id="a3" source="p0" target="slow"/><arc id="a4" source="slow" target="p2"/>'
        "</net></pnml>"
    )


UNTIMED = 'closure="closed-open"><cn>0</cn><ci>infty</ci>'


@pytest.mark.parametrize(("fast", "slow", "culprit", "shown"), [
    ('closure="closed"><cn>0</cn><cn>0</cn>', UNTIMED, "fast", "[0,0]"),
    (UNTIMED, 'closure="closed"><cn>5</cn><cn>9</cn>', "slow", "[5,9]"),
    (UNTIMED, 'closure="closed-open"><cn>2</cn><ci>infty</ci>', "slow", "[2,infty)"),
])
def test_a_tina_time_interval_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        fast: str, slow: str, culprit: str, shown: str) -> None:
    """Under TINA's time semantics ``fast`` [0,0] always fires before ``slow`` [5,9],
    so p2 is never marked; read as untimed, it was (an impossible counterexample)."""
    path = tmp_path / "tina.pnml"
    path.write_text(_tina(fast, slow), encoding="utf-8")
    with pytest.raises(PetriNetError) as err:
        read_pnml(path)
    msg = str(err.value)
    assert str(path) in msg and f"transition {culprit!r}" in msg
    assert f"<delay> {shown}" in msg and "untimed" in msg
    assert main(["petri", "check", str(path)]) == 2
    assert f"<delay> {shown}" in capsys.readouterr().err


@pytest.mark.parametrize("interval", [
    UNTIMED,
    'closure="closed"><cn>0</cn><ci>infty</ci>',  # [0,infty]: refused at first (a review)
    'closure="open"><cn>0</cn><ci>infty</ci>',
    'closure="closed-open"><cn>0.0</cn><ci>infty</ci>',  # a decimal 0: refused at first
])
def test_tinas_untimed_interval_is_read(interval: str) -> None:
    net = read_pnml(_tina(interval, UNTIMED))
    assert sorted(net.transitions) == ["fast", "slow"]


def test_a_plain_root_with_a_net_in_the_pnml_namespace_is_read() -> None:
    """``<pnml>`` in no namespace holding ``<net xmlns="...2009/grammar/pnml">``: the
    first namespace fix took the root's (none) as the file's and found no ``<net>``."""
    ns = "http://www.pnml.org/version-2009/grammar/pnml"
    text = (f'<pnml><net xmlns="{ns}" id="n" '
            'type="http://www.pnml.org/version-2009/grammar/ptnet"><page id="g">'
            '<place id="a"><initialMarking><text>2</text></initialMarking></place>'
            '<place id="b"/><transition id="t"/>'
            '<arc id="x" source="a" target="t"/><arc id="y" source="t" target="b"/>'
            "</page></net></pnml>")
    net = read_pnml(text)
    assert list(net.places) == ["a", "b"] and list(net.transitions) == ["t"]
    assert net.initial_marking.as_dict(net.places)["human"] == {"a": 2}


# ----------------------------------------------------- 5: a replaced file's mode
@pytest.mark.parametrize("mode", [0o600, 0o444, 0o640])
def test_export_force_keeps_the_replaced_files_mode(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], mode: int) -> None:
    """``petri export -o FILE --force`` gave a 0600 or 0444 file the mode 0644 (0666
    less the umask); it keeps its own, as every other output of the project."""
    src = tmp_path / "net.pnml"
    write_pnml(_doubling(), src)
    out = tmp_path / "out.pnml"
    out.write_text("old\n", encoding="utf-8")
    out.chmod(mode)
    assert main(["petri", "export", str(src), "-o", str(out), "--force"]) == 0
    assert stat.S_IMODE(out.stat().st_mode) == mode
    assert out.read_text(encoding="utf-8").startswith("<?xml")  # replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["net.pnml", "out.pnml"]
    # a new file gets what a plain open() gives
    new = tmp_path / "new.pnml"
    write_pnml(_doubling(), new)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(new.stat().st_mode) == 0o666 & ~umask


# ------------------------------------------------ 7: other XML vocabularies' elements
PNML_2009 = "http://www.pnml.org/version-2009/grammar"


def test_elements_of_another_namespace_are_not_net_structure() -> None:
    """``<o:place xmlns:o="http://other">`` with 5 tokens became a place (and an
    ``<o:arc>`` an arc); only PNML elements, in the root's namespace or none, count."""
    text = (f'<pnml xmlns="{PNML_2009}/pnml" xmlns:o="http://other">'
            f'<net id="n" type="{PNML_2009}/ptnet"><page id="pg">'
            '<place id="p"><initialMarking><text>1</text></initialMarking>'
            '<o:initialMarking><o:text>7</o:text></o:initialMarking></place>'
            '<o:place id="q"><o:initialMarking><o:text>5</o:text></o:initialMarking></o:place>'
            '<transition id="t"/><o:transition id="u"/>'
            '<arc id="a" source="p" target="t"/><o:arc id="z" source="q" target="t"/>'
            "</page></net></pnml>")
    net = read_pnml(text)
    assert (list(net.places), list(net.transitions)) == (["p"], ["t"])
    assert net.initial_marking.as_dict(net.places) == {"human": {"p": 1}, "uas": {}}
    # the PNML namespace under a prefix is PNML all the same
    prefixed = text.replace('<place id="p">', f'<x:place xmlns:x="{PNML_2009}/pnml" id="p">')
    prefixed = prefixed.replace("</place><o:place", "</x:place><o:place")
    assert list(read_pnml(prefixed).places) == ["p"]


def test_files_without_a_namespace_or_in_tapaals_are_read_as_before() -> None:
    body = ('<net id="n" type="P/T net"><place id="p" initialMarking="2"/>'
            '<transition id="t"/><arc id="a" source="p" target="t" weight="1"/></net>')
    for root in ("<pnml>", '<pnml xmlns="http://www.informatik.hu-berlin.de/top/pnml/ptNetb">'):
        net = read_pnml(root + body + "</pnml>")
        assert list(net.places) == ["p"] and net.initial_marking.as_dict(net.places)["human"] == {
            "p": 2}


# ------------------------------------------------------------ 8: ambiguous values
def _one_place(place_body: str, arc_body: str = "") -> str:
    return (f'<pnml xmlns="{PNML_2009}/pnml"><net id="n" type="{PNML_2009}/ptnet">'
            f'<page id="pg"><place id="a">{place_body}</place><transition id="t"/>'
            f'<arc id="x" source="a" target="t">{arc_body}</arc></page></net></pnml>')


@pytest.mark.parametrize(("place", "arc", "expected"), [
    ("<initialMarking><text>3</text></initialMarking>"
     "<initialMarking><text>5</text></initialMarking>", "",
     "place 'a' has 2 <initialMarking> elements ('3' and '5')"),
    ("<initialMarking><text>3</text><text>5</text></initialMarking>", "",
     "initial marking of place 'a' has 2 <text> elements ('3' and '5')"),
    ("<initialMarking><text>3<b>4</b></text></initialMarking>", "",
     "initial marking of place 'a': its <text> holds a <b> element beside '3' "
     "(whole text '34')"),
    ("<initialMarking><text>1</text></initialMarking>",
     "<inscription><text>2</text><text>4</text></inscription>",
     "inscription of arc 'x' has 2 <text> elements ('2' and '4')"),
    ("<initialMarking><text>1</text></initialMarking>",
     "<inscription><text>2</text></inscription><inscription><text>4</text></inscription>",
     "arc 'x' has 2 <inscription> elements ('2' and '4')"),
])
def test_an_ambiguous_count_is_refused_with_both_values(
        place: str, arc: str, expected: str) -> None:
    """The first value was used silently (3 tokens, where a reader could take 5 or 34)."""
    with pytest.raises(PetriNetError) as err:
        read_pnml(_one_place(place, arc))
    assert expected in str(err.value) and "ambiguous" in str(err.value)


def test_an_empty_inscription_text_is_called_empty() -> None:
    with pytest.raises(PetriNetError, match=r"inscription of arc 'x' is empty; it must be an "
                                            r"integer"):
        read_pnml(_one_place("<initialMarking><text>1</text></initialMarking>",
                             "<inscription><text></text></inscription>"))
    # one value, spaces around it, is not ambiguous
    net = read_pnml(_one_place("<initialMarking><text> 3 </text></initialMarking>"))
    assert net.initial_marking.as_dict(net.places)["human"] == {"a": 3}
