"""Scenario values a fuzzing pass found accepted by ``validate`` that then crashed
``run`` or made it report a meaningless success: each is now refused at its line.

Every case edits one line of an embedded scenario's text, so the expected line number is
found in the text itself (not asked of the loader), and checks that ``validate`` and
``run`` both exit 2 (bad input) naming ``FILE:LINE: field``, never 3 (internal error).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml

from uascollab.cli import main
from uascollab.errors import HumanMotionError, ScenarioError
from uascollab.humans.social_force import MAX_SUBSTEPS, substep_count
from uascollab.scenario import load_scenario, scenario_from_document
from uascollab.scenario.embedded import embedded_names, embedded_text
from uascollab.scenario.loader import MAX_SIMILAR_PROBLEMS, parse_text


def _variant(tmp_path: Path, old: str, new: str, *, name: str = "paper",
             file: str = "case.yaml") -> tuple[Path, int]:
    """The embedded scenario with the one line holding ``old`` changed to hold ``new``;
    returns the file and that line's number (1-based)."""
    lines = embedded_text(name).splitlines()
    hits = [i for i, line in enumerate(lines) if old in line]
    assert len(hits) == 1, f"{old!r} is on lines {hits} of {name}"
    lines[hits[0]] = lines[hits[0]].replace(old, new)
    path = tmp_path / file
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path, hits[0] + 1


def _refused(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Both commands exit 2 without an internal error; returns validate's stderr."""
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    run_err = capsys.readouterr().err
    assert "internal error" not in err + run_err
    assert not (tmp_path / "out").exists()
    return err


# F10: the reachable-set layer's speed window is a (window, n_humans) ring buffer.
@pytest.mark.parametrize("window", ["1000000000", str(10**30), "10001"])
def test_a_huge_speed_window_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], window: str
) -> None:
    path, line = _variant(tmp_path, "mode: paper", f"mode: reachable\n  window: {window}")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line + 1}: safety.window: Input should be less than or equal to 10000" in err


def test_the_speed_window_bound_is_10000_steps(tmp_path: Path) -> None:
    path, _ = _variant(tmp_path, "mode: paper", "mode: reachable\n  window: 10000")
    assert load_scenario(path).safety.window == 10_000
    path, _ = _variant(tmp_path, "mode: paper", "mode: reachable\n  window: 10001")
    with pytest.raises(ScenarioError, match=r"safety\.window"):
        load_scenario(path)


# F11: a social-force walker's speed sets the number of sub-steps of each step.
@pytest.mark.parametrize(("field", "value"), [("speed", "1e308"), ("speed", "10.5"),
                                              ("speed_std", "1e308")])
def test_a_superhuman_walking_speed_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], field: str, value: str
) -> None:
    old = "{name: h1, start: 1, departure_step: 0, dwell_steps: 40, motion: {model: " \
          "social_force, speed_std: 0.03}}"
    motion = f"{field}: {value}" if field == "speed_std" else f"speed: {value}, speed_std: 0.03"
    new = old.replace("speed_std: 0.03", motion)
    path, line = _variant(tmp_path, old, new, name="paper-social")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: humans[0].motion.{field}: Input should be less " \
           "than or equal to 10" in err


def test_substeps_follow_the_half_cell_rule() -> None:
    # h_max = min(0.4, 0.5 * 1 / (1.5 * 1.34)) = 0.2487... s; 5 s / h_max = 20.1.
    assert substep_count(5.0, 1.0, 1.34) == math.ceil(5.0 / (0.5 / (1.5 * 1.34)))
    assert substep_count(5.0, 1.0, 0.1) == math.ceil(5.0 / 0.4)


@pytest.mark.parametrize("speed", [1e308, float("inf")])
def test_too_many_substeps_are_a_motion_error_not_an_overflow(speed: float) -> None:
    with pytest.raises(HumanMotionError, match="sub-steps"):
        substep_count(5.0, 1.0, speed)


