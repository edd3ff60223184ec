"""Findings of the fuzzing pass on ``sweep`` and ``sweep-report`` (F5, F12, F16, F17,
F23, F24, F26, F31, F32): bad input is one clear line and exit code 2, and a refused
folder is left exactly as it was."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest

from uascollab.cli import main
from uascollab.errors import ScenarioError, SweepError
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sweep.report import summarise
from uascollab.sweep.runner import run_sweep
from uascollab.sweep.spec import parse_vary
from uascollab.sweep.store import read_results

PART = Path("results") / "part-000000.parquet"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def base_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A valid 4-run sweep of the deterministic run function (one part, no journal rows)."""
    from sweep_workloads import det_run

    out = tmp_path_factory.mktemp("base") / "sweep"
    run_sweep("paper", out, runs=4, run_fn=det_run, workers=1, batch_size=64)
    (out / ".sweep.lock").unlink()
    return out


def _copy(base: Path, tmp_path: Path) -> Path:
    dest = tmp_path / "sweep"
    shutil.copytree(base, dest, symlinks=True)
    return dest


def _snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file bytes, or the kind of a non-regular entry."""
    snap: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            snap[rel] = "link:" + os.readlink(p)
        elif p.is_dir():
            snap[rel] = "dir"
        elif p.is_file():
            snap[rel] = p.read_bytes()
        else:
            snap[rel] = "special"
    return snap


def _report(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["sweep-report", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err
    return lines[0]


# ------------------------------------------------------------------ F17: damaged parts


def _damage_part(d: Path, kind: str) -> None:
    part = d / PART
    good = pq.read_table(part)
    if kind == "empty":
        part.write_bytes(b"")
    elif kind == "truncated":
        part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    elif kind == "random":
        part.write_bytes(os.urandom(3000))
    elif kind == "csv":
        pcsv.write_csv(good, part)
    elif kind == "wrong_schema":
        pq.write_table(pa.table({"x": [1, 2], "y": ["a", "b"]}), part)
    elif kind == "all_strings":
        pq.write_table(pa.table({c: pa.array([str(v) for v in good[c].to_pylist()])
                                 for c in good.column_names}), part)
    elif kind == "null_keys":
        pq.write_table(pa.table({c: pa.nulls(good.num_rows, good[c].type)
                                 for c in good.column_names}), part)
    elif kind == "fifo":
        part.unlink()
        os.mkfifo(part)
    elif kind == "symlink_loop":
        part.unlink()
        part.symlink_to(part.name)
    elif kind == "folder":
        part.unlink()
        part.mkdir()
    else:  # pragma: no cover
        raise AssertionError(kind)


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("empty", "not a readable Parquet file"),
        ("truncated", "not a readable Parquet file"),
        ("random", "not a readable Parquet file"),
        ("csv", "not a readable Parquet file"),
        ("wrong_schema", "column 'run_index' is missing"),
        ("all_strings", "column 'run_index' has type string"),
        ("null_keys", "column 'run_index' is null in 4 of 4 rows"),
        ("fifo", "not a regular file"),
        ("symlink_loop", "symbolic link loop"),
        ("folder", "is a folder"),
    ],
)
def test_damaged_part_is_exit_2_naming_the_part(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str,
    reason: str,
) -> None:
    d = _copy(base_sweep, tmp_path)
    _damage_part(d, kind)
    before = _snapshot(d)
    code, _, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    line = _one_error_line(err)
    assert "part-000000.parquet" in line and reason in line
    assert _snapshot(d) == before


def test_part_with_other_columns_than_the_first_is_refused(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    pq.write_table(pa.table({"run_index": [9], "planner": ["mdp"], "foo": [1.0]}),
                   d / "results" / "part-000001.parquet")
    code, _, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    line = _one_error_line(err)
    assert "part-000001.parquet" in line and "missing 'seed'" in line and "'foo'" in line


def test_sweep_resume_on_a_damaged_part_is_exit_2_and_changes_nothing(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    _damage_part(d, "truncated")
    before = _snapshot(d)
    argv = ["sweep", "paper", "--runs", "4", "--run-fn", "sweep_workloads:det_run",
            "--workers", "1", "--out", str(d), "--no-progress"]
    assert main(argv) == 2
    assert "part-000000.parquet" in _one_error_line(capsys.readouterr().err)
    after = _snapshot(d)
    after.pop(".sweep.lock", None)  # the lock is taken once the folder is known to be ours
    assert after == before


# ------------------------------------------------------------ F17: journal and manifest


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        (b"\xff\xfe\x00\n", "not UTF-8"),
        (b'{"run_index": "abc", "planner": "mdp"}\n', "field 'run_index' is 'abc'"),
        (b'{"foo": 1}\n', "field 'run_index' is missing"),
        (b'[1, 2]\n{"run_index": 0, "planner": "mdp"}\n', "expected a JSON object"),
        (b'{"run_index": 7, "seed": 7, "planner": 3}\n', "field 'planner' is 3"),
        # a NOT NULL column of the parts: conform_rows refused it naming neither
        # the file nor the line ("result row 0: column 'seed' needs an integer")
        (b'{"run_index": 7, "planner": "mdp", "error": "x"}\n', "field 'seed' is missing"),
        (b'{"run_index": 7, "seed": null, "planner": "mdp"}\n', "field 'seed' is None"),
    ],
)
def test_damaged_journal_is_exit_2_naming_line_and_field(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes,
    reason: str,
) -> None:
    d = _copy(base_sweep, tmp_path)
    (d / "journal.jsonl").write_bytes(content)
    code, _, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    line = _one_error_line(err)
    assert "journal.jsonl" in line and reason in line


def test_journal_value_of_the_wrong_type_without_parts_is_refused(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    (d / PART).unlink()
    row = {"run_index": 0, "seed": 0, "planner": "mdp", "status": "reached_goal",
           "min_separation_m": "far"}
    (d / "journal.jsonl").write_text(json.dumps(row) + "\n")
    code, _, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    line = _one_error_line(err)
    assert "'min_separation_m'" in line and "'far'" in line and "expected numbers" in line


def test_bad_middle_journal_line_is_refused_but_a_torn_last_line_skipped(
    base_sweep: Path, tmp_path: Path
) -> None:
    d = _copy(base_sweep, tmp_path)
    good = {"run_index": 10, "seed": 10, "planner": "mdp", "status": "reached_goal",
            "min_separation_m": 1.0}
    later = {**good, "run_index": 12, "seed": 12}
    journal = d / "journal.jsonl"
    journal.write_text(json.dumps(good) + '\n{"run_index": 11, "pla\n' + json.dumps(later)
                       + "\n")
    with pytest.raises(SweepError, match=r"journal\.jsonl.* line 2: not JSON"):
        read_results(d)
    journal.write_text(json.dumps(good) + '\n{"run_index": 11, "pla')  # killed mid-write
    assert read_results(d)["run_index"].to_pylist() == [0, 1, 2, 3, 10]


@pytest.mark.parametrize(
    ("write", "reason"),
    [
        ("folder", "is a folder"),
        ("[1, 2]", "expected a JSON object, got list"),
        ('{"command": [1]}', "field 'command' is [1]"),
        ('{"command": {"runs": "x", "planners": ["mdp"]}}', "field 'command.runs' is 'x'"),
        ('{"command": {"runs": 3, "planners": 5}}', "field 'command.planners' is 5"),
    ],
)
def test_damaged_manifest_is_exit_2_naming_the_field(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], write: str,
    reason: str,
) -> None:
    d = _copy(base_sweep, tmp_path)
    manifest = d / "manifest.json"
    manifest.unlink()
    if write == "folder":
        manifest.mkdir()
    else:
        manifest.write_text(write)
    code, _, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    line = _one_error_line(err)
    assert "manifest.json" in line and reason in line


def test_dir_that_is_a_file_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    f = tmp_path / "scenario.yaml"
    f.write_text("name: x\n")
    for target in (str(f), os.devnull):
        code, _, err = _report(capsys, target, "--no-plot")
        assert code == 2
        assert "not a sweep folder" in _one_error_line(err)
    assert f.read_text() == "name: x\n"


# ------------------------------------------------------------ F31: missing columns


def test_missing_status_column_is_refused(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    pq.write_table(pq.read_table(d / PART).drop(["status"]), d / PART)
    code, out, err = _report(capsys, str(d), "--no-plot")
    assert code == 2
    assert "success" not in out
    assert "column 'status' is missing" in _one_error_line(err)
    # without a status column the rates of runs that all raised are still well defined
    table = pa.table({"run_index": [0, 1], "planner": ["mdp", "mdp"],
                      "error": ["ValueError: a", "ValueError: b"]})
    (group,) = summarise(table)
    assert (group.n, group.failure_rate, group.success_rate) == (2, 1.0, 0.0)


def test_null_status_of_a_run_that_did_not_raise_is_refused() -> None:
    table = pa.table({"run_index": [0, 1], "planner": ["mdp", "mdp"],
                      "status": ["reached_goal", None], "error": [None, None]})
    with pytest.raises(SweepError, match=r"'status' is null in 1 runs .*run_index 1"):
        summarise(table)


# ------------------------------------------------------------------ F32: --out


def test_out_without_suffix_prints_the_file_written(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    target = tmp_path / "figure"
    code, out, _ = _report(capsys, str(d), "--out", str(target))
    assert code == 0
    written = tmp_path / "figure.png"
    assert f"figure: {written}" in out
    assert written.read_bytes()[:8] == PNG_MAGIC
    assert not target.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        ("txt", "format '.txt' is not supported"),
        ("json", "format '.json' is not supported"),
        ("parquet", "format '.parquet' is not supported"),
        ("folder", "is a folder"),
        ("missing_parent", "does not exist"),
        ("in_results", "inside the sweep's results folder"),
        ("fifo", "not a regular file"),
    ],
)
def test_bad_out_is_exit_2_before_anything_is_written(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], make: str,
    reason: str,
) -> None:
    d = _copy(base_sweep, tmp_path)
    outs = tmp_path / "outs"
    outs.mkdir()
    target = {
        "txt": outs / "r.txt", "json": outs / "r.json", "parquet": outs / "r.parquet",
        "folder": outs, "missing_parent": outs / "nope" / "r.png",
        "in_results": d / "results" / "r.png", "fifo": outs / "pipe",
    }[make]
    if make == "fifo":
        os.mkfifo(target)
    before, before_outs = _snapshot(d), _snapshot(outs)
    code, _, err = _report(capsys, str(d), "--out", str(target))
    assert code == 2
    assert reason in _one_error_line(err)
    assert _snapshot(d) == before and _snapshot(outs) == before_outs


def test_out_device_is_refused_and_no_sibling_created(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    sibling = Path(os.devnull + ".png")
    if sibling.exists():
        pytest.skip(f"{sibling} exists already")
    try:
        code, _, err = _report(capsys, str(d), "--out", os.devnull)
        assert code == 2
        assert "not a regular file" in _one_error_line(err)
        assert not sibling.exists()
    finally:
        if sibling.exists():  # only ever made by a broken build: do not leave it in /dev
            sibling.unlink()


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "0"])
def test_collision_distance_must_be_finite_and_positive(
    base_sweep: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    code, out, err = _report(capsys, str(base_sweep), "--no-plot",
                             "--collision-distance", value)
    assert code == 2
    assert "finite number > 0" in err and "success" not in out
    with pytest.raises(SweepError, match="finite"):
        summarise(read_results(base_sweep), collision_distance=float(value))


# ------------------------------------------------------- F23, F24: folders of `sweep`


def _sweep_argv(out: Path, *extra: str) -> list[str]:
    return ["sweep", "paper", "--runs", "1", "--run-fn", "sweep_workloads:det_run",
            "--workers", "1", "--out", str(out), "--no-progress", *extra]


def test_bad_scheduler_leaves_no_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    pytest.importorskip("distributed")
    out = tmp_path / "new" / "sweep"
    assert main(_sweep_argv(out, "--scheduler", "::::")) == 2
    assert "--scheduler '::::'" in _one_error_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def test_failure_after_creating_removes_only_what_was_created(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sweep_workloads import det_run

    from uascollab.sweep import runner

    def boom(*args: object, **kwargs: object) -> int:
        raise SweepError("synthetic failure before any run finished")

    monkeypatch.setattr(runner, "run_local", boom)
    out = tmp_path / "a" / "b"
    with pytest.raises(SweepError, match="synthetic"):
        run_sweep("paper", out, runs=2, run_fn=det_run, workers=1)
    assert list(tmp_path.iterdir()) == []
    # An existing empty folder is kept (it was not created by this invocation).
    out.mkdir(parents=True)
    with pytest.raises(SweepError, match="synthetic"):
        run_sweep("paper", out, runs=2, run_fn=det_run, workers=1)
    assert out.is_dir()


def test_non_sweep_folder_is_refused_without_a_lock_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "precious.txt").write_text("keep")
    before = _snapshot(out)
    assert main(_sweep_argv(out)) == 2
    assert "not empty and has no manifest.json" in _one_error_line(capsys.readouterr().err)
    assert _snapshot(out) == before


def test_other_sweeps_folder_and_lock_are_left_alone(
    base_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _copy(base_sweep, tmp_path)
    (d / ".sweep.lock").write_text("pid 12345 on otherhost\n")
    before = _snapshot(d)
    assert main(_sweep_argv(d, "--seed", "5")) == 2
    assert "holds a different sweep" in _one_error_line(capsys.readouterr().err)
    assert _snapshot(d) == before


def test_out_a_link_to_nothing_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It was the bare OSError text "error: 'link': File exists" (which option? what
    exists?), from mkdir on the link."""
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    argv = ["sweep", "paper", "--runs", "1", "--workers", "1", "--out", str(link),
            "--no-progress"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "--out" in line and "symbolic link to nothing" in line
    assert os.path.islink(link) and not (tmp_path / "nowhere").exists()


def test_too_long_out_name_is_refused_before_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sweep_workloads import det_run

    out = tmp_path / ("n" * 300)
    with pytest.raises(SweepError, match="300 bytes"):
        run_sweep("paper", out, runs=1, run_fn=det_run, workers=1)
    assert list(tmp_path.iterdir()) == []
    assert main(_sweep_argv(out)) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert "--out" in err and len(err) < 400
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ F26, F5, F16: --vary


def test_every_listed_vary_value_is_checked_up_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "2", "--workers", "1", "--vary",
            "planner.c0=[1,-1]", "--out", str(out), "--no-progress"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr().err.split("\n  ")[0])
    assert "planner.c0=[1,-1]" in line and "value -1" in line
    assert not out.exists()
    # the value is really invalid, checked independently of the sweep
    with pytest.raises(ScenarioError, match="greater than 0"):
        apply_overrides(load_embedded("paper"), {"planner.c0": -1})


