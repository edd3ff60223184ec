"""``uascollab sweep`` / ``sweep-report`` from the command line, and the summary statistics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from uascollab.cli import main
from uascollab.errors import SweepError
from uascollab.sweep.report import factor_levels, summarise


def _table() -> pa.Table:
    rows = [
        # planner, status, min sep, mns, planner ms, error, vary value
        ("mdp", "reached_goal", 3.0, 0, 10.0, None, 0.1),
        ("mdp", "reached_goal", 0.5, 2, 12.0, None, 0.1),  # collides by distance
        ("mdp", "unsafe", 2.0, 1, 14.0, None, 0.3),  # collides by status
        ("mdp", "step_budget_exhausted", 4.0, 0, 16.0, None, 0.3),
        ("mdp", None, None, None, None, "ValueError: x", 0.3),
        ("astar", "reached_goal", 1.0, 3, 1.0, None, 0.1),  # exactly 1 m: no collision
        ("astar", "numerical_failure", 2.5, 0, 2.0, None, 0.3),
    ]
    cols = list(zip(*rows, strict=True))
    return pa.table({
        "run_index": list(range(len(rows))), "planner": list(cols[0]), "status": list(cols[1]),
        "min_separation_m": list(cols[2]), "mns_intrusions": list(cols[3]),
        "planner_ms_median": list(cols[4]), "planner_ms_max": [None if v is None else 2 * v
                                                              for v in cols[4]],
        "error": list(cols[5]), "vary.humans.*.motion.distraction": list(cols[6]),
    })


def test_summary_rates_and_percentiles_by_hand() -> None:
    groups = summarise(_table(), collision_distance=1.0)
    by = {(g.planner, g.factor, g.level): g for g in groups}
    mdp = by[("mdp", None, None)]
    assert mdp.n == 5
    assert (mdp.success_rate, mdp.collision_rate, mdp.timeout_rate, mdp.failure_rate) == (
        pytest.approx(2 / 5), pytest.approx(2 / 5), pytest.approx(1 / 5), pytest.approx(1 / 5))
    sep = np.array([3.0, 0.5, 2.0, 4.0])
    for q, v in mdp.min_separation_m.items():
        assert v == pytest.approx(np.percentile(sep, q))
    assert mdp.min_separation_min_m == 0.5
    assert mdp.mns_intrusions_mean == pytest.approx(0.75)
    assert mdp.planner_ms_p50 == pytest.approx(13.0)
    assert mdp.planner_ms_max == pytest.approx(32.0)
    astar = by[("astar", None, None)]
    assert (astar.collision_rate, astar.failure_rate, astar.success_rate) == (0.0, 0.5, 0.5)
    low = by[("mdp", "humans.*.motion.distraction", "0.1")]
    high = by[("mdp", "humans.*.motion.distraction", "0.3")]
    assert (low.n, low.success_rate, low.collision_rate) == (2, 1.0, 0.5)
    assert (high.n, high.timeout_rate, high.failure_rate) == (3, pytest.approx(1 / 3),
                                                              pytest.approx(1 / 3))
    strict = {(g.planner, g.factor): g for g in summarise(_table(), collision_distance=1.5)}
    assert strict[("astar", None)].collision_rate == 0.5


def test_continuous_factor_is_binned_by_quantiles() -> None:
    x = np.linspace(0.0, 1.0, 101)
    idx, labels = factor_levels(x.tolist(), max_levels=12, bins=4)
    assert len(labels) == 4
    assert np.bincount(idx).tolist() == [25, 25, 25, 26]
    assert np.all(np.diff(idx) >= 0)
    idx2, labels2 = factor_levels(["b", "a", "b"])
    assert labels2 == ["a", "b"] and idx2.tolist() == [1, 0, 1]


def test_empty_sweep_and_bad_distance_refused() -> None:
    with pytest.raises(SweepError, match="no recorded runs"):
        summarise(pa.table({"run_index": pa.array([], pa.int64())}))
    with pytest.raises(SweepError, match="collision distance"):
        summarise(_table(), collision_distance=0.0)
    assert math.isnan(summarise(_table().drop(["min_separation_m"]))[0].min_separation_min_m)


def test_cli_sweep_then_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "6", "--vary", "planner.c0=[1,2]", "--planner", "mdp",
            "--planner", "astar", "--run-fn", "sweep_workloads:raising_run", "--workers", "2",
            "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert "12/12 runs recorded (12 now, 0 earlier), 4 raised" in capsys.readouterr().out
    assert main(argv) == 0
    assert "12/12 runs recorded (0 now, 12 earlier)" in capsys.readouterr().out
    png = tmp_path / "fig.png"
    assert main(["sweep-report", str(out), "--out", str(png)]) == 0
    text = capsys.readouterr().out
    assert "planner.c0=1" in text and "astar" in text and "success" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["sweep-report", str(out), "--no-plot"]) == 0
    assert not (out / "report.png").exists()
    # an existing --out file is never replaced unasked; the sweep's own report.png is
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"my picture")
    assert main(["sweep-report", str(out), "--out", str(mine)]) == 2
    assert "the file exists; pass --force" in capsys.readouterr().err
    assert mine.read_bytes() == b"my picture"
    assert main(["sweep-report", str(out), "--out", str(mine), "--force"]) == 0
    assert mine.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for _ in range(2):
        assert main(["sweep-report", str(out)]) == 0
    assert (out / "report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--vary", "planner.c0=uniform(3,1)"], "--vary 'planner.c0=uniform(3,1)'"),
        (["--vary", "nodots"], "expected NAME=SPEC"),
        (["--run-fn", "nowhere:fn"], "--run-fn 'nowhere:fn'"),
    ],
)
def test_cli_bad_options_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                extra: list[str], message: str) -> None:
    argv = ["sweep", "paper", "--runs", "2", "--out", str(tmp_path / "x"), "--no-progress"]
    assert main([*argv, *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_refused_sweep_prints_only_its_error_line_when_piped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without --no-progress, a sweep refused before its first run stopped a progress
    bar that had never started, and rich printed an empty line on a non-terminal
    stderr before the error (``uascollab sweep ... 2>log``)."""
    argv = ["sweep", "paper", "--runs", "2", "--out", str(tmp_path / "x"), "--planner", "foo"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --planner 'foo'"), repr(err[:80])
    assert not (tmp_path / "x").exists()


def test_cli_report_on_a_non_sweep_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep-report", str(tmp_path)]) == 2
    assert "not a sweep folder" in capsys.readouterr().err


def test_wilson_interval_against_published_values() -> None:
    from uascollab.sweep.report import wilson_interval

    # Wilson (1927) score intervals at z = 1.96 as tabulated by Newcombe (1998), Table I:
    # 0/10 -> [0, 0.2775], 1/10 -> [0.0179, 0.4042], 81/263 -> [0.2553, 0.3662].
    for (k, n), (lo, hi) in (((0, 10), (0.0, 0.2775)), ((1, 10), (0.0179, 0.4042)),
                             ((81, 263), (0.2553, 0.3662))):
        got = wilson_interval(k, n)
        assert got == (pytest.approx(lo, abs=1e-4), pytest.approx(hi, abs=1e-4))
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_summary_deadlock_rate_and_intervals() -> None:
    from uascollab.sweep.report import wilson_interval

    groups = summarise(_table(), collision_distance=1.0)
    mdp = next(g for g in groups if g.planner == "mdp" and g.factor is None)
    assert mdp.deadlock_rate == pytest.approx(1 / 5)
    assert mdp.intervals["success"] == wilson_interval(2, 5)
    assert mdp.intervals["deadlock"] == wilson_interval(1, 5)
    assert mdp.intervals["timeout"] == wilson_interval(1, 5)
    lo, hi = mdp.intervals["collision"]
    assert lo < mdp.collision_rate < hi


def test_continuous_values_are_binned_even_when_few() -> None:
    x = [0.11234567, 0.2345678, 0.3456789, 0.456789, 0.5678901, 0.678901]
    idx, labels = factor_levels(x, max_levels=12, bins=3)
    # quantiles at 1/3 and 2/3 by linear interpolation: 0.2346 + (2/3) 0.1111, 0.4568 + (1/3) 0.1111
    assert labels == ["[0.112, 0.309]", "[0.309, 0.494]", "[0.494, 0.679]"]
    assert idx.tolist() == [0, 0, 1, 1, 2, 2]
    _, few = factor_levels([0.25, 0.5, 0.25], bins=3)  # not more than `bins`: by value
    assert few == ["0.25", "0.5"]
    _, ints = factor_levels(list(range(8)), max_levels=12, bins=3)  # integers: by value
    assert len(ints) == 8


def test_whole_number_options_get_whole_number_bins() -> None:
    """clock.max_steps = randint(5, 25) was grouped as [5, 9.75], [9.75, 14], ...; each
    bin is now named by the smallest and largest value it holds."""
    values = [5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 25]
    idx, labels = factor_levels(values, max_levels=12, bins=4)
    assert all("." not in lab for lab in labels)
    for j, lab in enumerate(labels):  # the label is the members' own range
        members = [v for v, i in zip(values, idx, strict=True) if i == j]
        assert lab == f"[{min(members)}, {max(members)}]"
    assert sorted(set(idx.tolist())) == list(range(len(labels)))


def test_report_help_tells_the_true_defaults() -> None:
    import argparse
    import re

    from uascollab.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    checked = 0
    for name in ("sweep", "sweep-report"):
        for action in sub.choices[name]._actions:
            m = re.search(r"\(default ([^,)]+)", action.help or "")
            if m and action.default is not None:
                assert float(m.group(1)) == float(action.default), (name, action.dest)
                checked += 1
    assert checked >= 5


def test_cli_report_prints_intervals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "10", "--vary", "planner.c0=uniform(0,1)",
            "--run-fn", "sweep_workloads:det_run", "--workers", "1", "--out", str(out),
            "--no-progress"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["sweep-report", str(out), "--no-plot", "--bins", "2"]) == 0
    text = capsys.readouterr().out
    # det_run: seeds 0..9 reach the goal when seed % 4 < 2: 6 of 10; Wilson [0.313, 0.832]
    assert "60.0 [31.3, 83.2]" in text
    assert "planner.c0=[" in text and "0.1234567" not in text


