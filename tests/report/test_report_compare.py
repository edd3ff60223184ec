"""Planner comparison: mean / worst-case summary against a plain-Python second method."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import ReportError
from uascollab.report import figures

PLANNERS = ["mdp", "astar", "tdastar", "stochastic-mdp"]
METRICS = ["min_separation_m", "mns_intrusions", "tracking_rms_m"]


def reference_summary(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Second method: group rows with a dict, then mean and worst with built-ins."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["planner"], []).append(r)
    out = {}
    for p, rs in groups.items():
        d = {}
        for m in METRICS:
            vals = [float(r[m]) for r in rs]
            d[f"{m}_mean"] = sum(vals) / len(vals)
            d[f"{m}_worst"] = min(vals) if m == "min_separation_m" else max(vals)
        out[p] = d
    return out


row_strategy = st.fixed_dictionaries({
    "planner": st.sampled_from(PLANNERS),
    "min_separation_m": st.floats(0.0, 30.0),
    "mns_intrusions": st.integers(0, 20),
    "tracking_rms_m": st.floats(0.0, 1.0),
})


@settings(max_examples=25, deadline=None)
@given(st.lists(row_strategy, min_size=1, max_size=30))
def test_summary_matches_reference(rows: list[dict]) -> None:
    table = pa.Table.from_pylist(rows)
    got = figures.summarise_runs(table, METRICS)
    want = reference_summary(rows)
    assert list(got) == list(want)  # order of first appearance
    for p in want:
        assert got[p]["runs"] == sum(r["planner"] == p for r in rows)
        for k, v in want[p].items():
            assert got[p][k] == pytest.approx(v, rel=1e-12, abs=1e-12)


def test_nan_makes_mean_and_worst_nan() -> None:
    t = {"planner": ["mdp", "mdp", "astar"], "time_to_goal_s": [10.0, float("nan"), 12.0]}
    got = figures.summarise_runs(t, ["time_to_goal_s"])
    assert math.isnan(got["mdp"]["time_to_goal_s_mean"])
    assert math.isnan(got["mdp"]["time_to_goal_s_worst"])
    assert got["astar"]["time_to_goal_s_worst"] == 12.0


def test_comparison_figure_bars_equal_summary() -> None:
    rng = np.random.default_rng(5)
    rows = [{"planner": p, "min_separation_m": float(rng.uniform(1, 9)),
             "mns_intrusions": int(rng.integers(0, 6)), "tracking_rms_m": float(rng.random())}
            for _ in range(4) for p in PLANNERS]
    want = reference_summary(rows)
    fig = figures.comparison_figure(pa.Table.from_pylist(rows), METRICS)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == len(METRICS)
    for ax, m in zip(axes, METRICS, strict=True):
        assert ax.get_title() == m
        heights = [b.get_height() for b in ax.patches]
        assert len(heights) == 2 * len(PLANNERS)
        means = [want[p][f"{m}_mean"] for p in PLANNERS]
        worsts = [want[p][f"{m}_worst"] for p in PLANNERS]
        np.testing.assert_allclose(heights, means + worsts)
        assert [t.get_text() for t in ax.get_xticklabels()] == PLANNERS


def test_comparison_from_summary_dict_with_missing_value() -> None:
    table = {"mdp": {"x_mean": 1.0, "x_worst": float("nan")},
             "astar": {"x_mean": 2.0, "x_worst": 3.0}}
    fig = figures.comparison_figure(table, ["x"])
    ax = fig.axes[0]
    np.testing.assert_allclose([b.get_height() for b in ax.patches], [1.0, 2.0, 3.0])
    assert "n/a" in [t.get_text() for t in ax.texts]


def test_comparison_single_value_and_errors() -> None:
    fig = figures.comparison_figure({"mdp": {"steps": 20.0}, "astar": {"steps": 18.0}}, ["steps"])
    np.testing.assert_allclose([b.get_height() for b in fig.axes[0].patches], [20.0, 18.0])
    with pytest.raises(ReportError, match="'steps'"):
        figures.comparison_figure({"mdp": {"steps": 1.0}, "astar": {}}, ["steps"])
    with pytest.raises(ReportError, match="metrics"):
        figures.comparison_figure({"mdp": {"steps": 1.0}}, [])
    with pytest.raises(ReportError, match="column"):
        figures.summarise_runs(pa.table({"planner": ["mdp"]}), ["steps"])


def test_comparison_from_summary_table_equals_dict() -> None:
    summary = {"mdp": {"x_mean": 1.5, "x_worst": 4.0}, "astar": {"x_mean": 2.5, "x_worst": 6.0}}
    table = pa.Table.from_pylist([{"planner": p, **v} for p, v in summary.items()])
    fa = figures.comparison_figure(table, ["x"])
    fb = figures.comparison_figure(summary, ["x"])
    ha = [b.get_height() for b in fa.axes[0].patches]
    hb = [b.get_height() for b in fb.axes[0].patches]
    assert ha == hb == [1.5, 2.5, 4.0, 6.0]
