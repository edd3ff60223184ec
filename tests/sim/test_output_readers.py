"""A run's files read by readers the project did not write: a strict JSON parser,
pandas (both Parquet engines), DuckDB and the standard library's HTML parser, on
unusual but valid runs (a diverged flight, no humans, a timeout, a UAS that waits on
the ground)."""

from __future__ import annotations

import json
import warnings
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import duckdb
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from uascollab.cli import main
from uascollab.report.html import render_report
from uascollab.scenario import scenario_from_document
from uascollab.sim import simulate
from uascollab.sim.artifacts import write_run_files
from uascollab.sim.fleet_loop import simulate_fleet_scenario
from uascollab.sim.fleet_result import per_uas_cell, write_fleet_outputs


def strict_loads(text: str) -> Any:
    def refuse(word: str) -> Any:
        raise ValueError(f"not JSON: {word}")

    return json.loads(text, parse_constant=refuse)


def doc(*, humans: bool = True, max_steps: int = 16) -> dict[str, Any]:
    """A 6x6 scenario (one human, or none) that runs in tens of milliseconds."""
    return {
        "name": "tiny, \"quoted\"", "seed": 1,
        "grid": {"n_x": 6, "n_y": 6, "cell_size": 1.0},
        "obstacles": {"cells": [[3, 3]]},
        "workstations": [{"id": "a", "cell": [1, 1]}, {"id": "b", "cell": [6, 6]},
                         {"id": "c", "cell": [1, 6]}, {"id": "d", "cell": [6, 1]}],
        "petri": {
            "transitions": ["hcd", "uab"] if humans else ["uab"],
            "human_arcs": [["c", "hcd"], ["hcd", "d"]] if humans else [],
            "uas_arcs": [["a", "uab"], ["uab", "b"]],
            "marking": {"human": {"c": 1} if humans else {}, "uas": {"a": 1}},
        },
        "humans": [{"name": "h1", "start": "c", "destination": "d"}] if humans else [],
        "uas": {"start": "a", "goal": "b", "z0": 1.0, "control_rate_hz": 20.0},
        "clock": {"dt": 1.0, "max_steps": max_steps},
        "planner": {"n_tau": 4},
    }