def test_rendered_outcomes_show_the_timeout_rate() -> None:
    """The printed table has a timeout column (1 of mdp's 5 runs: 20 %), not only inside
    the deadlock rate (printed with its interval; the timeout share without, to fit)."""
    from rich.console import Console

    from uascollab.sweep.report import render_table, wilson_interval

    rates, _ = render_table(summarise(_table(), collision_distance=1.0))
    console = Console(width=200, record=True)
    console.print(rates)
    text = console.export_text()
    header = next(line for line in text.splitlines() if "deadlock" in line)
    assert [c.strip() for c in header.split("┃")[-6:-1]] == [
        "deadlock", "timeout", "failure", "Rule 5", "obstacle"]
    lo, hi = wilson_interval(1, 5)
    mdp_all = next(line for line in text.splitlines() if "mdp" in line and " all " in line)
    cells = [c.strip() for c in mdp_all.split("│")[1:-1]]
    assert cells[-5:] == [f"20.0 [{100 * lo:.1f}, {100 * hi:.1f}]", "20.0", "20.0", "0.0",
                          "0.0"]


def test_rule5_and_obstacle_runs_are_counted_not_hidden() -> None:
    """A sweep of runs that broke Rule 5 read 0 % in every column (an audit: 8 of 8
    rule5_violation runs with the supervisor off); each unsafe status is now in its own
    column, as is a run of another status whose metrics count a violation or an entry."""
    rows = [("rule5_violation", 3, 0), ("rule5_violation", 1, 0), ("obstacle", 0, 2),
            ("collision", 2, 0), ("reached_goal", 0, 0)]
    table = pa.table({
        "run_index": list(range(5)), "planner": ["mdp"] * 5,
        "status": [r[0] for r in rows], "rule5_violations": [r[1] for r in rows],
        "obstacle_entries": [r[2] for r in rows], "min_separation_m": [2.0] * 5,
        "error": [None] * 5,
    })
    (g,) = summarise(table)
    assert (g.rule5_rate, g.obstacle_rate, g.success_rate) == (0.6, 0.2, 0.2)
    assert g.intervals["rule5"] == pytest.approx(wilson_interval_ref(3, 5))
    covered = (g.success_rate + g.collision_rate + g.deadlock_rate + g.failure_rate
               + g.rule5_rate + g.obstacle_rate)
    assert covered >= 1.0  # every run is in a column (the collision also broke Rule 5)
    # an older sweep without the two columns: the statuses alone
    (old,) = summarise(table.drop(["rule5_violations", "obstacle_entries"]))
    assert (old.rule5_rate, old.obstacle_rate) == (0.4, 0.2)


