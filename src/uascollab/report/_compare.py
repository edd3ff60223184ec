"""Planner comparison: per-planner mean and worst case of run metrics, and its figure.

Used by ``uascollab compare``: the same scenario and seeds are run with every planner
(``mdp``, ``astar``, ``tdastar``, ``stochastic-mdp``) and each metric is summarised by its
mean and its worst case over the seeds. "Worst" is the minimum for the metrics in
:data:`HIGHER_IS_BETTER` (a smaller separation is worse) and the maximum for all others
(more intrusions, a longer time, a larger tracking error are worse).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from uascollab.errors import ReportError
from uascollab.report._style import finish, new_figure, style

#: Metrics whose worst case is their minimum over runs.
HIGHER_IS_BETTER: frozenset[str] = frozenset({"min_separation_m", "reached_goal", "success"})

_MEAN_COLOUR = "#1f77b4"
_WORST_COLOUR = "#d62728"


def _column(table: Any, name: str) -> list[Any]:
    try:
        return list(table.column(name).to_pylist())
    except KeyError as exc:
        raise ReportError(f"table has no column {name!r}") from exc


def summarise_runs(table: Any, metrics: Sequence[str],
                   planner_column: str = "planner") -> dict[str, dict[str, float]]:
    """Mean and worst case of each metric per planner, from one row per run.

    Parameters
    ----------
    table : pyarrow.Table or mapping of str to sequence
        One row per run, with a ``planner_column`` of planner names and one numeric (or
        boolean) column per metric. ``NaN`` values (e.g. ``time_to_goal_s`` of a run that
        never arrived) make that planner's mean and worst ``NaN``.
    metrics : list of str
        Metric columns to summarise.
    planner_column : str
        Name of the planner column.

    Returns
    -------
    dict of str to dict of str to float
        ``{planner: {"<metric>_mean": ..., "<metric>_worst": ..., "runs": n}}``, planners
        in order of first appearance.
    """
    if isinstance(table, Mapping):
        cols = {k: list(v) for k, v in table.items()}
        if planner_column not in cols:
            raise ReportError(f"table has no column {planner_column!r}")
        planners = [str(p) for p in cols[planner_column]]
        values = {}
        for m in metrics:
            if m not in cols:
                raise ReportError(f"table has no column {m!r}")
            values[m] = cols[m]
    else:
        planners = [str(p) for p in _column(table, planner_column)]
        values = {m: _column(table, m) for m in metrics}
    names = np.array(planners, dtype=object)
    out: dict[str, dict[str, float]] = {}
    for p in dict.fromkeys(planners):
        sel = names == p
        row: dict[str, float] = {"runs": float(np.count_nonzero(sel))}
        for m in metrics:
            v = np.array([np.nan if x is None else float(x) for x in values[m]], dtype=float)[sel]
            row[f"{m}_mean"] = float(np.mean(v))
            if np.any(np.isnan(v)):
                row[f"{m}_worst"] = float("nan")
            else:
                row[f"{m}_worst"] = float(v.min() if m in HIGHER_IS_BETTER else v.max())
        out[p] = row
    return out


def _as_summary(table: Any, metrics: Sequence[str]) -> dict[str, dict[str, float]]:
    if isinstance(table, Mapping) and all(isinstance(v, Mapping) for v in table.values()):
        return {str(k): {str(m): float(x) for m, x in v.items()} for k, v in table.items()}
    if hasattr(table, "column_names"):
        cols = set(table.column_names)
        if all(m in cols for m in metrics):
            return summarise_runs(table, metrics)
        rows = table.to_pylist()
        if "planner" not in cols:
            raise ReportError("table has no column 'planner'")
        return {str(r.pop("planner")): {k: float(np.nan if x is None else x)
                                        for k, x in r.items()} for r in rows}
    raise ReportError("table must be a dict of planner -> metrics or a pyarrow Table, "
                      f"got {type(table).__name__}")


def comparison_figure(table: Any, metrics: Sequence[str], *,
                      path: Path | str | None = None) -> Figure:
    """Planners side by side: the mean and worst case of each metric.

    Parameters
    ----------
    table : dict of str to dict of str to float, or pyarrow.Table
        Either a summary ``{planner: {"<m>_mean": v, "<m>_worst": v}}`` (plain ``"<m>"``
        keys give a single bar), or a pyarrow Table with a ``planner`` column: with the
        raw metric columns it holds one row per run and is summarised by
        :func:`summarise_runs`; with ``<m>_mean`` / ``<m>_worst`` columns it is a summary.
    metrics : list of str
        Metrics to draw, one axes each.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes per metric; per planner a "mean" bar and, where available, a "worst" bar.
        Missing values (``NaN``) are left out and marked ``n/a``.
    """
    if not metrics:
        raise ReportError("metrics must name at least one metric")
    summary = _as_summary(table, metrics)
    if not summary:
        raise ReportError("table holds no planner")
    planners = list(summary)
    n = len(metrics)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    x = np.arange(len(planners), dtype=float)
    with style():
        fig, axes = new_figure(nrows, ncols, width=3.3 * ncols, height=2.8 * nrows + 0.4)
        for i, m in enumerate(metrics):
            ax = axes[i // ncols, i % ncols]
            has_pair = all(f"{m}_mean" in summary[p] for p in planners)
            if has_pair:
                series = [("mean", [summary[p][f"{m}_mean"] for p in planners], _MEAN_COLOUR)]
                if all(f"{m}_worst" in summary[p] for p in planners):
                    series.append(("worst", [summary[p][f"{m}_worst"] for p in planners],
                                   _WORST_COLOUR))
            elif all(m in summary[p] for p in planners):
                series = [("value", [summary[p][m] for p in planners], _MEAN_COLOUR)]
            else:
                missing = [p for p in planners if f"{m}_mean" not in summary[p]
                           and m not in summary[p]]
                raise ReportError(f"metric {m!r} is missing for planner(s) {missing}")
            width = 0.8 / len(series)
            for j, (lab, vals, colour) in enumerate(series):
                v = np.asarray(vals, dtype=float)
                pos = x - 0.4 + width * (j + 0.5)
                ok = np.isfinite(v)
                bars = ax.bar(pos[ok], v[ok], width=width * 0.95, color=colour, label=lab,
                              hatch="//" if lab == "worst" else None, edgecolor="white")
                ax.bar_label(bars, fmt="%.3g", fontsize=6.5, padding=1)
                for px in pos[~ok]:
                    ax.annotate("n/a", (px, 0.0), xytext=(0, 2), textcoords="offset points",
                                ha="center", va="bottom", fontsize=6.5, color=colour,
                                annotation_clip=False)
            ax.set_xlim(-0.6, len(planners) - 0.4)
            ax.set_xticks(x)
            ax.set_xticklabels(planners, rotation=20, ha="right")
            ax.set_title(m)
            ax.margins(y=0.15)
            if i == 0:
                ax.legend(loc="best")
        for j in range(n, nrows * ncols):
            axes[j // ncols, j % ncols].set_visible(False)
        fig.suptitle("Planner comparison: mean and worst case over seeds")
    return finish(fig, path)