def test_tiny_cells_for_a_fast_walker_are_refused_at_validation(tmp_path: Path) -> None:
    old = "{name: h1, start: 1, departure_step: 0, dwell_steps: 40, motion: {model: " \
          "social_force, speed_std: 0.03}}"
    path, line = _variant(tmp_path, old, old.replace("speed_std", "speed: 10, speed_std"),
                          name="paper-social")
    text = path.read_text(encoding="utf-8").replace("cell_size: 1.0", "cell_size: 1.0e-3")
    path.write_text(text, encoding="utf-8")
    # 5 s / (0.5e-3 m / 15 m/s) = 1.5e5 sub-steps per step, over MAX_SUBSTEPS (the
    # smallest cell is 1 mm).
    assert 5.0 / (0.5e-3 / 15.0) > MAX_SUBSTEPS
    with pytest.raises(ScenarioError, match=rf":{line}: humans\[0\]\.motion\.speed: .*sub-steps"):
        load_scenario(path)


# F25: a repeated key is an error naming both lines.
def test_a_repeated_key_names_both_lines(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, line = _variant(tmp_path, "seed: 7", "seed: 7\nseed: 8")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line + 1}: seed: duplicate key (first given at line {line};" in err


def test_a_second_block_is_a_duplicate_key(tmp_path: Path) -> None:
    text = embedded_text("paper")
    first = text.splitlines().index("clock:") + 1
    path = tmp_path / "two_clocks.yaml"
    path.write_text(text + "clock: {dt: 1.0}\n", encoding="utf-8")
    last = len(text.splitlines()) + 1
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.messages == [
        f"{path}:{last}: clock: duplicate key (first given at line {first}; YAML would keep "
        "only the last)"
    ]


def test_a_nested_repeated_key_names_its_field(tmp_path: Path) -> None:
    path, line = _variant(tmp_path, "  z0: 1.0", "  z0: 1.0\n  z0: 2.0")
    with pytest.raises(ScenarioError, match=rf":{line + 1}: uas\.z0: duplicate key "
                       rf"\(first given at line {line};"):
        load_scenario(path)


def test_a_merge_key_is_not_a_duplicate() -> None:
    doc, _ = parse_text("a: &base {x: 1, y: 2}\nb:\n  <<: *base\n  y: 3\n", "<merge>")
    assert doc == {"a": {"x": 1, "y": 2}, "b": {"x": 1, "y": 3}}
    with pytest.raises(ScenarioError) as info:  # only the key written twice is reported
        parse_text("a: &base {x: 1, y: 2}\nb:\n  <<: *base\n  y: 3\n  y: 4\n", "<merge>")
    assert info.value.messages == [
        "<merge>:5: b.y: duplicate key (first given at line 4; YAML would keep only the last)"
    ]


@pytest.mark.parametrize("name", embedded_names())
def test_embedded_scenarios_read_as_before_and_refuse_a_repeated_key(name: str) -> None:
    text = embedded_text(name)
    doc, _ = parse_text(text, name)
    # PyYAML's own loader (which keeps the last of a repeated key) reads the same.
    assert doc == yaml.safe_load(text)
    first_key = next(iter(doc))
    with pytest.raises(ScenarioError, match=f"{first_key}: duplicate key"):
        parse_text(text + f"{first_key}: {doc[first_key]!r}\n", name)


# F27: the tracking controller must tick at least MIN_TICKS_PER_STEP (10) times per
# planner step (it was once; 1 to 10 ticks all ended as numerical failures).
@pytest.mark.parametrize("rate", ["1e-9", "0.1", "0.19", "0.2", "1.99"])
def test_a_controller_slower_than_ten_ticks_per_step_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], rate: str
) -> None:
    path, line = _variant(tmp_path, "control_rate_hz: 100.0", f"control_rate_hz: {rate}")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: uas.control_rate_hz: the tracking controller would tick fewer " \
           "than 10 times per step of clock.dt = 5 s" in err


def test_ten_ticks_per_step_is_the_bound(tmp_path: Path) -> None:
    path, _ = _variant(tmp_path, "control_rate_hz: 100.0", "control_rate_hz: 2.0")
    assert load_scenario(path).uas.control_rate_hz * 5.0 == 10.0
    path, _ = _variant(tmp_path, "control_rate_hz: 100.0", "control_rate_hz: 1.999")
    with pytest.raises(ScenarioError, match=re.escape("need control_rate_hz >= 10 / dt = 2 Hz")):
        load_scenario(path)