def wilson_interval_ref(k: int, n: int) -> tuple[float, float]:
    """Wilson's score interval from its formula (z = 1.959964), independently."""
    z, p = 1.959963984540054, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_seeds_past_int64_are_refused_before_the_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Seeds S0..S0+N-1 are stored as int64: 2**63 - 1 with two runs used to give a float
    column holding 9.22e18 and NaN."""
    top = 2**63 - 1
    out = tmp_path / "s"
    assert main(["sweep", "paper", "--runs", "2", "--seed", str(top), "--out", str(out),
                 "--no-progress"]) == 2
    assert f"the last would be {top + 1}" in capsys.readouterr().err
    assert not out.exists()
    assert main(["fleet-campaign", "paper-fleet", "--runs", "2", "--seed", str(top),
                 "--quiet"]) == 2
    assert f"the last would be {top + 1}" in capsys.readouterr().err


def test_piped_report_keeps_every_group_label_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """At 80 columns (a pipe) the group column was cut to ``humans.*.departure…`` on
    every row, so the levels could not be told apart."""
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "4", "--vary", "humans.*.departure_step=[0,1,2,3]",
            "--run-fn", "sweep_workloads:det_run", "--workers", "1", "--out", str(out),
            "--no-progress"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["sweep-report", str(out), "--no-plot"]) == 0
    text = capsys.readouterr().out
    for level in range(4):
        assert text.count(f"humans.*.departure_step={level}") == 2  # both tables
    assert "…" not in text


def test_wilson_bounds_are_exact_at_zero_and_all() -> None:
    from uascollab.sweep.report import wilson_interval

    for n in (1, 3, 7, 9, 10, 13, 24, 25, 1000):  # 7, 9, 24 and 10, 13, 25 were 1e-16 off
        assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(n, n)[1] == 1.0
        assert 0.0 < wilson_interval(0, n)[1] < 1.0 and 0.0 < wilson_interval(n, n)[0] < 1.0


def _capture_report_figure(monkeypatch: pytest.MonkeyPatch, table: pa.Table,
                           path: Path) -> object:
    """Run plot_report and return the Figure it saved."""
    from matplotlib.figure import Figure

    from uascollab.sweep.report import plot_report

    saved: list[Figure] = []
    real = Figure.savefig

    def record(self: Figure, *args: object, **kwargs: object) -> None:
        saved.append(self)
        real(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Figure, "savefig", record)
    plot_report(table, summarise(table, collision_distance=0.5), path)
    (fig,) = saved
    return fig


@pytest.mark.parametrize("n_planners", [1, 2, 4])
def test_level_panels_show_every_series_where_rates_coincide(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, n_planners: int) -> None:
    """An audit: 'mdp success' (green) at 100 % was drawn over 'astar collision'
    (orange) at 100 %, so A*'s collisions vanished from the figure. No two series of a
    per-level panel put a marker on the same point now, and no two look alike."""
    names = ["astar", "mdp", "tdastar", "stochastic-mdp"][:n_planners]
    rows = []
    for p in names:
        for value in (0.0, 0.3, 0.0, 0.3):
            # astar always collides, every other planner always arrives: A*'s collision
            # rate and the others' success rates coincide at 100 %, the rest at 0 %
            status = "collision" if p == "astar" else "reached_goal"
            rows.append((p, status, 0.01 if p == "astar" else 1.0, value))
    cols = list(zip(*rows, strict=True))
    table = pa.table({
        "run_index": list(range(len(rows))), "planner": list(cols[0]),
        "status": list(cols[1]), "min_separation_m": list(cols[2]),
        "mns_intrusions": [0] * len(rows), "planner_ms_median": [1.0] * len(rows),
        "planner_ms_max": [2.0] * len(rows), "error": [None] * len(rows),
        "vary.humans.1.motion.distraction": list(cols[3]),
    })
    fig = _capture_report_figure(monkeypatch, table, tmp_path / "r.png")
    panels = [ax for ax in fig.axes  # type: ignore[attr-defined]
              if ax.get_visible() and ax.get_xlabel() == "humans.1.motion.distraction"]
    (ax,) = panels
    lines = [ln for ln in ax.lines if not ln.get_label().startswith("_")]
    assert sorted(ln.get_label() for ln in lines) == sorted(
        f"{p} {r}" for p in names for r in ("success", "collision"))
    points = [(round(float(x), 6), float(y)) for ln in lines
              for x, y in zip(ln.get_xdata(), ln.get_ydata(), strict=True)]
    assert len(points) == len(set(points)), "two series put a marker on the same point"
    by_label = {ln.get_label(): ln for ln in lines}
    if "mdp success" in by_label:  # the audit's pair: both at 100 %, side by side
        a, m = by_label["astar collision"], by_label["mdp success"]
        assert list(a.get_ydata()) == list(m.get_ydata()) == [100.0, 100.0]
        assert all(xa != xm for xa, xm in zip(a.get_xdata(), m.get_xdata(), strict=True))
    looks = {(ln.get_color(), ln.get_marker(), ln.get_linestyle(), ln.get_markerfacecolor())
             for ln in lines}
    assert len(looks) == len(lines), "two series drawn alike"
    # the level's ticks stay at the level, the series within half a level of it
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "0.3"]
    for ln in lines:
        assert np.all(np.abs(np.asarray(ln.get_xdata()) - np.arange(2)) < 0.5)
    # one legend for the level panels, under them, not on a panel
    (legend,) = fig.legends  # type: ignore[attr-defined]
    fig.canvas.draw()  # type: ignore[attr-defined]
    assert ax.get_legend() is None
    assert not legend.get_window_extent().overlaps(ax.get_window_extent())
    assert {t.get_text() for t in legend.get_texts()} == {ln.get_label() for ln in lines}