@pytest.mark.parametrize(("spec", "bad"), [("planner.c0=[1,true]", "value True"),
                                         ("planner.n_tau=[20,20.0]", "value 20.0")])
def test_a_value_equal_to_a_valid_one_of_another_type_is_still_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spec: str, bad: str
) -> None:
    """``1 == 1.0 == True`` in Python: the per-process scenario cache was keyed on the
    values alone, so ``true`` reused the ``c0 = 1`` scenario (validation refuses a
    boolean number) and the sweep ran, its row saying ``true`` for a run made with 1."""
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "2", "--workers", "1", "--vary", spec,
            "--out", str(out), "--no-progress"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr().err.split("\n  ")[0])
    assert spec in line and bad in line
    assert not out.exists()


def test_a_worker_does_not_reuse_the_scenario_of_an_equal_value_of_another_type() -> None:
    """What a worker process runs: after ``c0 = 1``, a run with ``c0 = true`` is
    refused as validation refuses it, not run with the cached ``c0 = 1`` scenario."""
    from uascollab.sweep.plan import RunSpec
    from uascollab.sweep.worker import check_simulation

    one = check_simulation(RunSpec(0, 0, "mdp", "paper", (("planner.c0", 1),)))
    assert one.planner.c0 == 1
    with pytest.raises(ScenarioError, match="not a boolean"):
        check_simulation(RunSpec(1, 1, "mdp", "paper", (("planner.c0", True),)))