@pytest.mark.parametrize("dt", ["1e-300", "1.0e-5"])
def test_a_step_shorter_than_the_fastest_tick_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], dt: str
) -> None:
    path, line = _variant(tmp_path, "dt: 5.0", f"dt: {dt}")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: clock.dt: too short:" in err and "needs dt >= 0.001 s" in err


@pytest.mark.parametrize(("old", "new", "field", "bound"), [
    ("control_rate_hz: 100.0", "control_rate_hz: 1.0e9", "uas.control_rate_hz", "10000"),
    ("dt: 5.0", "dt: 1.0e6", "clock.dt", "3600"),
])
def test_rates_and_steps_have_upper_bounds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, field: str,
    bound: str,
) -> None:
    path, line = _variant(tmp_path, old, new)
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: {field}: Input should be less than or equal to {bound}" in err


# F28: a boolean is not a number, a base-60 literal is not an integer.
@pytest.mark.parametrize(("old", "new", "field", "kind"), [
    ("dt: 5.0", "dt: true", "clock.dt", "number"),
    ("max_steps: 200", "max_steps: true", "clock.max_steps", "integer"),
    ("z0: 1.0", "z0: true", "uas.z0", "number"),
    ("cell_size: 1.0", "cell_size: true", "grid.cell_size", "number"),
    ("seed: 7", "seed: true", "seed", "integer"),
    ("n_tau: 20", "n_tau: false", "planner.n_tau", "integer"),
])
def test_a_boolean_is_not_a_number(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, field: str,
    kind: str,
) -> None:
    path, line = _variant(tmp_path, old, new)
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: {field}: Input should be a valid {kind}, not a boolean" in err


def test_a_boolean_cell_coordinate_is_refused(tmp_path: Path) -> None:
    lines = embedded_text("paper").splitlines()
    line = next(i for i, t in enumerate(lines) if "cell: [" in t)
    first = lines[line].split("cell: [", 1)[1].split(",", 1)[0]
    lines[line] = lines[line].replace(f"cell: [{first},", "cell: [true,", 1)
    path = tmp_path / "bool_cell.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=rf":{line + 1}: workstations\[\d+\]\.cell\[0\]: "
                       "Input should be a valid integer, not a boolean"):
        load_scenario(path)


def test_a_base_60_step_budget_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, line = _variant(tmp_path, "max_steps: 200", "max_steps: 1:20")
    assert yaml.safe_load("max_steps: 1:20") == {"max_steps": 80}  # YAML 1.1's reading
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: clock.max_steps: Input should be a valid integer (a base-60 " \
           "number such as 1:20 is not read as a number) (got '1:20')" in err


def test_base_60_literals_stay_text() -> None:
    doc, _ = parse_text("a: 1:20\nb: -1:30:00\nc: 1:20.5\nd: 190\n", "<b60>")
    assert doc == {"a": "1:20", "b": "-1:30:00", "c": "1:20.5", "d": 190}


