"""PNML findings of an outside audit (files other tools write, hostile files)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uascollab.errors import PetriNetError
from uascollab.petri import Kind, PetriNet, check_safety, read_pnml, write_pnml
from uascollab.petri.net import ExtendedArc

ISO = "http://www.pnml.org/version-2009/grammar"


def _doc(body: str, *, prolog: str = "", page_id: str = "pg", net_id: str = "n") -> str:
    return (f'<?xml version="1.0"?>\n{prolog}<pnml xmlns="{ISO}/pnml">'
            f'<net id="{net_id}" type="{ISO}/ptnet"><page id="{page_id}">{body}</page></net>'
            "</pnml>")


TWO = ('<place id="p"><initialMarking><text>1</text></initialMarking></place>'
       '<transition id="t"/><place id="q"/>'
       '<arc id="a" source="p" target="t"/><arc id="b" source="t" target="q"/>')


def test_an_entity_declaration_is_refused_before_it_can_expand() -> None:
    """An 8 KiB entity referenced 110,000 times in a 10 MB file took 1.84 GB (below
    expat's amplification limit, whatever --max-memory said)."""
    name = "&e;" * 2000
    text = _doc(f'<place id="p"><name><text>{name}</text></name></place>',
                prolog=f'<!DOCTYPE pnml [<!ENTITY e "{"x" * 100}">]>\n')
    with pytest.raises(PetriNetError, match=r"declares the XML entity 'e' \(<!ENTITY>\)"):
        read_pnml(text)
    external = _doc(TWO, prolog='<!DOCTYPE pnml [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n')
    with pytest.raises(PetriNetError, match="declares the XML entity 'x'"):
        read_pnml(external)
    # a DOCTYPE without entities, as some old tools write, is read
    net = read_pnml(_doc(TWO, prolog="<!DOCTYPE pnml>\n"))
    assert check_safety(net).n_markings == 2


def test_a_utf8_byte_order_mark_under_another_declared_encoding_is_refused(
    tmp_path: Path,
) -> None:
    """Names were garbled silently ('WerkstÃ¼ck') by a PIPE file re-saved with a BOM."""
    body = _doc('<place id="p"><name><text>Werkstück</text></name></place>')
    bad = tmp_path / "bad.pnml"
    bad.write_bytes(b"\xef\xbb\xbf" + body.replace(
        '<?xml version="1.0"?>', '<?xml version="1.0" encoding="ISO-8859-1"?>').encode())
    with pytest.raises(PetriNetError, match=r"byte-order mark but declares encoding="
                                            r"'ISO-8859-1'"):
        read_pnml(bad)
    good = tmp_path / "good.pnml"
    good.write_bytes(b"\xef\xbb\xbf" + body.replace(
        '<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-8"?>').encode())
    assert read_pnml(good).places == ("Werkstück",)
    latin = tmp_path / "latin.pnml"  # declared Latin-1, no BOM: read as Latin-1
    latin.write_bytes(body.replace('<?xml version="1.0"?>',
                                   '<?xml version="1.0" encoding="ISO-8859-1"?>'
                                   ).encode("latin-1"))
    assert read_pnml(latin).places == ("Werkstück",)


def test_carriage_returns_in_names_survive_the_round_trip() -> None:
    """'a\\rb' came back as 'a\\nb', and then collided with the place 'a\\nb', so every
    node was renamed to its PNML id."""
    net = PetriNet(["a\rb", "a\nb", "c\r"], ["go"], [("a\rb", "go", 1), ("go", "a\nb", 1)],
                   [], {"a\rb": 1}, {})
    back = read_pnml(write_pnml(net))
    # a name's XML space at either end is stripped on reading (tools pad values), so
    # "c\r" comes back as "c"; inside a name a carriage return is kept
    assert back.places == ("a\rb", "a\nb", "c")
    assert back.transitions == ("go",)


def _pipe_transition(tid: str, timed: str, prio: str) -> str:
    return (f'<transition id="{tid}"><name><value>{tid}</value></name><timed><value>{timed}'
            f'</value></timed><priority><value>{prio}</value></priority></transition>')


def _pipe(transitions: str) -> str:
    return ('<?xml version="1.0" encoding="ISO-8859-1"?><pnml><net id="Net-One" '
            'type="P/T net"><place id="P0"><initialMarking><value>Default,1</value>'
            '</initialMarking></place><place id="P1"/>' + transitions +
            ''.join(f'<arc id="P0 to {t}" source="P0" target="{t}"><inscription><value>'
                    f'Default,1</value></inscription></arc>'
                    f'<arc id="{t} to P1" source="{t}" target="P1"><inscription><value>'
                    f'Default,1</value></inscription></arc>' for t in ("T0", "T1"))
            + "</net></pnml>")


def test_pipe_priorities_and_mixed_timing_are_refused() -> None:
    """Under PIPE's GSPN semantics only the higher-priority immediate transition fires;
    read as a plain net both did (4 markings instead of 2), silently."""
    with pytest.raises(PetriNetError, match=r"different priorities or mix immediate and "
                                            r"timed firing \('T0': immediate, priority '5'"):
        read_pnml(_pipe(_pipe_transition("T0", "false", "5") +
                        _pipe_transition("T1", "false", "1")))
    with pytest.raises(PetriNetError, match="'T1': timed, priority '1'"):
        read_pnml(_pipe(_pipe_transition("T0", "false", "1") +
                        _pipe_transition("T1", "true", "1")))
    same = read_pnml(_pipe(_pipe_transition("T0", "true", "1") +
                           _pipe_transition("T1", "true", "1")))
    assert check_safety(same).n_markings == 2  # {P0}, {P1}: both transitions may fire
    tapaal = ('<?xml version="1.0"?><pnml><net id="c" type="P/T net">'
              '<place id="P0" initialMarking="1"/><transition id="T0" priority="2"/>'
              '<transition id="T1" priority="{p}"/>'
              '<arc id="A0" source="P0" target="T0"/><arc id="A1" source="P0" target="T1"/>'
              "</net></pnml>")
    assert read_pnml(tapaal.format(p="2")).transitions == ("T0", "T1")
    with pytest.raises(PetriNetError, match="different priorities"):
        read_pnml(tapaal.format(p="7"))


def test_ids_are_unique_across_pages_and_the_net_and_never_blank() -> None:
    with pytest.raises(PetriNetError, match=r"duplicate id 'pg' \(a place's"):
        read_pnml(_doc(TWO.replace('id="q"', 'id="pg"').replace('target="q"', 'target="pg"')))
    with pytest.raises(PetriNetError, match=r"duplicate id 'n'"):
        read_pnml(_doc(TWO, page_id="n"))
    with pytest.raises(PetriNetError, match=r"a <place> has the blank id ' '"):
        read_pnml(_doc(TWO.replace('id="q"', 'id=" "').replace('target="q"', 'target=" "')))
    with pytest.raises(PetriNetError, match=r"a <page> has the blank id"):
        read_pnml(_doc(TWO, page_id="\t"))


def test_clear_messages_for_a_missing_arc_end_an_iso_pair_and_a_foreign_type() -> None:
    with pytest.raises(PetriNetError, match="arc 'a' has no source attribute"):
        read_pnml(_doc(TWO.replace('source="p" ', "")))
    with pytest.raises(PetriNetError, match=r"inscription of arc 'a' is '1,2'; it must be an "
                                            r"integer"):
        read_pnml(_doc(TWO.replace('<arc id="a" source="p" target="t"/>',
                                   '<arc id="a" source="p" target="t"><inscription><text>1,2'
                                   '</text></inscription></arc>')))
    symmetric = _doc(TWO).replace(f"{ISO}/ptnet", f"{ISO}/symmetricnet")
    with pytest.raises(PetriNetError) as err:
        read_pnml(symmetric)
    msg = str(err.value)
    assert f"'{ISO}/symmetricnet' is not a P/T net" in msg and "'P/T net'" in msg
    assert len(msg) < 400


def test_export_says_what_only_uascollab_reads_back(tmp_path: Path) -> None:
    """pm4py and SNAKES read an export without its inhibitor arcs (9 markings became 6),
    and nothing said so."""
    net = PetriNet(["a", "b"], ["t"], [("a", "t", 1), ("t", "b", 1)], [], {"a": 1}, {},
                   extended_arcs=[ExtendedArc("inhibitor", "b", "t", 1, Kind.HUMAN)])
    src = tmp_path / "in.pnml"
    write_pnml(net, src)
    run = subprocess.run([sys.executable, "-m", "uascollab", "petri", "export", str(src), "-o",
                          str(tmp_path / "out.pnml")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert ("1 inhibitor arc is written only in uascollab's <toolspecific> block"
            in run.stderr.replace("\n", " ")), run.stderr
    plain = PetriNet(["a"], ["t"], [("a", "t", 1)], [], {"a": 1}, {})
    write_pnml(plain, src)
    run = subprocess.run([sys.executable, "-m", "uascollab", "petri", "export", str(src)],
                         capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr == "", run.stderr