def test_choice_candidates_are_checked_up_front(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"value -2"):
        run_sweep("paper", tmp_path / "s", runs=2, workers=1,
                  vary=["planner.c0=choice(1,-2)"])
    assert not (tmp_path / "s").exists()


def test_huge_integer_in_vary_is_a_short_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    option = "planner.c0=[1" + "0" * 5000 + "]"
    with pytest.raises(SweepError, match="too many to be a value") as info:
        parse_vary(option)
    assert len(str(info.value)) < 300
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "2", "--vary", option, "--out", str(out),
            "--no-progress"]
    assert main(argv) == 2
    assert len(_one_error_line(capsys.readouterr().err)) < 300
    assert not out.exists()


def test_deep_vary_path_is_a_clear_error(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    option = "a." * 1000 + "b=[1]"
    with pytest.raises(SweepError, match="1,001 dot-separated parts"):
        parse_vary(option)
    argv = ["sweep", "paper", "--runs", "2", "--vary", option, "--out",
            str(tmp_path / "s"), "--no-progress"]
    assert main(argv) == 2
    assert len(_one_error_line(capsys.readouterr().err)) < 300


def test_apply_overrides_bounds_the_path_depth() -> None:
    scenario = load_embedded("paper")
    with pytest.raises(ScenarioError, match="more than 32"):
        apply_overrides(scenario, {"a." * 5000 + "b": 1})
    # a path within the bound still works
    changed = apply_overrides(scenario, {"planner.c0": 3.0})
    assert changed.planner.c0 == 3.0
