"""Bounds and hostile input at ``petri check``/``export``: wide nets, memory, markup, modes."""

from __future__ import annotations

import json
import math
import os
import re
import stat
import time
from pathlib import Path

import numpy as np
import pytest
from petri_test_nets import build_token_ring

from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import (
    ExtendedArc,
    Kind,
    PetriNet,
    UasSupervisor,
    explore,
    synthesize_uas_supervisor,
    write_pnml,
)
from uascollab.petri.reachability import bytes_per_marking, default_max_bytes


@pytest.mark.parametrize(("places", "tokens"), [(64, 1), (64, 2), (200, 1)])
def test_wide_rings_check_without_overflow(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], places: int, tokens: int
) -> None:
    """>= 64 columns ever marked: the row index falls back to exact bytes keys."""
    path = tmp_path / "ring.pnml"
    write_pnml(build_token_ring(places, tokens), path)
    assert main(["petri", "check", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    expected = math.comb(places + tokens - 1, tokens)  # tokens in a ring: multisets
    assert doc["unsupervised"]["n_markings"] == expected
    assert doc["uas_supervisor"]["n_markings"] == expected
    assert doc["uas_supervisor"]["exists"] is True
    per = doc["memory"]["bytes_per_marking_at_least"]
    assert per == bytes_per_marking(places) + 4 * places + 160
    assert doc["memory"]["markings_that_fit_at_most"] == default_max_bytes() // per


def test_wide_uas_ring_supervisor() -> None:
    """A 70-place UAS ring with 3 UAS: Rule 5 holds everywhere (3 UAS never share >2)."""
    net = build_token_ring(70, 3, kind="uas")
    sup = synthesize_uas_supervisor(net)
    assert sup.n_markings == math.comb(72, 3)
    # exactly the markings with all 3 UAS at one place break Rule 5
    assert sup.n_violating == 70
    assert sup.exists is False  # the initial marking (3 UAS at p0) breaks it already


def test_memory_bound_refuses_quickly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ring.pnml"
    write_pnml(build_token_ring(200, 50), path)
    start = time.perf_counter()
    assert main(["petri", "check", str(path), "--max-memory", "40M"]) == 2
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert "note: at least" in err and "fewer than --limit 1000000" in err  # said up front
    assert "over the memory limit of 40.0 MiB" in err
    assert "needs an estimated" in err and "--max-memory" in err
    assert "Traceback" not in err
    assert elapsed < 20  # generous: the refusal comes early (about 1 s here)


def test_memory_estimate_covers_the_graph() -> None:
    net = build_token_ring(30, 3)
    graph = explore(net)
    assert graph.n_markings == math.comb(32, 3)
    assert graph.n_markings * bytes_per_marking(net.n_places) >= graph.nbytes
    with pytest.raises(PetriNetError, match="over the memory limit"):
        explore(net, max_bytes=graph.n_markings * bytes_per_marking(net.n_places) // 4)
    with pytest.raises(PetriNetError, match=r"synthesis .* over the memory limit"):
        synthesize_uas_supervisor(net, graph=graph, max_bytes=graph.nbytes // 2)
    assert 64 << 20 <= default_max_bytes() <= 2 << 30


@pytest.mark.parametrize("bad", ["0", "-5M", "lots", "3X"])
def test_bad_memory_option_exits_2(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "ring.pnml"
    write_pnml(build_token_ring(3, 1), path)
    assert main(["petri", "check", str(path), "--max-memory", bad]) == 2


def test_input_size_cap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ring.pnml"
    write_pnml(build_token_ring(3, 1), path)
    assert main(["petri", "check", str(path), "--max-input-size", "100"]) == 2
    assert "more than the limit of 100" in capsys.readouterr().err
    assert main(["petri", "check", str(path), "--max-input-size", "1M"]) == 0


def test_devices_and_huge_counts_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dev = tmp_path / "zero.pnml"
    dev.symlink_to("/dev/zero")
    assert main(["petri", "check", str(dev)]) == 2
    assert "not a regular file" in capsys.readouterr().err
    huge = tmp_path / "huge.pnml"
    text = re.sub(
        r"(<inscription>\s*<text>)1(</text>)",
        lambda m: m.group(1) + "1" + "0" * 30 + m.group(2),
        write_pnml(build_token_ring(3, 1)),
        count=1,
    )
    assert "0" * 30 in text
    huge.write_text(text, encoding="utf-8")
    assert main(["petri", "check", str(huge)]) == 2
    err = capsys.readouterr().err
    assert "huge.pnml" in err and "31-digit number" in err


def test_markup_in_names_is_printed_literally(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    net = PetriNet(
        ["[/]", "[bold]b"],
        ["[red]go[/red]", "[/x]"],
        [("[/]", "[red]go[/red]", 1), ("[red]go[/red]", "[bold]b", 1)],
        [("[bold]b", "[/x]", 1), ("[/x]", "[/]", 1)],
        {"[/]": 2},
        {"[bold]b": 1},
        name="[/]net[",
    )
    path = tmp_path / "markup.pnml"
    write_pnml(net, path)
    code = main(["petri", "check", str(path)])
    out = capsys.readouterr().out
    assert code == 1  # two humans join the UAS at '[bold]b'
    assert "[/]net[" in out
    assert "[red]go[/red]" in out and "[bold]b" in out


def test_export_file_mode_follows_umask(tmp_path: Path) -> None:
    src = tmp_path / "ring.pnml"
    write_pnml(build_token_ring(3, 1), src)
    out = tmp_path / "out.pnml"
    old = os.umask(0o022)
    try:
        assert main(["petri", "export", str(src), "-o", str(out)]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    assert out.read_text(encoding="utf-8") == write_pnml(build_token_ring(3, 1))


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
@pytest.mark.parametrize("action", ["check", "export"])
def test_devices_without_pnml_suffix_exit_2(
    device: str, action: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["petri", action, device]) == 2
    assert "is a device or a pipe" in capsys.readouterr().err


def test_net_too_large_for_dense_matrices() -> None:
    n = 12_000  # 4 matrices of 12,000 x 12,000 int64: 4.3 GiB, over any default bound
    with pytest.raises(PetriNetError, match=r"dense incidence matrices need 4\.3 GiB"):
        PetriNet([f"p{i}" for i in range(n)], [f"t{i}" for i in range(n)], [], [], {}, {})


def _edges_are_exact(sup: UasSupervisor, sample: int = 1500) -> None:
    """Each synthesis edge leads to the row of the marking the firing really gives."""
    net, states = sup.net, sup.graph.states
    rows = {tuple(int(v) for v in r): i for i, r in enumerate(states)}
    for edges in (sup._human, sup._uas):
        picks = np.linspace(0, edges.src.size - 1, min(sample, edges.src.size)).astype(int)
        for k in picks if edges.src.size else []:
            mode = net.modes[int(edges.mode[k])]
            after = net.fire(
                sup.graph.marking(int(edges.src[k])), net.transitions[mode.transition], mode.kind
            )
            assert int(edges.dst[k]) == rows.get(tuple(int(v) for v in after.stacked()), -1)


def test_synthesis_edges_exact_on_wide_and_reset_nets() -> None:
    wide = build_token_ring(70, 2, kind="uas")  # hashed keys
    sup = synthesize_uas_supervisor(wide)
    assert sup._index.hashed
    _edges_are_exact(sup)
    reset = PetriNet(  # a UAS flight that resets the humans at the landing place
        ["a", "b", "x", "y"],
        ["go", "back", "fly", "ret"],
        [("a", "go", 1), ("go", "b", 1), ("b", "back", 1), ("back", "a", 1)],
        [("y", "fly", 1), ("fly", "x", 1), ("x", "ret", 1), ("ret", "y", 1)],
        {"a": 2},
        {"y": 1},
        extended_arcs=[ExtendedArc("reset", "b", "fly", 1, Kind.HUMAN)],
    )
    sup = synthesize_uas_supervisor(reset)
    assert sup._index.dense
    _edges_are_exact(sup)
