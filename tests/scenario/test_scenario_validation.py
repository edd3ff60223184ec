"""Scenario validation: valid documents load and round-trip, invalid ones name the field."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uascollab.errors import ScenarioError
from uascollab.scenario import (
    apply_overrides,
    dump_yaml,
    load_embedded,
    load_scenario,
    scenario_from_document,
    scenario_to_document,
)


def small_doc() -> dict[str, Any]:
    """A tiny valid scenario: 8x6 grid, a human at A choosing B or C, the UAS U -> G."""
    return {
        "name": "tiny",
        "grid": {"n_x": 8, "n_y": 6, "cell_size": 0.5},
        "obstacles": {"cells": [[4, 3]], "rectangles": [], "discs": []},
        "workstations": [
            {"id": "A", "cell": [1, 1]},
            {"id": "B", "cell": [8, 1]},
            {"id": "C", "cell": [8, 6]},
            {"id": "U", "cell": [1, 6]},
            {"id": "G", "cell": [6, 3]},
        ],
        "petri": {
            "transitions": ["tAB", "tAC", "tUG"],
            "human_arcs": [["A", "tAB"], ["tAB", "B"], ["A", "tAC"], ["tAC", "C"]],
            "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
            "marking": {"human": {"A": 1}, "uas": {"U": 1}},
        },
        "humans": [{"name": "h1", "start": "A", "destination": "C"}],
        "uas": {"start": "U", "goal": "G"},
        "clock": {"dt": 5.0},
        "perception": {},
        "planner": {"n_tau": 4},
        "safety": {},
    }


@st.composite
def valid_docs(draw: st.DrawFn) -> dict[str, Any]:
    doc = small_doc()
    doc["seed"] = draw(st.integers(0, 2**31))
    doc["grid"]["cell_size"] = draw(st.floats(0.05, 10.0))
    doc["planner"]["gamma"] = draw(st.floats(0.0, 0.999))
    doc["planner"]["n_tau"] = draw(st.integers(2, 60))
    doc["clock"]["dt"] = draw(st.floats(0.1, 60.0))
    doc["humans"][0]["destination"] = draw(st.sampled_from(["B", "C", None]))
    doc["humans"][0]["motion"] = {"model": "paper", "distraction": draw(st.floats(0, 1))}
    doc["obstacles"]["discs"] = [{"centre": [4.0, 4.0], "radius": draw(st.floats(0.1, 0.9))}]
    return doc


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=valid_docs())
def test_valid_documents_round_trip(doc: dict[str, Any], tmp_path_factory: Any) -> None:
    s = scenario_from_document(doc, "<test>")
    path = Path(tmp_path_factory.mktemp("rt")) / "s.yaml"
    path.write_text(dump_yaml(s))
    again = load_scenario(path)
    assert again == s
    assert scenario_to_document(again) == scenario_to_document(s)


# (mutation, expected field path in the message)
MUTATIONS: list[tuple[str, Any, str]] = [
    ("grid.n_x", 0, "grid.n_x"),
    ("grid.n_y", 10**18, "grid.n_y"),
    ("grid.cell_size", -1.0, "grid.cell_size"),
    ("planner.n_tau", 0, "planner.n_tau"),
    ("planner.gamma", 1.0, "planner.gamma"),
    ("planner.gamma", -0.1, "planner.gamma"),
    ("clock.dt", 0.0, "clock.dt"),
    ("perception.intention_model", "oracle", "perception.intention_model"),
    ("safety.rule5_supervisor", "maybe", "safety.rule5_supervisor"),
    ("fidelity", "exact", "fidelity"),
    ("planner.colour", "red", "planner.colour"),
    ("workstations.0.cell", [9, 1], "workstations[0].cell"),
    ("workstations.1.cell", [4, 3], "workstations[1].cell"),
    ("workstations.1.id", "A", "workstations[1].id"),
    ("petri.human_arcs.1.1", "Z", "petri.human_arcs[1].target"),
    ("petri.marking.human.A", -1, "petri.marking.human.A"),
    ("uas.goal", "B", "uas.goal"),
    ("humans.0.destination", "G", "humans[0].destination"),
    ("humans.0.start", "B", "humans[0].start"),
]


def _mutate(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    node: Any = doc
    parts = path.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


@pytest.mark.parametrize(("path", "value", "field"), MUTATIONS)
def test_invalid_documents_name_the_field(path: str, value: Any, field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_document(_mutate(small_doc(), path, value), "<test>")
    assert any(field in m for m in info.value.messages), info.value.messages


@settings(max_examples=40, deadline=None)
@given(
    path=st.sampled_from([m[0] for m in MUTATIONS]),
    value=st.one_of(st.none(), st.integers(-5, 100), st.floats(allow_nan=True), st.text(max_size=5),
                    st.lists(st.integers(-3, 12), max_size=3)),
)
def test_random_corruptions_raise_only_scenario_error(path: str, value: Any) -> None:
    doc = _mutate(small_doc(), path, value)
    try:
        scenario_from_document(doc, "<test>")
    except ScenarioError as exc:
        assert exc.messages and all("<test>" in m for m in exc.messages)


def test_every_error_is_reported_with_lines(tmp_path: Path) -> None:
    doc = _mutate(_mutate(small_doc(), "planner.gamma", 2.0), "grid.cell_size", 0)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    msgs = info.value.messages
    assert len(msgs) == 2
    lines = p.read_text().splitlines()
    for m, key in zip(sorted(msgs), ["cell_size", "gamma"], strict=True):
        assert m.startswith(f"{p}:")
        line_no = int(m.split(":")[1])
        assert key in lines[line_no - 1]


def test_cross_field_errors_are_all_listed() -> None:
    doc = _mutate(small_doc(), "workstations.0.cell", [9, 9])
    doc = _mutate(doc, "uas.goal", "B")
    with pytest.raises(ScenarioError) as info:
        scenario_from_document(doc, "<test>")
    text = "\n".join(info.value.messages)
    assert "off the 8x6 grid" in text and "R_U(U)" in text


@pytest.mark.parametrize(("uas_marking", "expected"), [
    ({"U": 2}, "petri.marking.uas.U: M_U(U) = 2 but 1 UAS start there"),
    ({"U": 1, "A": 1}, "petri.marking.uas.A: M_U(A) = 1 but 0 UAS start there"),
    ({}, "petri.marking.uas.U: M_U(U) = 0 but 1 UAS start there"),
])
def test_the_uas_marking_equals_the_uas_start(uas_marking: dict[str, int],
                                              expected: str) -> None:
    """One UAS's marking is checked as a fleet's: ``{U: 2}`` validated and ran, with a
    phantom second UAS in every Rule-5 sum at U (``petri check`` reasoned on 2 UAS)."""
    doc = small_doc()
    doc["petri"]["marking"]["uas"] = uas_marking
    with pytest.raises(ScenarioError) as info:
        scenario_from_document(doc, "<test>")
    assert expected in "\n".join(info.value.messages)


def test_unreachable_goal() -> None:
    doc = small_doc()
    doc["obstacles"]["rectangles"] = [{"x_min": 5, "y_min": 1, "x_max": 5, "y_max": 6}]
    doc["workstations"][1]["cell"] = [3, 1]
    doc["workstations"][2]["cell"] = [3, 6]
    with pytest.raises(ScenarioError, match="unreachable"):
        scenario_from_document(doc, "<test>")


@pytest.mark.parametrize(
    ("content", "expected"),
    [("", "empty"), ("a: [1, 2", "not valid YAML"), ("- 1\n- 2\n", "not a mapping")],
)
def test_bad_files(tmp_path: Path, content: str, expected: str) -> None:
    p = tmp_path / "x.yaml"
    p.write_text(content)
    with pytest.raises(ScenarioError, match=expected):
        load_scenario(p)


def test_directory_and_missing(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="directory"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.yaml")


def test_paper_scenario() -> None:
    s = load_embedded("paper")
    assert (s.grid.n_x, s.grid.n_y, len(s.workstations)) == (50, 50, 33)
    assert s.cell(21) == (5, 14) and s.cell(22) == (20, 5)
    net = s.petri_net()
    expected = {"1": {"6", "11", "16"}, "2": {"7", "12", "17"}, "3": {"8", "13", "18"},
                "4": {"9", "14", "19"}, "5": {"10", "15", "20"}}
    for p, r in expected.items():
        assert set(net.R_H(p)) == r
    assert "22" in net.R_U("21")
    assert s.build_grid().obstacles.sum() > 0


def test_overrides() -> None:
    s = load_embedded("paper")
    s2 = apply_overrides(s, {"planner.c0": 7.5, "humans.*.motion.distraction": 0.0,
                             "humans.0.destination": 11})
    assert s2.planner.c0 == 7.5
    assert all(h.motion.distraction == 0.0 for h in s2.humans)  # type: ignore[union-attr]
    assert s2.humans[0].destination == "11" and s.humans[0].destination == "6"
    with pytest.raises(ScenarioError, match="R_H"):
        apply_overrides(s, {"humans.0.destination": 7})
    with pytest.raises(ScenarioError, match="out of range"):
        apply_overrides(s, {"humans.9.destination": 7})


def test_obstacle_mask_against_direct_definition() -> None:
    import numpy as np

    from uascollab.scenario import obstacle_mask
    from uascollab.scenario.schema import ObstacleSpec

    spec = ObstacleSpec.model_validate({
        "cells": [[1, 1], [30, 2]],
        "rectangles": [{"x_min": 4, "y_min": 3, "x_max": 2, "y_max": 5}],
        "discs": [{"centre": [7.5, 7.0], "radius": 2.2}, {"centre": [0.0, 9.0], "radius": 1.0}],
    })
    mask = obstacle_mask(spec, 10, 10)
    expect = np.zeros((10, 10), dtype=bool)
    for x in range(1, 11):
        for y in range(1, 11):
            expect[x - 1, y - 1] = (
                (x, y) == (1, 1)
                or (2 <= x <= 4 and 3 <= y <= 5)
                or (x - 7.5) ** 2 + (y - 7.0) ** 2 <= 2.2**2
                or x**2 + (y - 9.0) ** 2 <= 1.0
            )
    assert np.array_equal(mask, expect)


def test_toml_scenario_loads_like_yaml(tmp_path: Path) -> None:
    text = """
