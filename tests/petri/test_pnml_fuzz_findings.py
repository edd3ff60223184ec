"""Regression tests of the PNML fuzzing findings (A1, C2, D2, E4, E5, F3, F4, F7, F8).

Each test drives ``uascollab petri ...`` in-process (or the library) and checks the
result against a value obtained independently of the reader: the XML parsed here
with :mod:`xml.etree`, counts built into the test net, file types from ``os.stat``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from petri_test_nets import build_token_ring

from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import MAX_COUNT, PetriNet, explore, read_pnml, write_pnml
from uascollab.petri.markgraph import Budget, synthesis_bytes_per_marking

NS = "http://www.pnml.org/version-2009/grammar/pnml"
PT = "http://www.pnml.org/version-2009/grammar/ptnet"


def _doc(body: str) -> str:
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<pnml xmlns="{NS}"><net id="n1" '
        f'type="{PT}"><name><text>N</text></name><page id="pg">{body}</page></net></pnml>\n'
    )


def _place(pid: str, marking: str | None = None) -> str:
    m = "" if marking is None else f"<initialMarking><text>{marking}</text></initialMarking>"
    return f'<place id="{pid}"><name><text>{pid}</text></name>{m}</place>'


def _transition(tid: str) -> str:
    return f'<transition id="{tid}"><name><text>{tid}</text></name></transition>'


def _arc(aid: str, src: str, dst: str) -> str:
    return f'<arc id="{aid}" source="{src}" target="{dst}"/>'


VALID = _doc(_place("p1", "1") + _place("p2") + _transition("t1") + _arc("a1", "p1", "t1")
             + _arc("a2", "t1", "p2"))


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


# ---------------------------------------------------------------- A1, C2: -o targets
@pytest.fixture
def valid(tmp_path: Path) -> Path:
    path = tmp_path / "valid.pnml"
    path.write_text(VALID, encoding="utf-8")
    return path


@pytest.mark.parametrize("which", ["folder", "missing_parent", "empty", "proc"])
def test_export_to_unusable_target_exits_2(
    tmp_path: Path, valid: Path, capsys: pytest.CaptureFixture[str], which: str
) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    target = {
        "folder": str(folder),
        "missing_parent": str(folder / "nope" / "x.pnml"),
        "empty": "",
        "proc": "/proc/version",
    }[which]
    if which == "proc" and not Path(target).exists():
        pytest.skip("no /proc here")
    before = sorted(os.listdir(tmp_path)), sorted(os.listdir(folder))
    if which == "proc":  # an existing file: refused unasked, and with --force unwritable
        code, out, err = _run(["petri", "export", str(valid), "-o", target], capsys)
        assert code == 2 and "the file exists; pass --force" in _one_line_error(err)
    force = ["--force"] if which == "proc" else []
    code, out, err = _run(["petri", "export", str(valid), "-o", target, *force], capsys)
    line = _one_line_error(err)
    assert code == 2 and out == ""
    assert ("empty" in line) if which == "empty" else (target in line)  # the file named
    # nothing written, no temporary file left behind
    assert (sorted(os.listdir(tmp_path)), sorted(os.listdir(folder))) == before


def test_export_never_replaces_a_pipe_or_a_link_to_one(
    tmp_path: Path, valid: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    link = tmp_path / "link.pnml"
    link.symlink_to(fifo)
    for target in (fifo, link):
        code, _, err = _run(["petri", "export", str(valid), "-o", str(target)], capsys)
        assert code == 2 and "not a regular file" in _one_line_error(err)
        assert stat.S_ISFIFO(os.stat(fifo).st_mode)  # still the pipe
    assert os.path.islink(link) and os.readlink(link) == str(fifo)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "link.pnml", "valid.pnml"]


def test_export_writes_through_a_symlink_to_a_regular_file(
    tmp_path: Path, valid: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = tmp_path / "real.pnml"
    real.write_text("old\n")
    link = tmp_path / "link.pnml"
    link.symlink_to(real.name)
    code, _, err = _run(["petri", "export", str(valid), "-o", str(link)], capsys)
    assert code == 2 and "the file exists; pass --force" in err  # never replaced unasked
    assert real.read_text() == "old\n"
    code, _, err = _run(["petri", "export", str(valid), "-o", str(link), "--force"], capsys)
    assert code == 0, err
    assert os.path.islink(link) and os.readlink(link) == real.name  # the link stays
    root = ET.fromstring(real.read_bytes())  # the target holds the export
    assert len(root.findall(f".//{{{NS}}}place")) == 2


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_export_refuses_a_link_to_nothing(
    tmp_path: Path, valid: Path, capsys: pytest.CaptureFixture[str], force: list[str]
) -> None:
    """``-o`` a dangling link: the exists check followed the link, found nothing, and
    the export created the file the link names (elsewhere, without --force); refused
    now, as ``map show`` refuses it."""
    link = tmp_path / "link.pnml"
    link.symlink_to(tmp_path / "elsewhere" / ".." / "victim.txt")
    (tmp_path / "elsewhere").mkdir()
    code, out, err = _run(["petri", "export", str(valid), "-o", str(link), *force], capsys)
    line = _one_line_error(err)
    assert code == 2 and out == ""
    assert "symbolic link to nothing" in line and str(link) in line
    assert not (tmp_path / "victim.txt").exists()
    assert os.path.islink(link)


def test_export_refuses_to_overwrite_its_input(
    valid: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sha = _sha(valid)
    code, _, err = _run(["petri", "export", str(valid), "-o", str(valid)], capsys)
    assert code == 2 and "input file" in _one_line_error(err)
    assert _sha(valid) == sha


# ---------------------------------------------------------------- D2: long values
_LONG = "X" * 200_000


@pytest.mark.parametrize(
    ("name", "body", "field"),
    [
        ("dupid", _place(_LONG) + _place(_LONG), "duplicate id"),
        ("arcid", _place("p") + _transition("t") + _arc(_LONG, "p", "q"), "unknown target"),
        ("invariant", f'<place id="p" invariant="{_LONG}"/>', "time invariant"),
        (
            "interval",
            _place("p") + _transition("t") + f'<arc id="a" source="p" target="t" '
            f'inscription="[{_LONG}"/>',
            "time interval",
        ),
    ],
    ids=["dupid", "arcid", "invariant", "interval"],
)
def test_long_values_are_shortened(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, body: str, field: str
) -> None:
    path = tmp_path / f"long_{name}.pnml"
    path.write_text(_doc(body), encoding="utf-8")
    code, _, err = _run(["petri", "check", str(path)], capsys)
    line = _one_line_error(err)
    assert code == 2 and field in line and path.name in line
    assert "XXXX..." in line and len(err) < 600


# ---------------------------------------------------------------- E4: ASCII digits
@pytest.mark.parametrize("digit", ["\uff13", "\u0663", "\u0969", "1\u0663"])
def test_non_ascii_digits_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], digit: str
) -> None:
    path = tmp_path / "m.pnml"
    path.write_text(_doc(_place("p1", digit) + _transition("t1")), encoding="utf-8")
    assert int(digit) % 10 == 3  # what int() alone would have read
    code, _, err = _run(["petri", "check", str(path)], capsys)
    line = _one_line_error(err)
    assert code == 2 and "initial marking of place 'p1'" in line and "integer" in line
    # ASCII digits with blanks and a sign still read
    net = read_pnml(_doc(_place("p1", " +3\n") + _transition("t1")))
    assert net.initial_marking.as_dict(net.places) == {"human": {"p1": 3}, "uas": {}}


@pytest.mark.parametrize("space", ["\u00a0", "\u2003", "\u3000", "\u200b"])
@pytest.mark.parametrize("where", ["after", "alone", "weight"])
def test_unicode_spaces_around_a_count_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], space: str, where: str
) -> None:
    """Only XML's four whitespace characters may surround a number (no tool writes others)."""
    if where == "weight":
        body = (_place("p1", "2") + _transition("t1") + '<arc id="a1" source="p1" target="t1">'
                f"<inscription><text>2{space}</text></inscription></arc>")
        field = "arc 'a1'"
    else:
        body = _place("p1", f"3{space}" if where == "after" else space) + _transition("t1")
        field = "initial marking of place 'p1'"
    path = tmp_path / "m.pnml"
    path.write_text(_doc(body), encoding="utf-8")
    assert f"3{space}".strip() == "3" or space == "\u200b"  # what str.strip() would have read
    code, _, err = _run(["petri", "check", str(path)], capsys)
    line = _one_line_error(err)
    assert code == 2 and field in line and "integer" in line
    # XML whitespace around the number still reads
    net = read_pnml(_doc(_place("p1", "\t3\r\n ") + _transition("t1")))
    assert net.initial_marking.as_dict(net.places) == {"human": {"p1": 3}, "uas": {}}


