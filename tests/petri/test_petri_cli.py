"""``uascollab petri check|export`` and ``bench petri`` (through the real CLI parser)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from petri_test_nets import build_dining_philosophers, build_paper_net

from uascollab.bench import petri as bench_petri
from uascollab.cli import main
from uascollab.petri import (
    ExtendedArc,
    Kind,
    PetriNet,
    check_safety,
    read_pnml,
    write_pnml,
)


def test_check_unsafe_pnml_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.pnml"
    write_pnml(build_paper_net(), path)
    assert main(["petri", "check", str(path)]) == 1
    out = capsys.readouterr().out
    expected = check_safety(build_paper_net())
    assert f"unsupervised: {expected.n_markings} reachable marking(s)" in out
    assert "Rule 5: UNSAFE" in out and "Rule 5: SAFE" in out
    assert "conflict" in out and "dependency" in out and "concurrency" in out
    assert expected.counterexample is not None
    for t, _ in expected.counterexample:
        assert t in out


def test_check_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.xml"
    write_pnml(build_paper_net(), path)
    assert main(["petri", "check", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["safe"] is False
    assert doc["supervised"]["safe"] is True
    steps = doc["unsupervised"]["counterexample"]
    assert [(s["transition"], s["kind"]) for s in steps] == [
        (t, k.value) for t, k in check_safety(build_paper_net()).counterexample or []
    ]
    assert {c["name"] for c in doc["constructs"]} >= {"conflict", "cyclic", "sequential"}


def test_check_safe_net_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "phil.pnml"
    write_pnml(build_dining_philosophers(3), path)
    assert main(["petri", "check", str(path)]) == 0
    assert "unsupervised: 4 reachable marking(s); Rule 5: SAFE" in capsys.readouterr().out


def test_check_limit_reached_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "phil.pnml"
    write_pnml(build_dining_philosophers(5), path)
    assert main(["petri", "check", str(path), "--limit", "3"]) == 1
    assert "UNKNOWN" in capsys.readouterr().out


def test_token_bound_stops_the_check_with_its_verdict(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Humans pumped into a UAS's workstation: Rule 5 breaks after two arrivals; the
    exploration then reaches the int16 bound. The check says UNSAFE (exit 1) and why it
    stopped, where it used to exit 2 as for an unbounded net without a verdict."""
    from uascollab.petri import PetriNet

    path = tmp_path / "pump.pnml"
    write_pnml(PetriNet(["ws"], ["arrive"], [("arrive", "ws", 1)], [], {}, {"ws": 1}), path)
    assert main(["petri", "check", str(path)]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "(stopped at the int16 token bound); Rule 5: UNSAFE" in out
    assert main(["petri", "check", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["safe"] is False and "32767" in doc["unsupervised"]["overflow"]
    assert [s["transition"] for s in doc["unsupervised"]["counterexample"]] == ["arrive"] * 2


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.pnml"
    bad.write_text("<pnml><net", encoding="utf-8")
    assert main(["petri", "check", str(bad)]) == 2
    assert "not well-formed XML" in capsys.readouterr().err
    assert main(["petri", "check", str(tmp_path / "missing.pnml")]) == 2
    assert main(["petri", "check", str(bad), "--limit", "0"]) == 2


def test_scenario_file_and_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = pytest.importorskip("uascollab.scenario")
    net = scenario.load_embedded("paper").petri_net()
    assert main(["petri", "check", "paper", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["n_markings"] == check_safety(net).n_markings
    out = tmp_path / "paper.pnml"
    assert main(["petri", "export", "paper", "-o", str(out)]) == 0
    back = read_pnml(out)
    assert back.places == net.places and back.initial_marking == net.initial_marking


def test_bench_main_counts_agree(capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    bench_petri.add_arguments(parser)
    args = parser.parse_args(
        ["--json", "--places", "6", "--tokens", "3", "--snakes-tokens", "2", "--repeats", "1"]
    )
    assert bench_petri.main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["markings"] == doc["expected_markings"] == 56  # C(8, 3)
    assert doc["counts_agree"] is True
    if "snakes_small_markings" in doc:
        assert doc["snakes_small_markings"] == doc["small_markings"] == 21  # C(7, 2)


def test_export_warns_about_extended_arcs_not_about_one_final_marking(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Final markings are also written in pm4py's <finalmarkings>: one is read by other
    tools (the warning used to say they read none); several, pm4py merges into one."""
    def export(finals: list) -> str:
        net = PetriNet(["a", "b"], ["t"], [("a", "t", 1), ("t", "b", 1)], [], {"a": 1}, {},
                       extended_arcs=[ExtendedArc("inhibitor", "b", "t", 1, Kind.HUMAN)],
                       final_markings=finals)
        write_pnml(net, tmp_path / "in.pnml")
        assert main(["petri", "export", str(tmp_path / "in.pnml")]) == 0
        return " ".join(capsys.readouterr().err.split())

    err = export([({"b": 1}, {})])
    assert "the net's 1 inhibitor arc is written only in uascollab's <toolspecific> block: " \
           "other tools (pm4py, SNAKES) read the net without it" in err
    assert "final marking" not in err
    err = export([({"b": 1}, {}), ({"a": 1}, {})])
    assert "the net has 2 final markings: pm4py reads a single one that merges them" in err