name = "tiny"
[grid]
n_x = 8
n_y = 6
cell_size = 0.5
[obstacles]
cells = [[4, 3]]
[[workstations]]
id = "A"
cell = [1, 1]
[[workstations]]
id = "B"
cell = [8, 1]
[[workstations]]
id = "C"
cell = [8, 6]
[[workstations]]
id = "U"
cell = [1, 6]
[[workstations]]
id = "G"
cell = [6, 3]
[petri]
transitions = ["tAB", "tAC", "tUG"]
human_arcs = [["A", "tAB"], ["tAB", "B"], ["A", "tAC"], ["tAC", "C"]]
uas_arcs = [["U", "tUG"], ["tUG", "G"]]
[petri.marking]
human = {A = 1}
uas = {U = 1}
[[humans]]
name = "h1"
start = "A"
destination = "C"
[uas]
start = "U"
goal = "G"
[planner]
n_tau = 4
"""
    p = tmp_path / "tiny.toml"
    p.write_text(text)
    assert load_scenario(p) == scenario_from_document(small_doc(), "<test>")
    p.write_text(text.replace("n_tau = 4", "n_tau = 4\ncolour = 1"))
    with pytest.raises(ScenarioError, match=r"tiny.toml: planner.colour: unknown key"):
        load_scenario(p)
    # a UTF-8 byte-order mark (Notepad) is skipped, as in YAML: it was "not valid TOML:
    # Invalid statement (at line 1, column 1)"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_scenario(p) == scenario_from_document(small_doc(), "<test>")


def test_old_layout_loads_with_one_warning_naming_the_new_keys() -> None:
    import warnings

    from uascollab.scenario.schema import ScenarioFormatWarning

    new = small_doc()
    new["clock"] = {"dt": 2.0, "max_steps": 50}
    new["perception"] = {"d": 2, "N_p": 3}
    new["safety"] = {"mns_shield": False}
    new["humans"][0]["motion"] = {"model": "paper", "mns_degree": 2}
    old = small_doc()
    del old["clock"]
    old["planner"].update({"dt": 2.0, "max_steps": 50, "d": 2, "N_p": 3,
                           "mns_shield": False})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = scenario_from_document(old, "old.yaml")
    msgs = [str(w.message) for w in caught if issubclass(w.category, ScenarioFormatWarning)]
    assert len(msgs) == 1
    for moved in ("planner.dt -> clock.dt", "planner.d -> perception.d",
                  "planner.mns_shield -> safety.mns_shield", "scenario upgrade"):
        assert moved in msgs[0]
    assert "old.yaml" in msgs[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        want = scenario_from_document(new, "new.yaml")  # the new layout: no warning
    assert got == want
    # the old single d drove walkers and estimator alike: both keep it
    assert got.perception.d == 2 and got.humans[0].motion.mns_degree == 2  # type: ignore[union-attr]
    # an override by an old path still takes effect (sweeps written before the split)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        moved = apply_overrides(want, {"planner.dt": 3.0, "planner.mns_shield": True})
    assert moved.clock.dt == 3.0 and moved.safety.mns_shield is True
    assert any(issubclass(w.category, ScenarioFormatWarning) for w in caught)


def test_scenario_upgrade_rewrites_an_old_file(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    import warnings

    from uascollab.cli import main
    from uascollab.scenario.schema import ScenarioFormatWarning

    old = small_doc()
    del old["clock"], old["perception"], old["safety"]
    old["planner"].update({"dt": 2.0, "rule5_supervisor": "synthesized"})
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(old))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioFormatWarning)
        before = load_scenario(path)
    assert main(["scenario", "upgrade", str(path)]) == 0
    assert "planner.dt -> clock.dt" in capsys.readouterr().out
    text = path.read_text()
    assert "# the closed loop's clock" in text and "clock:" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioFormatWarning)
        after = load_scenario(path)  # new layout: loads without the warning
    assert after == before and after.safety.rule5_supervisor == "synthesized"
    assert main(["scenario", "upgrade", str(path)]) == 0
    assert "nothing to do" in capsys.readouterr().out
    toml = tmp_path / "old.toml"
    toml.write_text("name = 'x'\n")
    assert main(["scenario", "upgrade", str(toml)]) == 2



def test_a_scenario_is_never_written_to_a_toml_name(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    """``scenario upgrade old.yaml --out new.toml`` exited 0 writing YAML into new.toml,
    which validate then refused ("not valid TOML"); save_scenario did the same."""
    from uascollab.cli import main
    from uascollab.scenario import save_scenario

    old = small_doc()
    old["planner"].update(old.pop("clock"))
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(old))
    target = tmp_path / "new.toml"
    assert main(["scenario", "upgrade", str(path), "--out", str(target)]) == 2
    assert "give a .yaml" in capsys.readouterr().err
    assert not target.exists()
    with pytest.raises(ScenarioError, match=r"give a \.yaml"):
        save_scenario(scenario_from_document(small_doc(), "<test>"), tmp_path / "s.TOML")
    assert not (tmp_path / "s.TOML").exists()
    saved = save_scenario(scenario_from_document(small_doc(), "<test>"), tmp_path / "s.yaml")
    assert load_scenario(saved) == scenario_from_document(small_doc(), "<test>")


def test_scenario_upgrade_reads_relative_paths_from_the_scenario_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """upgrade validated the new document against the current folder: a relative map
    beside the scenario was "no such file" from elsewhere, though validate passed."""
    from uascollab.cli import main

    site = tmp_path / "site"
    site.mkdir()
    (site / "hall.map").write_text("type octile\nheight 6\nwidth 8\nmap\n"
                                   + "........\n" * 6)
    old = small_doc()
    del old["clock"], old["perception"], old["safety"]
    old["planner"]["dt"] = 2.0
    old["grid"] = {"map": "hall.map", "cell_size": 0.5}
    old["obstacles"] = {"cells": [], "rectangles": [], "discs": []}
    src = site / "old.yaml"
    src.write_text(yaml.safe_dump(old))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["validate", str(src)]) == 0
    capsys.readouterr()
    assert main(["scenario", "upgrade", str(src), "--out", str(site / "new.yaml")]) == 0
    assert "clock:" in (site / "new.yaml").read_text()
    # written where its relative map would not be found: refused, nothing written
    assert main(["scenario", "upgrade", str(src), "--out", str(elsewhere / "new.yaml")]) == 2
    assert "would not be valid in" in capsys.readouterr().err
    assert not (elsewhere / "new.yaml").exists()


def test_scenario_upgrade_never_replaces_another_file_unasked_and_keeps_json(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json
    import warnings

    from uascollab.cli import main
    from uascollab.scenario.schema import ScenarioFormatWarning

    old = small_doc()
    del old["clock"], old["perception"], old["safety"]
    old["planner"]["dt"] = 2.0
    src = tmp_path / "old.json"
    src.write_text(json.dumps(old))
    mine = tmp_path / "mine.yaml"
    mine.write_text("my notes\n")
    assert main(["scenario", "upgrade", str(src), "--out", str(mine)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert mine.read_text() == "my notes\n" and json.loads(src.read_text()) == old
    assert main(["scenario", "upgrade", str(src), "--out", str(mine), "--force"]) == 0
    assert "clock:" in mine.read_text()
    # in place, a JSON file stays JSON (it used to be rewritten as YAML)
    assert main(["scenario", "upgrade", str(src)]) == 0
    doc = json.loads(src.read_text())
    assert doc["clock"]["dt"] == 2.0 and "dt" not in doc["planner"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioFormatWarning)
        assert load_scenario(src) == load_scenario(mine)


def test_scenario_export_writes_the_new_layout_with_comments(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import warnings

    from uascollab.cli import main
    from uascollab.scenario.schema import ScenarioFormatWarning

    assert main(["scenario", "export", "paper"]) == 0
    text = capsys.readouterr().out
    for block in ("fidelity:", "clock:", "perception:", "planner:", "safety:"):
        assert f"\n{block}" in text
    assert "# mns_shield" in text
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioFormatWarning)
        s = load_scenario(path)
    assert s.fidelity == "corrected" and s.safety.mns_shield is None


def test_unquoted_off_and_other_booleans_in_choices(tmp_path: Path) -> None:
    """``safety.rule5_supervisor: off``, as the docs write it, is YAML's false: it was
    refused as "should be 'current', 'synthesized' or 'off' (got False)". It now reads
    as 'off'; ``on`` (true) is refused with the quoting hint; and the messages of our own
    validators lose pydantic's "Value error, " prefix."""
    from uascollab.scenario import embedded_text, load_scenario

    text = embedded_text("paper")
    assert "rule5_supervisor: current" in text
    off = tmp_path / "off.yaml"
    off.write_text(text.replace("rule5_supervisor: current", "rule5_supervisor: off"))
    assert load_scenario(off).safety.rule5_supervisor == "off"
    on = tmp_path / "on.yaml"
    on.write_text(text.replace("rule5_supervisor: current", "rule5_supervisor: on"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(on)
    assert "unquoted yes, no, on, off, true or false as a boolean: quote it" in str(info.value)
    bad = tmp_path / "model.yaml"
    bad.write_text(text.replace("intention_model: paper", "intention_model: nope"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert "perception.intention_model: unknown intention model 'nope'" in str(info.value)


def test_a_single_uas_as_a_fleet_of_one_keeps_its_vehicle_block() -> None:
    """``Scenario.vehicles`` re-validated a dump of ``uas``, which drops the vehicle's
    internal ``legacy_block`` flag: an old ``{mass: 1, inertia}`` block (the paper's
    rotorless model, exempt from the rotor-lift rule) then failed that rule, and
    ``validate`` crashed with exit 3 (a fuzz test found it)."""
    doc = small_doc()
    doc["uas"]["vehicle"] = {"mass": 1, "inertia": [1.43e-05, 1.43e-05, 2.89e-05]}
    s = scenario_from_document(doc, "<test>")
    (v,) = s.vehicles
    assert v.vehicle is s.uas.vehicle and v.vehicle.legacy_block
    assert (v.name, v.start, v.goal) == ("uas", "U", "G")