# ---------------------------------------------------------------- E5: high-level content
COLOURED = _doc(
    '<place id="p1"><type><text>Dot</text><structure><usersort declaration="dot"/>'
    "</structure></type><hlinitialMarking><text>1`dot</text></hlinitialMarking></place>"
    + _transition("t1")
    + '<arc id="a1" source="p1" target="t1"><hlinscription><text>1`dot</text>'
    "</hlinscription></arc>"
)


@pytest.mark.parametrize(
    ("doc", "tag"),
    [
        (COLOURED, "<type>"),
        (COLOURED.replace('<type><text>Dot</text><structure><usersort declaration="dot"/>'
                          "</structure></type>", ""), "<hlinitialMarking>"),
        (_doc(_place("p1", "1") + _transition("t1") + '<arc id="a1" source="p1" '
              'target="t1"><hlinscription><text>2`dot</text></hlinscription></arc>'),
         "<hlinscription>"),
    ],
    ids=["type", "hlinitialMarking", "hlinscription"],
)
def test_high_level_annotations_in_a_pt_net_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], doc: str, tag: str
) -> None:
    path = tmp_path / "coloured.pnml"
    path.write_text(doc, encoding="utf-8")
    assert ET.fromstring(doc).find(f"{{{NS}}}net").get("type") == PT  # type: ignore[union-attr]
    code, out, err = _run(["petri", "check", str(path)], capsys)
    line = _one_line_error(err)
    assert code == 2 and "SAFE" not in out
    assert tag in line and "high-level" in line and "P/T" in line
    # SNAKES' black-token places carry a <type> without a sort: still read
    snakes = (
        '<pnml><net id="x"><place id="p"><type domain="universal"/><initialMarking>'
        "<multiset><item><value><token/></value><multiplicity>2</multiplicity></item>"
        '</multiset></initialMarking></place><transition id="t"/></net></pnml>'
    )
    assert int(read_pnml(snakes).initial_marking.human.sum()) == 2


