"""Messages an audit of 520 hostile command lines found unclear or misleading: each now
names the option to change, and nothing is run or written."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hardening_helpers import cli


def test_bench_petri_names_its_own_options_when_the_ring_is_too_big() -> None:
    # a ring of 1000 places with 1000 tokens: C(1999, 1000) markings (~10^600)
    assert math.comb(1999, 1000) > 10**500
    code, _, err = cli(["bench", "petri", "--places", "1000", "--tokens", "1000",
                        "--repeats", "1"])
    assert code == 2
    assert "lower --places or --tokens" in err and "--max-memory" not in err
    code, _, err = cli(["bench", "petri", "--places", "60", "--tokens", "2",
                        "--snakes-tokens", "60", "--repeats", "1"])
    assert code == 2 and "lower --places or --snakes-tokens" in err


def test_bench_sweep_refuses_set_on_the_synthetic_workload() -> None:
    code, _, err = cli(["bench", "sweep", "--workload", "synthetic", "--set", "planner.c0=abc",
                        "--runs", "1", "--repeats", "1", "--no-dask"])
    assert code == 2 and "--set changes the paper scenario" in err


def test_bench_sweep_set_values_are_literals_as_in_vary() -> None:
    """``--set planner.gamma=0.9`` was refused ("Input should be a valid number (got
    '0.9')"): every VALUE stayed text."""
    from uascollab.bench.sweep import _pick_workload, parse_sets
    from uascollab.errors import SweepError
    from uascollab.sweep.worker import simulate_run

    sets = parse_sets(["planner.gamma=0.9", "safety.mode=reachable", "clock.max_steps=30"])
    assert sets == (("planner.gamma", 0.9), ("safety.mode", "reachable"),
                    ("clock.max_steps", 30))
    fn, what = _pick_workload("sim", "mdp", sets)  # one run of the paper scenario with them
    assert fn is simulate_run and "planner.gamma=0.9" in what
    with pytest.raises(SweepError, match="--set 'gamma': expected NAME=VALUE"):
        parse_sets(["gamma"])


def test_intent_eval_writes_no_blank_line_to_a_log(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import os

    from uascollab.cli import main

    shared = Path(os.environ.get("UASCOLLAB_PEDESTRIANS")
                  or Path(__file__).resolve().parents[3] / "shared" / "data" / "pedestrians")
    scene = shared / "crowds_zara01.txt"
    if not scene.is_file():
        pytest.skip("the shared recordings are not beside the project")
    assert main(["intent-eval", str(scene), "--models", "heading", "--out",
                 str(tmp_path / "o")]) == 0
    assert not capsys.readouterr().err.startswith("\n")


def test_scenario_messages_say_what_yaml_did(tmp_path: Path) -> None:
    from hardening_helpers import tiny_doc, write_yaml

    p = tmp_path / "top.yaml"
    p.write_text("42\n")
    code, _, err = cli(["validate", str(p)])
    assert code == 2 and "is an integer, not a mapping of keys" in err
    doc = tiny_doc()
    doc["workstations"][0]["id"] = True  # what an unquoted `id: yes` becomes
    code, _, err = cli(["validate", str(write_yaml(tmp_path / "ws.yaml", doc))])
    assert code == 2 and "workstations[0].id" in err and "quote it" in err


def test_map_and_recording_messages_show_the_value(tmp_path: Path) -> None:
    (tmp_path / "neg.pgm").write_bytes(b"P2\n-5 3\n255\n" + b"0 " * 15)
    (tmp_path / "neg.yaml").write_text("image: neg.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n"
                                       "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    code, _, err = cli(["map", "show", str(tmp_path / "neg.yaml"), "-o",
                        str(tmp_path / "o.png")])
    assert code == 2 and "non-negative integers, got '-5', '3', '255'" in err
    (tmp_path / "nan.txt").write_text("0 1 nan 2.0\n10 1 1.0 2.0\n")
    code, _, err = cli(["intent-eval", str(tmp_path / "nan.txt"), "--out", str(tmp_path / "e")])
    assert code == 2 and "is not finite (got nan)" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nan.txt", "neg.pgm", "neg.yaml"]


def test_a_control_character_in_yaml_names_its_line_and_column(tmp_path: Path) -> None:
    """A raw ESC in a name said only "not valid YAML: ReaderError"."""
    from uascollab.errors import ScenarioError
    from uascollab.scenario import load_scenario
    from uascollab.scenario.embedded import embedded_text

    text = embedded_text("paper").replace("name: paper", "name: pa\x1bper", 1)
    line = text[: text.index("\x1b")].count("\n") + 1
    path = tmp_path / "esc.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=rf"esc\.yaml:{line}: not valid YAML: the control "
                                            r"character #x001b at column 9 is not allowed"):
        load_scenario(path)