def test_an_explicit_number_tag_does_not_bring_back_yaml_1_1_numbers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``!!int 024`` was octal 20 and ``!!float 3:20`` base-60 200.0 (PyYAML's
    constructors), past the plain-decimal rule; now text, which a number field
    refuses, while a decimal under a tag still reads as its number."""
    doc, _ = parse_text("a: !!int 0777\nb: !!int 0x1F\nc: !!float 1:20\nd: !!int 1_000\n"
                        "e: !!int -12\nf: !!float 7\ng: !!float 1e-3\nh: !!float .inf\n",
                        "<tags>")
    assert doc == {"a": "0777", "b": "0x1F", "c": "1:20", "d": "1_000", "e": -12,
                   "f": 7.0, "g": 1e-3, "h": math.inf}
    assert yaml.safe_load("a: !!int 0777") == {"a": 511}  # PyYAML's own loader unchanged
    path, line = _variant(tmp_path, "n_tau: 20", "n_tau: !!int 024")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: planner.n_tau: Input should be a valid integer (got '024')" in err


def test_exponents_are_floats_as_in_yaml_1_2() -> None:
    text = "a: 1e-9\nb: 1.5e3\nc: 2E+2\nd: 1.0e+9\ne: 1e\nf: 0.5\n"
    assert yaml.safe_load(text)["a"] == "1e-9"  # YAML 1.1 reads it as text
    doc, _ = parse_text(text, "<exp>")
    assert doc == {"a": 1e-9, "b": 1500.0, "c": 200.0, "d": 1e9, "e": "1e", "f": 0.5}


def test_a_float_is_not_an_integer(tmp_path: Path) -> None:
    path, line = _variant(tmp_path, "max_steps: 200", "max_steps: 200.0")
    with pytest.raises(ScenarioError, match=rf":{line}: clock\.max_steps: Input should be a "
                       "valid integer"):
        load_scenario(path)


# F22: many humans with one problem each give a short error.
def _many_humans_doc(n: int) -> dict[str, object]:
    doc, _ = parse_text(embedded_text("paper"), "paper")
    humans = [{**doc["humans"][i % 5], "name": f"h{i}", "start": "nowhere"} for i in range(n)]
    return {**doc, "humans": humans}


def test_repeated_problems_are_summarised() -> None:
    n = 10_000
    with pytest.raises(ScenarioError) as info:
        scenario_from_document(_many_humans_doc(n), "<many>")
    messages = info.value.messages
    unknown = [m for m in messages if m.startswith("<many>: humans[")]
    assert len(unknown) == MAX_SIMILAR_PROBLEMS
    assert f"... and {n - MAX_SIMILAR_PROBLEMS:,} more like it (humans[*].start: unknown " \
           "workstation)" in messages
    assert len(messages) < 60


def test_a_repeated_schema_problem_is_summarised() -> None:
    doc = _many_humans_doc(1_000)
    doc["humans"] = [{**h, "start": 1, "dwell_steps": True} for h in doc["humans"]]  # type: ignore[attr-defined, union-attr]
    with pytest.raises(ScenarioError) as info:
        scenario_from_document(doc, "<many>")
    assert info.value.messages[MAX_SIMILAR_PROBLEMS] == (
        f"... and {1_000 - MAX_SIMILAR_PROBLEMS:,} more like it (humans[*].dwell_steps: Input "
        "should be a valid integer, not a boolean (true/false))")


# F18: names and labels are bounded.
@pytest.mark.parametrize("length", [201, 10_000_000])
def test_a_long_name_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], length: int
) -> None:
    path, line = _variant(tmp_path, "name: paper", "name: " + "x" * length)
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line}: name: String should have at most 200 characters" in err
    assert len(err) < 1_000  # the value is quoted cut short


def test_names_are_bounded_at_200_characters(tmp_path: Path) -> None:
    path, _ = _variant(tmp_path, "name: paper", "name: " + "x" * 200)
    assert load_scenario(path).name == "x" * 200
    path, _ = _variant(tmp_path, "name: paper", "name: " + "x" * 201)
    with pytest.raises(ScenarioError, match="at most 200 characters"):
        load_scenario(path)


def test_a_long_workstation_id_is_refused(tmp_path: Path) -> None:
    path, line = _variant(tmp_path, "name: h1,", "name: " + "h" * 201 + ",",
                          name="paper-social")
    with pytest.raises(ScenarioError, match=rf":{line}: humans\[0\]\.name: String should have "
                       "at most 200 characters"):
        load_scenario(path)


@pytest.mark.parametrize(("key", "shown"), [("~", "planner.null"), ("null", "planner.null"),
                                            ("true", "planner.true"), ("1.5", "planner.1.5"),
                                            ("3", "planner.3")])
def test_a_key_that_is_not_text_is_named_on_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str, shown: str
) -> None:
    """pydantic's location holds str(key), and 1 for ``true``: the message said
    "planner.None" or "planner[1]" on the planner: line, not the key's."""
    path, line = _variant(tmp_path, "  gamma: 0.95", f"  gamma: 0.95\n  {key}: 3")
    err = _refused(path, tmp_path, capsys)
    assert f"{path}:{line + 1}: {shown}: a key must be text: quote it" in err, err