# ---------------------------------------------------------------- F3: memory advice
def _toggles(k: int) -> PetriNet:
    """k independent two-place toggles: 2**k reachable markings, k firings each."""
    places = [f"{c}{i}" for i in range(k) for c in "ab"]
    transitions = [f"{c}{i}" for i in range(k) for c in "fg"]
    arcs = []
    for i in range(k):
        arcs += [(f"a{i}", f"f{i}", 1), (f"f{i}", f"b{i}", 1)]
        arcs += [(f"b{i}", f"g{i}", 1), (f"g{i}", f"a{i}", 1)]
    return PetriNet(places, transitions, arcs, [], {f"a{i}": 1 for i in range(k)}, {})


_ADVICE = re.compile(r"lower --limit to (\d+)")
_OVER = re.compile(r"needs an estimated (.+?) \(.*over the memory limit of ([^;]+);")


def test_suggested_limit_passes_the_check(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "toggles.pnml"
    write_pnml(_toggles(14), path)
    assert explore(read_pnml(path)).n_markings == 2**14  # all fit without a memory bound
    code, _, err = _run(["petri", "check", str(path), "--max-memory", "6M"], capsys)
    line = _one_line_error(err)
    assert code == 2
    est, lim = _OVER.search(line).groups()  # type: ignore[union-attr]
    assert est != lim  # never "X, over the memory limit of X"
    limit = int(_ADVICE.search(line).group(1))  # type: ignore[union-attr]
    assert 1 <= limit < 2**14
    code, out, err = _run(
        ["petri", "check", str(path), "--max-memory", "6M", "--limit", str(limit), "--json"],
        capsys,
    )
    assert code in (0, 1), err  # exploration, supervised run and synthesis all fit
    assert json.loads(out)["unsupervised"]["n_markings"] == limit


def test_memory_too_small_for_one_marking_asks_for_more_memory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "toggles.pnml"
    write_pnml(_toggles(6), path)
    code, _, err = _run(["petri", "check", str(path), "--max-memory", "1"], capsys)
    line = _one_line_error(err)
    assert code == 2 and "lower --limit" not in line
    size = int(re.search(r"raise --max-memory to at least (\d+) bytes", line).group(1))  # type: ignore[union-attr]
    code, _, err = _run(
        ["petri", "check", str(path), "--max-memory", str(size), "--limit", "1"], capsys
    )
    assert code in (0, 1), err


def test_synthesis_refusal_does_not_compare_a_size_with_itself() -> None:
    net = _toggles(4)
    n = 16
    used = n * synthesis_bytes_per_marking(net.n_places)
    with pytest.raises(PetriNetError) as info:
        Budget(net, n, used - 1)  # one byte short: both round to the same size
    est, lim = re.search(  # type: ignore[union-attr]
        r"estimated (.+?), over the memory limit of (.+?) left", str(info.value)
    ).groups()
    assert est == f"{used} bytes" and lim == f"{used - 1} bytes"


# ---------------------------------------------------------------- F4: truncated verdict
def test_truncated_human_only_net_is_undecided_not_unsafe(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    net = build_token_ring(5, 30)
    assert int(net.initial_marking.uas.sum()) == 0  # no UAS: Rule 5 can never break
    path = tmp_path / "ring.pnml"
    write_pnml(net, path)
    code, out, _ = _run(["petri", "check", str(path)], capsys)  # complete: safe
    assert code == 0 and "initial marking safe" in " ".join(out.split())
    code, out, _ = _run(["petri", "check", str(path), "--limit", "1000"], capsys)
    text = " ".join(out.split())
    assert code == 1 and "NOT safe" not in text and "initial marking UNDECIDED" in text
    assert "initial marking safe" not in text  # a truncated run is never called safe
    code, out, _ = _run(["petri", "check", str(path), "--limit", "1000", "--json"], capsys)
    doc = json.loads(out)["uas_supervisor"]
    assert doc["complete"] is False and doc["exists"] is None and doc["initial_safe"] is None


# ---------------------------------------------------------------- F7: PNML without suffix
@pytest.mark.parametrize(
    ("name", "prefix"), [("net.txt", b""), ("net", b""), ("bom.txt", b"\xef\xbb\xbf")]
)
def test_pnml_content_is_read_whatever_the_suffix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, prefix: bytes
) -> None:
    path = tmp_path / name
    path.write_bytes(prefix + VALID.encode())
    n_places = len(ET.fromstring(VALID.encode()).findall(f".//{{{NS}}}place"))
    code, out, err = _run(["petri", "check", str(path), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["places"] == n_places == 2


# ---------------------------------------------------------------- F8: totals, round trip
def test_round_trip_of_split_tokens(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "split.pnml"
    path.write_text(
        _doc(
            '<place id="p1"><toolspecific tool="uascollab" version="1">'
            '<tokens human="20000" uas="20000"/></toolspecific></place>' + _transition("t1")
        ),
        encoding="utf-8",
    )
    code, _, err = _run(["petri", "export", str(path), "-o", str(tmp_path / "rt.pnml")], capsys)
    line = _one_line_error(err)
    assert code == 2 and not (tmp_path / "rt.pnml").exists()
    assert "place 'p1'" in line and "tokens" in line and "40000" in line
    assert str(MAX_COUNT) in line
    # at the limit, the tool reads its own output back with the same split
    h, u = 16000, MAX_COUNT - 16000
    net = PetriNet(["p", "q"], ["t"], [("p", "t", 1), ("t", "q", 1)], [], {"p": h}, {"p": u})
    first, second = tmp_path / "first.pnml", tmp_path / "second.pnml"
    write_pnml(net, first)
    code, _, err = _run(["petri", "export", str(first), "-o", str(second)], capsys)
    assert code == 0, err
    back = read_pnml(second)
    assert back.initial_marking.as_dict(back.places) == {"human": {"p": h}, "uas": {"p": u}}
    total = ET.fromstring(second.read_bytes()).find(f".//{{{NS}}}initialMarking/{{{NS}}}text")
    assert total is not None and int(total.text or "") == h + u == MAX_COUNT


def test_export_refuses_totals_it_could_not_read_back(tmp_path: Path) -> None:
    out = tmp_path / "big.pnml"
    net = PetriNet(["p"], ["t"], [("p", "t", 1)], [], {"p": 20000}, {"p": 20000})
    with pytest.raises(PetriNetError, match=r"the initial marking puts 20000 human \+ "
                                            r"20000 UAS = 40000 tokens on place 'p'"):
        write_pnml(net, out)
    arcs = PetriNet(["p"], ["t"], [("p", "t", 20000)], [("p", "t", 20000)], {}, {})
    with pytest.raises(PetriNetError, match="sum to 40000"):
        write_pnml(arcs, out)
    assert not out.exists() and list(tmp_path.iterdir()) == []