def test_names_with_control_characters_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A scenario name with an escape sequence and a NUL reached the terminal raw in
    run's table, and a UAS name with them reached per_uas.md; names are shown in tables,
    figures and files, so control characters in any of them are refused (exit 2)."""
    from uascollab.cli import main
    from uascollab.scenario.embedded import embedded_text

    path = tmp_path / "named.yaml"
    path.write_text(embedded_text("paper").replace(
        "name: paper", 'name: "pa\\e[31mper\\a\\0\\nnext"', 1))
    assert main(["run", str(path), "--no-plots", "--quiet", "--out", str(tmp_path / "o")]) == 2
    captured = capsys.readouterr()
    assert "\x1b" not in captured.out + captured.err
    assert "name: contains the control character '\\x1b' at position 3" in \
        captured.err
    assert not (tmp_path / "o").exists()


def test_an_empty_uas_list_names_the_field_and_its_line(tmp_path: Path) -> None:
    """``uas: []`` was reported at ``<document>`` line 1."""
    from uascollab.errors import ScenarioError
    from uascollab.scenario import load_scenario
    from uascollab.scenario.embedded import embedded_text

    text = embedded_text("paper")
    start = text.index("\nuas:") + 1
    end = text.index("\n", text.index("\n  ", start) + 1)
    while text[end + 1:end + 3] == "  ":  # the rest of the uas block
        end = text.index("\n", end + 1)
    doc = text[:start] + "uas: []" + text[end:]
    line = doc[:start].count("\n") + 1
    path = tmp_path / "empty.yaml"
    path.write_text(doc)
    with pytest.raises(ScenarioError, match=rf"empty\.yaml:{line}: uas: .*an empty list: a "
                                            r"fleet needs at least one vehicle"):
        load_scenario(path)


def test_a_fleet_vehicle_is_named_as_written_and_a_start_breaking_rule5_is_refused(
    tmp_path: Path,
) -> None:
    """A fleet UAS's problem was reported as fleet[1] at the scenario's name line (the
    user wrote uas[1] further down); three UAS at one workstation (M_U = 3) were valid and
    every run was a rule5_violation from step 0 (an audit)."""
    from uascollab.errors import ScenarioError
    from uascollab.scenario import load_scenario
    from uascollab.scenario.embedded import embedded_text

    text = embedded_text("paper-fleet")
    assert text.count("{name: uas-b,") == 1
    bad = tmp_path / "empty_name.yaml"
    bad.write_text(text.replace("{name: uas-b,", "{name: '',"))
    line = text[: text.index("{name: uas-b,")].count("\n") + 1
    with pytest.raises(ScenarioError) as err:
        load_scenario(bad)
    msg = str(err.value)
    assert f"empty_name.yaml:{line}: uas[1].name: String should have at least 1" in msg, msg
    assert "fleet[" not in msg
    crowded = tmp_path / "crowded.yaml"
    three = (text.replace("uas: {21: 1, 23: 1, 12: 1}", "uas: {21: 3}")
             .replace("start: 23, goal: 22", "start: 21, goal: 22")
             .replace("start: 12, goal: 19", "start: 21, goal: 19"))
    assert three.count("start: 21") == 3
    crowded.write_text(three)
    with pytest.raises(ScenarioError, match=r"petri\.marking\.uas\.21: the initial marking "
                                            r"already breaks Rule 5 \(Eq\. 10\) at 21: M_U = 3"):
        load_scenario(crowded)
    two = tmp_path / "two.yaml"  # two UAS at one workstation: allowed (M_U + M_H = 2)
    two.write_text(text.replace("uas: {21: 1, 23: 1, 12: 1}", "uas: {21: 2, 12: 1}")
                   .replace("start: 23, goal: 22", "start: 21, goal: 22"))
    assert len(load_scenario(two).vehicles) == 3


def test_bench_sweep_set_values_reach_the_sweeps_as_the_loop_runs_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The sweeps got ``--set`` as ``NAME=[VALUE]`` text, read again as a ``--vary``
    list: a quoted text with a comma (``'a,b.txt'``) became two values, a quoted ``'1'``
    the number 1, while the loop ran the one text value."""
    import uascollab.bench.sweep as bench
    from uascollab.sweep.spec import parse_vary

    sets = bench.parse_sets(["humans.0.motion.file='a,b.txt'", "uas.goal='1'",
                             "planner.gamma=0.9"])
    assert [v for _, v in sets] == ["a,b.txt", "1", 0.9]
    seen: list[Any] = []

    def fake_sweep(*args: Any, vary: Any = (), **kwargs: Any) -> None:
        seen.append([v if not isinstance(v, str) else parse_vary(v) for v in vary])

    monkeypatch.setattr(bench, "run_sweep", fake_sweep)
    monkeypatch.setattr(bench, "_pick_workload",
                        lambda kind, planner, overrides=(): (bench.null_run, "null"))
    bench.measure(runs=1, repeats=1, dask=False, overrides=sets)
    swept = [s for s in seen if s]  # the null-overhead sweeps vary nothing
    assert swept
    for specs in swept:
        assert [(s.name, s.values) for s in specs] == [(k, (v,)) for k, v in sets]
        assert [type(s.values[0]) for s in specs] == [str, str, float]