def test_metrics_json_of_a_diverged_flight_is_strict_json(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A flight whose state turned NaN (a diverged controller) makes the minimum
    separation and the tracking error NaN; ``metrics.json`` held the bare word ``NaN``,
    which no strict JSON reader accepts. It holds ``null`` now."""
    import dataclasses

    import uascollab.control.flight as flight

    fly = flight.fly_path

    def diverged(*args: Any, **kwargs: Any) -> Any:
        res = fly(*args, **kwargs)
        res.r[len(res.r) // 2:] = np.nan
        return dataclasses.replace(res, rms_error_m=float("nan"), max_error_m=float("nan"))

    monkeypatch.setattr(flight, "fly_path", diverged)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN positions cast to cells
        result = simulate(scenario_from_document(doc(), "<tiny>"), seed=1)
    assert np.isnan(result.metrics["min_separation_m"])  # the run's own value
    assert np.isnan(result.metrics["tracking_rms_m"])
    write_run_files(result, tmp_path, command=["uascollab", "run"])
    got = strict_loads((tmp_path / "metrics.json").read_text())
    assert got["min_separation_m"] is None and got["tracking_rms_m"] is None
    assert got["status"] == result.metrics["status"] == "numerical_failure"
    assert got["steps"] == result.metrics["steps"]
    # the Parquet files keep the NaN (Parquet has it): DuckDB reads it back
    [(nan_rows,)] = duckdb.sql(f"SELECT count(*) FROM '{tmp_path / 'ticks.parquet'}' "
                               "WHERE isnan(r_x_m)").fetchall()
    assert nan_rows == np.isnan(result.r[:, 0]).sum() > 0


def _schema(path: Path) -> dict[str, str]:
    return {f.name: str(f.type) for f in pq.read_schema(path)}


def test_trace_parquet_has_one_schema_with_or_without_humans_and_ticks(tmp_path: Path) -> None:
    """``SimResult.write``'s ``trace.parquet`` was typed from its values: a run without
    humans had ``list<null>`` human columns and an untracked run ``null`` tick columns."""
    with_all = simulate(scenario_from_document(doc(), "<a>"), seed=1)
    bare = simulate(scenario_from_document(doc(humans=False), "<b>"), seed=1, track=False)
    with_all.write(tmp_path / "a")
    bare.write(tmp_path / "b")
    a, b = _schema(tmp_path / "a" / "trace.parquet"), _schema(tmp_path / "b" / "trace.parquet")
    assert a == b
    assert not [n for n, t in b.items() if "null" in t]
    rel = duckdb.sql(f"SELECT human_x, r_x FROM '{tmp_path / 'b' / 'trace.parquet'}'")
    assert list(map(str, rel.types)) == ["BIGINT[]", "DOUBLE"]
    assert rel.fetchall() == [([], None)] * len(bare.k)


def _pandas(path: Path, engine: str) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pandas deprecates the fastparquet engine
        return pd.read_parquet(path, engine=engine)


def _fleet(departure: int) -> dict[str, Any]:
    return {
        "name": "pair", "seed": 0, "grid": {"n_x": 6, "n_y": 6, "cell_size": 1.0},
        "workstations": [{"id": i + 1, "cell": c}
                         for i, c in enumerate([[1, 1], [6, 6], [1, 6], [6, 1]])],
        "petri": {"transitions": ["u1_2", "u3_4"], "human_arcs": [],
                  "uas_arcs": [[1, "u1_2"], ["u1_2", 2], [3, "u3_4"], ["u3_4", 4]],
                  "marking": {"human": {}, "uas": {1: 1, 3: 1}}},
        "humans": [],
        "uas": [{"name": "a", "start": 1, "goal": 2},
                {"name": "b", "start": 3, "goal": 4, "departure_step": departure}],
        "clock": {"dt": 5.0, "max_steps": 20}, "planner": {"n_tau": 12},
    }


def test_fleet_steps_cells_have_one_pandas_dtype(tmp_path: Path) -> None:
    """``x_cell`` is null while a UAS is not in the air: pandas read the column as int64
    in a fleet whose UAS all flew from step 0 and as float64 in one where a UAS waited
    (fastparquet too). Both are pandas' nullable ``Int64`` now, with the same values."""
    frames = {}
    for departure in (0, 3):
        result = simulate_fleet_scenario(scenario_from_document(_fleet(departure), "<f>"),
                                         seed=0, track=False)
        out = tmp_path / f"d{departure}"
        result.write(out)
        frames[departure] = out / "fleet_steps.parquet"
    ref = pq.read_table(frames[3]).to_pydict()
    assert None in ref["x_cell"]  # the waiting UAS
    for engine in ("pyarrow", "fastparquet"):
        a, b = _pandas(frames[0], engine), _pandas(frames[3], engine)
        for col in ("k", "x_cell", "y_cell", "rank", "airborne"):
            assert str(a[col].dtype) == str(b[col].dtype), (engine, col)
        assert str(b["x_cell"].dtype) == "Int64" and str(b["k"].dtype) == "int64"
        assert [None if pd.isna(v) else int(v) for v in b["x_cell"]] == ref["x_cell"]


class _Cells(HTMLParser):
    """Text of every ``<td>`` keyed by its row's ``<th>``."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: dict[str, str] = {}
        self._th: str | None = None
        self._tag: str | None = None

    def handle_starttag(self, tag: str, attrs: Any) -> None:
        self._tag = tag

    def handle_data(self, data: str) -> None:
        if self._tag == "th":
            self._th = data
        elif self._tag == "td" and self._th is not None:
            self.rows[self._th] = data

    def handle_endtag(self, tag: str) -> None:
        self._tag = None


def test_report_shows_a_dash_for_no_value_and_na_for_nan() -> None:
    """A timeout has no time to goal and a scenario without humans no separation: the
    report's table showed the JSON word ``null``; a NaN in the fleet's per-UAS table
    showed ``nan``."""
    result = simulate(scenario_from_document(doc(humans=False, max_steps=2), "<t>"),
                      seed=1, track=False)
    assert result.metrics["time_to_goal_s"] is None
    assert result.metrics["min_separation_m"] is None
    page = render_report(title="t", metrics=result.metrics, figures={})
    parser = _Cells()
    parser.feed(page)
    assert parser.rows["time_to_goal_s"] == "\u2014"
    assert parser.rows["min_separation_m"] == "\u2014"
    assert parser.rows["steps"] == "2"
    assert not [k for k, v in parser.rows.items() if v in ("null", "nan", "None")]
    assert per_uas_cell(float("nan"), "-") == "n/a"
    assert per_uas_cell(None, "-") == "-" and per_uas_cell(0.12345, "-") == "0.123"


def _csv_types(path: Path) -> dict[str, str]:
    rel = duckdb.sql(f"SELECT * FROM read_csv_auto('{path}')")
    return dict(zip(rel.columns, map(str, rel.types), strict=True))


def test_compare_csv_columns_have_one_type_in_every_comparison(tmp_path: Path) -> None:
    """Two comparisons of the same planners: with a human (separations known, success
    1.0 for each planner) and without (no separation at all). ``summary.csv`` wrote the
    mean 1.0 as ``1`` (int64 for pandas in one comparison, float64 in another) and
    ``runs.csv`` an empty ``min_separation_m`` column (DuckDB: VARCHAR)."""
    outs = {}
    for humans in (True, False):
        path = tmp_path / f"s{int(humans)}.yaml"
        path.write_text(json.dumps(doc(humans=humans)))
        out = tmp_path / f"c{int(humans)}"
        assert main(["-q", "compare", str(path), "--seeds", "1", "--planners", "mdp,astar",
                     "--out", str(out)]) == 0
        outs[humans] = out
    for name in ("runs.csv", "summary.csv"):
        pandas_types = [dict(pd.read_csv(outs[h] / name).dtypes.astype(str)) for h in outs]
        duck_types = [_csv_types(outs[h] / name) for h in outs]
        assert pandas_types[0] == pandas_types[1], name
        assert duck_types[0] == duck_types[1], name
    summary = pd.read_csv(outs[True] / "summary.csv")
    assert summary["success_mean"].tolist() == [1.0, 1.0]  # whole numbers, still floats
    assert str(summary["runs"].dtype) == "int64" and summary["runs"].tolist() == [1, 1]
    assert _csv_types(outs[False] / "runs.csv")["min_separation_m"] == "DOUBLE"
    assert pd.read_csv(outs[False] / "runs.csv")["min_separation_m"].isna().all()
    runs = pd.read_csv(outs[True] / "runs.csv")
    direct = simulate(scenario_from_document(doc(), "<d>"), planner="astar", seed=0,
                      track=False).metrics
    row = runs[runs["planner"] == "astar"].iloc[0]
    assert row["min_separation_m"] == pytest.approx(direct["min_separation_m"])
    assert int(row["steps"]) == direct["steps"]


def test_compare_summary_of_whole_means_is_read_as_floats(tmp_path: Path) -> None:
    """A comparison whose means and worst cases are all whole numbers (one seed each):
    ``summary.csv`` wrote ``1.0`` as ``1``, so pandas read ``success_mean`` as int64
    here and float64 in a comparison with a mean of 0.5 (DuckDB: BIGINT, DOUBLE). Every
    column but ``planner`` and ``runs`` is now written with a decimal point or as
    ``nan`` and read as float64 / DOUBLE."""
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps(doc()))
    out = tmp_path / "c"
    assert main(["-q", "compare", str(path), "--seeds", "1", "--planners", "mdp,astar",
                 "--out", str(out)]) == 0
    runs = pd.read_csv(out / "runs.csv")
    summary = pd.read_csv(out / "summary.csv")
    floats = [c for c in summary.columns if c not in ("planner", "runs")]
    assert floats and {str(summary[c].dtype) for c in floats} == {"float64"}
    assert str(summary["runs"].dtype) == "int64"
    assert {t for c, t in _csv_types(out / "summary.csv").items() if c in floats} == {"DOUBLE"}
    _header, *lines = (out / "summary.csv").read_text().splitlines()
    for line in lines:  # no quoted field holds a comma: planner names
        for cell in line.split(",")[2:]:
            assert "." in cell or "e" in cell or cell == "nan", line
    for planner, row in zip(summary["planner"], summary.itertuples(), strict=True):
        mine = runs[runs["planner"] == planner]
        assert row.success_mean == mine["success"].mean()
        assert row.steps_mean == float(mine["steps"].iloc[0])
    assert summary["success_mean"].tolist() == [1.0, 1.0]  # whole: the case of the test


def test_results_write_into_a_folder_given_as_text(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """``SimResult.write("dir")`` and ``FleetSimResult.write("dir")`` raised
    ``AttributeError: 'str' object has no attribute 'mkdir'`` (a docs audit); the other
    writers of the API take text paths. The files written are those of a ``Path``."""
    monkeypatch.chdir(tmp_path)
    run = simulate(scenario_from_document(doc(), "<a>"), seed=1, track=False)
    fleet = simulate_fleet_scenario(scenario_from_document(_fleet(0), "<f>"), seed=0,
                                    track=False)
    for name, result in (("single", run), ("fleet", fleet)):
        written = result.write(name)
        assert written and all(p.is_file() and p.parent == Path(name) for p in written)
        by_path = result.write(tmp_path / f"{name}_path")
        assert [p.name for p in written] == [p.name for p in by_path]
        assert json.loads((Path(name) / "metrics.json").read_text()) == json.loads(
            (tmp_path / f"{name}_path" / "metrics.json").read_text())
    outputs = write_fleet_outputs(fleet, "fleet_outputs", plots=False)
    assert {p.name for p in outputs} == {p.name for p in fleet.write(tmp_path / "f2")}
