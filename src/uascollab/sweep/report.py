"""Summaries of a sweep: outcome rates and safety percentiles, per planner and factor.

Definitions (per run, i.e. per row of :func:`~uascollab.sweep.store.read_results`):

- **success**: ``status == "reached_goal"``;
- **timeout**: ``status == "timeout"`` (``"step_budget_exhausted"`` in sweeps of older
  versions);
- **deadlock**: the UAS never reached its goal although the run neither failed nor
  stopped as unsafe: ``status`` is ``"deadlock"`` (ended by the stall rule) or
  ``"timeout"`` (held by the supervisor or kept away by the humans until the step budget
  ran out; ``"step_budget_exhausted"`` in older sweeps);
- **failure**: the run raised (``error`` set), or its flight failed (``status`` is
  ``"numerical_failure"`` or ``"tracking_failure"``);
- **collision**: ``status == "collision"`` (``"unsafe"`` in older sweeps) or
  ``min_separation_m`` (closest UAS-human
  distance over the run, metres) below the *collision distance*, by default
  :data:`DEFAULT_COLLISION_DISTANCE_M` = 0.5 m along the continuous flight (half a cell
  of the paper's scenario). Collision is a safety flag, not an outcome: a run can reach
  its goal and still collide.
- **rule5**: the run broke Rule 5 (Eq. 10) at some step: ``status ==
  "rule5_violation"`` or ``rule5_violations > 0``; **obstacle**: it entered an obstacle:
  ``status == "obstacle"`` or ``obstacle_entries > 0``. Safety flags too: a run whose
  status is a collision can also have broken Rule 5, and each run that ends on one of
  these statuses is in its column (so success, deadlock, failure, collision, Rule 5 and
  obstacle together cover every run).

Rates are fractions of all runs of the group (runs that raised included); success,
collision, deadlock, timeout, Rule-5 and obstacle rates come with 95 % Wilson score intervals
(:func:`wilson_interval`), which stay inside [0, 1] and are honest at 0 or n. Minimum
separation percentiles are over the runs that report a finite value; planner time
percentiles are over the runs' ``planner_ms_median`` (milliseconds per planning step),
and its maximum over their ``planner_ms_max``.

Groups: each planner over all its runs (factor ``None``), then each planner at each
level of each varied option. A continuous option (non-integer numbers with more than
``bins`` distinct values, e.g. a distribution) is cut into ``bins`` equal-count bins (as
near as ties allow) labelled ``[lo, hi]`` to three significant digits; any other option
with at most ``max_levels`` distinct values is grouped by value (more are binned too: a
whole-number option's bins are labelled by the smallest and largest value they hold,
``[5, 9]``).
"""

from __future__ import annotations

import math
import os
import stat
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray
from rich.table import Table

from uascollab.errors import SweepError
from uascollab.sim.outcome import COLLISION_DISTANCE_M, SUCCESS_STATUS

#: Default collision distance, metres (see the module docstring): the runs' own
#: :data:`~uascollab.sim.outcome.COLLISION_DISTANCE_M`. Along the continuous flight the
#: MDP keeps 0.67-0.97 m in the worst case on the paper scenario.
DEFAULT_COLLISION_DISTANCE_M = COLLISION_DISTANCE_M
#: Two-sided 95 % normal quantile used by :func:`wilson_interval`.
Z_95 = 1.959963984540054
#: Suffixes of the figure file (matplotlib formats); a name without one gets ``.png``.
FIGURE_SUFFIXES: tuple[str, ...] = (".png", ".pdf", ".svg")
#: Longest file name, bytes (the usual ``NAME_MAX``).
MAX_NAME_BYTES = 255
#: Percentiles of minimum separation reported, percent.
SEPARATION_PERCENTILES: tuple[int, ...] = (5, 25, 50, 75, 95)


@dataclass(frozen=True)
class GroupSummary:
    """Rates and percentiles of one group of runs.

    Parameters
    ----------
    planner : str
    factor : str or None
        Varied option (dotted name) or ``None`` for all runs of the planner.
    level : str or None
        The option's value or bin label.
    n : int
        Runs in the group.
    success_rate, collision_rate, timeout_rate, failure_rate : float
        Fractions in [0, 1].
    deadlock_rate, rule5_rate, obstacle_rate : float
        Fractions in [0, 1] (see the module docstring).
    intervals : dict
        ``{"success" | "collision" | "deadlock" | "timeout" | "rule5" | "obstacle": (low,
        high)}``, 95 % Wilson intervals.
    min_separation_m : dict
        ``{percent: metres}`` for :data:`SEPARATION_PERCENTILES` (NaN if no value).
    min_separation_min_m : float
        Smallest minimum separation, metres.
    mns_intrusions_mean, mns_intrusions_p95 : float
        MNS intrusions per run: mean and 95th percentile.
    planner_ms_p50, planner_ms_p95, planner_ms_max : float
        Planner time per step, milliseconds.
    """

    planner: str
    factor: str | None
    level: str | None
    n: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    failure_rate: float
    deadlock_rate: float = math.nan
    rule5_rate: float = math.nan
    obstacle_rate: float = math.nan
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    min_separation_m: dict[int, float] = field(default_factory=dict)
    min_separation_min_m: float = math.nan
    mns_intrusions_mean: float = math.nan
    mns_intrusions_p95: float = math.nan
    planner_ms_p50: float = math.nan
    planner_ms_p95: float = math.nan
    planner_ms_max: float = math.nan


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes, n : int
        Events and trials, ``0 <= successes <= n``.
    z : float
        Normal quantile (default two-sided 95 %).

    Returns
    -------
    (low, high) : tuple of float
        In [0, 1]; ``(nan, nan)`` when ``n == 0``.

    Examples
    --------
    >>> [round(v, 4) for v in wilson_interval(0, 10)]
    [0.0, 0.2775]
    """
    if n <= 0:
        return (math.nan, math.nan)
    if not 0 <= successes <= n:
        raise SweepError(f"successes must lie in 0..{n}, got {successes}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At 0 or n events the bound is exactly 0 or 1 (rounding left 3.5e-18)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return (low, high)


def _col(table: pa.Table, name: str, dtype: Any = float) -> NDArray[Any]:
    """A column as a numpy array; a missing column is all-NaN (or None for objects)."""
    n = table.num_rows
    if name not in table.column_names:
        return np.full(n, np.nan) if dtype is float else np.full(n, None, dtype=object)
    values = table[name].to_pylist()
    if dtype is float:
        return np.array([np.nan if v is None else float(v) for v in values], dtype=float)
    return np.array(values, dtype=object)


#: Numeric columns the summary reads (optional: a missing one gives NaN statistics).
NUMERIC_COLUMNS: tuple[str, ...] = (
    "min_separation_m", "mns_intrusions", "planner_ms_median", "planner_ms_max",
    "rule5_violations", "obstacle_entries")
#: Text columns the summary reads.
TEXT_COLUMNS: tuple[str, ...] = ("planner", "status", "error")


def _is_text(typ: pa.DataType) -> bool:
    return bool(pa.types.is_null(typ) or pa.types.is_string(typ)
                or pa.types.is_large_string(typ))


def _is_number(typ: pa.DataType) -> bool:
    return bool(pa.types.is_null(typ) or pa.types.is_integer(typ)
                or pa.types.is_floating(typ))


def _sample(table: pa.Table, name: str) -> str:
    """The first non-null value of a column, shortened, for messages."""
    from uascollab.sweep.store import short

    col = table[name].drop_null()
    return short(col[0].as_py()) if len(col) else "null"


def check_columns(table: pa.Table, source: str = "the results table") -> None:
    """Refuse a results table the summary cannot be computed from.

    ``planner`` (text) is required; ``status`` (text) is required unless every run
    raised, and must be set on every run that did not raise; ``error`` is text; the
    columns of :data:`NUMERIC_COLUMNS` are numbers when present.

    Parameters
    ----------
    table : pyarrow.Table
    source : str
        Named in the message (the sweep folder's results).

    Raises
    ------
    SweepError
        Naming ``source``, the column, its type and a sample value.
    """
    names = set(table.column_names)
    if "planner" not in names:
        raise SweepError(f"{source}: column 'planner' is missing")
    for name in TEXT_COLUMNS:
        if name in names and not _is_text(table[name].type):
            raise SweepError(f"{source}: column {name!r} has type {table[name].type} "
                             f"(e.g. {_sample(table, name)}), expected text")
    for name in NUMERIC_COLUMNS:
        if name in names and not _is_number(table[name].type):
            raise SweepError(f"{source}: column {name!r} has type {table[name].type} "
                             f"(e.g. {_sample(table, name)}), expected numbers")
    ran = np.ones(table.num_rows, dtype=bool)
    if "error" in names:
        ran = np.array([v is None for v in table["error"].to_pylist()], dtype=bool)
    if not ran.any():
        return  # every run raised: no status to read
    if "status" not in names:
        raise SweepError(f"{source}: column 'status' is missing although {int(ran.sum())} "
                         "runs did not raise; success and outcome rates cannot be computed")
    status = table["status"].to_pylist()
    unset = [i for i in np.flatnonzero(ran) if status[i] is None]
    if unset:
        i = int(unset[0])
        where = ""
        if "run_index" in names:
            where = f" (e.g. run_index {_sample(table.slice(i, 1), 'run_index')})"
        raise SweepError(f"{source}: column 'status' is null in {len(unset)} runs that did "
                         f"not raise{where}; the results are damaged")


def outcomes(table: pa.Table, collision_distance: float) -> dict[str, NDArray[Any]]:
    """Per-run flags and values used by the summary, each of shape (n_rows,)."""
    if not (math.isfinite(collision_distance) and collision_distance > 0):
        raise SweepError(
            f"collision distance must be a finite number > 0 m, got {collision_distance}")
    status = _col(table, "status", object)
    error = _col(table, "error", object)
    min_sep = _col(table, "min_separation_m")
    with np.errstate(invalid="ignore"):
        close = min_sep < collision_distance
        broke_rule5 = _col(table, "rule5_violations") > 0
        entered = _col(table, "obstacle_entries") > 0
    return {
        "planner": _col(table, "planner", object),
        "success": status == SUCCESS_STATUS,
        "timeout": (status == "timeout") | (status == "step_budget_exhausted"),
        "deadlock": ((status == "deadlock") | (status == "timeout")
                     | (status == "step_budget_exhausted")),
        "failure": ((error != None) | (status == "numerical_failure")  # noqa: E711
                    | (status == "tracking_failure")),
        "collision": (status == "collision") | (status == "unsafe") | close,
        "rule5": (status == "rule5_violation") | broke_rule5,
        "obstacle": (status == "obstacle") | entered,
        "min_sep": min_sep,
        "mns": _col(table, "mns_intrusions"),
        "pms": _col(table, "planner_ms_median"),
        "pmax": _col(table, "planner_ms_max"),
    }


def _pct(x: NDArray[np.float64], q: float) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if x.size else math.nan


def _max(x: NDArray[np.float64]) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _group(o: dict[str, NDArray[Any]], mask: NDArray[np.bool_], planner: str,
           factor: str | None, level: str | None) -> GroupSummary:
    n = int(mask.sum())
    sep = o["min_sep"][mask]
    mns = o["mns"][mask]
    finite_mns = mns[np.isfinite(mns)]
    return GroupSummary(
        planner=planner,
        factor=factor,
        level=level,
        n=n,
        success_rate=float(o["success"][mask].mean()),
        collision_rate=float(o["collision"][mask].mean()),
        timeout_rate=float(o["timeout"][mask].mean()),
        failure_rate=float(o["failure"][mask].mean()),
        deadlock_rate=float(o["deadlock"][mask].mean()),
        rule5_rate=float(o["rule5"][mask].mean()),
        obstacle_rate=float(o["obstacle"][mask].mean()),
        intervals={k: wilson_interval(int(o[k][mask].sum()), n)
                   for k in ("success", "collision", "deadlock", "timeout", "rule5",
                             "obstacle")},
        min_separation_m={q: _pct(sep, q) for q in SEPARATION_PERCENTILES},
        min_separation_min_m=-_max(-sep),
        mns_intrusions_mean=float(finite_mns.mean()) if finite_mns.size else math.nan,
        mns_intrusions_p95=_pct(mns, 95),
        planner_ms_p50=_pct(o["pms"][mask], 50),
        planner_ms_p95=_pct(o["pms"][mask], 95),
        planner_ms_max=_max(o["pmax"][mask]),
    )


def factor_levels(
    values: Sequence[Any], max_levels: int = 12, bins: int = 4
) -> tuple[NDArray[np.int64], list[str]]:
    """Assign each run to a level of a varied option.

    Parameters
    ----------
    values : sequence
        The option's value for each run, length n.
    max_levels : int
        At most this many distinct values of a discrete option are kept as levels;
        more are binned.
    bins : int
        Equal-count bins of a numeric option with too many distinct values; a
        continuous option (non-integer numbers) with more than ``bins`` distinct values
        is always binned.

    Returns
    -------
    index : ndarray of int64, shape (n,)
        Level of each run.
    labels : list of str
        Label of each level.
    """
    vals = list(values)
    distinct = sorted(set(vals), key=lambda v: (str(type(v)), v if v is not None else 0))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    continuous = numeric and any(isinstance(v, float) and not v.is_integer() for v in vals)
    few = len(distinct) <= (bins if continuous else max_levels)
    if few or not numeric:
        pos = {v: i for i, v in enumerate(distinct)}
        labels = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in distinct]
        return np.array([pos[v] for v in vals], dtype=np.int64), labels
    x = np.asarray(vals, dtype=float)
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    if not continuous:  # whole numbers (clock.max_steps): each bin by the values it holds
        used = np.unique(idx)  # (an integer option got edges such as [5, 9.75])
        remap = {int(u): j for j, u in enumerate(used)}
        labels = [f"[{int(x[idx == u].min())}, {int(x[idx == u].max())}]" for u in used]
        return np.array([remap[int(i)] for i in idx], dtype=np.int64), labels
    labels = [f"[{edges[i]:.3g}, {edges[i + 1]:.3g}]" for i in range(len(edges) - 1)]
    return idx.astype(np.int64), labels


def vary_columns(table: pa.Table) -> list[str]:
    """Names of the ``vary.*`` columns of a results table."""
    return [c for c in table.column_names if c.startswith("vary.")]


def summarise(
    table: pa.Table,
    collision_distance: float = DEFAULT_COLLISION_DISTANCE_M,
    max_levels: int = 12,
    bins: int = 4,
    source: str = "the results table",
) -> list[GroupSummary]:
    """Summarise a results table per planner, then per planner and varied value.

    Parameters
    ----------
    table : pyarrow.Table
        From :func:`~uascollab.sweep.store.read_results`.
    collision_distance : float
        Metres, see the module docstring.
    max_levels, bins : int
        See :func:`factor_levels`.
    source : str
        Where the table comes from, named in error messages.

    Returns
    -------
    list of GroupSummary

    Raises
    ------
    SweepError
        No rows, a bad collision distance, or columns the summary cannot use
        (:func:`check_columns`).
    """
    if table.num_rows == 0:
        raise SweepError("the sweep has no recorded runs yet")
    check_columns(table, source)
    o = outcomes(table, collision_distance)
    planners = sorted(set(o["planner"].tolist()))
    out = [_group(o, o["planner"] == p, p, None, None) for p in planners]
    for col in vary_columns(table):
        idx, labels = factor_levels(table[col].to_pylist(), max_levels, bins)
        for p in planners:
            for j, label in enumerate(labels):
                mask = (o["planner"] == p) & (idx == j)
                if mask.any():
                    out.append(_group(o, mask, p, col[len("vary."):], label))
    return out


def _f(x: float, fmt: str = "{:.2f}") -> str:
    return "–" if math.isnan(x) else fmt.format(x)


def _rate_ci(rate: float, ci: tuple[float, float] | None) -> str:
    text = _f(100 * rate, "{:.1f}")
    if ci is None or math.isnan(ci[0]):
        return text
    return f"{text} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def render_table(summaries: Sequence[GroupSummary], title: str = "sweep") -> list[Table]:
    """Two rich tables of the summaries: outcome rates (percent), then separation
    (metres), MNS intrusions and planner time (milliseconds per step)."""
    rates = Table(title=f"{title}: outcomes (% of runs, [95 % Wilson interval])")
    safety = Table(title=f"{title}: minimum separation (m), MNS intrusions, planner time (ms)")
    for t, names in (
        (rates, ("runs", "success", "collision", "deadlock", "timeout", "failure",
                 "Rule 5", "obstacle")),
        (safety, ("sep p5", "p25", "p50", "p75", "p95", "min", "MNS mean", "MNS p95",
                  "plan p50", "p95", "max")),
    ):
        t.add_column("planner")
        t.add_column("group")
        for name in names:
            t.add_column(name, justify="right")
    for s in summaries:
        group = "all" if s.factor is None else f"{s.factor}={s.level}"
        rates.add_row(
            s.planner, group, str(s.n),
            *(_rate_ci(r, s.intervals.get(k)) for r, k in (
                (s.success_rate, "success"), (s.collision_rate, "collision"),
                (s.deadlock_rate, "deadlock"))),
            _f(100 * s.timeout_rate, "{:.1f}"), _f(100 * s.failure_rate, "{:.1f}"),
            _f(100 * s.rule5_rate, "{:.1f}"), _f(100 * s.obstacle_rate, "{:.1f}"),
        )
        safety.add_row(
            s.planner, group,
            *(_f(s.min_separation_m.get(q, math.nan)) for q in SEPARATION_PERCENTILES),
            _f(s.min_separation_min_m), _f(s.mns_intrusions_mean), _f(s.mns_intrusions_p95),
            _f(s.planner_ms_p50, "{:.1f}"), _f(s.planner_ms_p95, "{:.1f}"),
            _f(s.planner_ms_max, "{:.1f}"),
        )
    return [rates, safety]


def _refuse_non_file(p: Path, option: str) -> None:
    from uascollab.sweep.store import short

    try:
        info = os.lstat(p)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise SweepError(f"{option} {short(str(p), 120)}: cannot be used "
                         f"({exc.strerror or type(exc).__name__})") from None
    if stat.S_ISLNK(info.st_mode):
        raise SweepError(f"{option} {short(str(p), 120)} is a symbolic link; give the "
                         "file itself")
    if stat.S_ISDIR(info.st_mode):
        raise SweepError(f"{option} {short(str(p), 120)} is a folder; give a file name "
                         "such as report.png")
    if not stat.S_ISREG(info.st_mode):
        raise SweepError(f"{option} {short(str(p), 120)} exists and is not a regular file "
                         "(a device, FIFO or socket)")


def check_figure_path(path: str | os.PathLike[str], sweep_dir: str | os.PathLike[str] | None
                      = None, option: str = "--out", replace: bool = False) -> Path:
    """The file the figure goes to, checked before any work is done.

    A name without a suffix gets ``.png``; the suffix must be one of
    :data:`FIGURE_SUFFIXES`. Refused: an existing target that is not a regular file
    (a folder, device, FIFO or symbolic link), a missing parent folder or one that
    cannot be written, a name longer than :data:`MAX_NAME_BYTES` bytes, and a place
    inside ``sweep_dir/results`` (which must stay a pure Parquet dataset).

    Parameters
    ----------
    path : path
        The figure file asked for.
    sweep_dir : path, optional
        The sweep folder being reported on.
    option : str
        The option named in messages.
    replace : bool, default False
        Replace an existing file (``--force``, and the default ``DIR/report.png``, the
        sweep folder's own); otherwise an existing file is refused.

    Returns
    -------
    Path
        The file that will be written (with its suffix).

    Raises
    ------
    SweepError
        The message names the file and the reason.
    """
    from uascollab.sweep.store import RESULTS, short

    p = Path(path)
    shown = short(str(p), 120)
    _refuse_non_file(p, option)
    if not p.suffix:
        p = p.with_name(p.name + ".png")
        _refuse_non_file(p, option)
    elif p.suffix.lower() not in FIGURE_SUFFIXES:
        raise SweepError(f"{option} {shown}: the figure format {short(p.suffix, 20)} is not "
                         f"supported; use {', '.join(FIGURE_SUFFIXES)} (a name without a "
                         "suffix gets .png)")
    if len(os.fsencode(p.name)) > MAX_NAME_BYTES:
        raise SweepError(f"{option} {shown}: the file name is longer than "
                         f"{MAX_NAME_BYTES} bytes")
    parent = p.parent
    if not parent.is_dir():
        reason = "does not exist" if not parent.exists() else "is not a folder"
        raise SweepError(f"{option} {shown}: the folder {short(str(parent), 120)} {reason}")
    if sweep_dir is not None:
        res = Path(sweep_dir) / RESULTS
        try:
            inside = res.exists() and parent.resolve().is_relative_to(res.resolve())
        except (OSError, RuntimeError):
            inside = False
        if inside:
            raise SweepError(f"{option} {shown}: refused inside the sweep's results folder "
                             "(it must hold only Parquet parts)")
    from uascollab.outdir import refuse_existing

    refuse_existing(p, replace, option)
    try:
        fd, probe = tempfile.mkstemp(prefix=".report-", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise SweepError(f"{option} {shown}: cannot write in {short(str(parent), 120)} "
                         f"({exc.strerror or type(exc).__name__})") from None
    return p


#: Per-level panels: each planner's marker (cycled), and each rate's line style and
#: marker fill. A planner's colour is its colour in the histograms (``C<i>``).
PLANNER_MARKERS = ("o", "s", "^", "D")
RATE_STYLES = {"success": ("-", "full"), "collision": ("--", "none")}
#: The per-level markers of all series of a panel spread over this share of the level
#: spacing, so that equal rates stay side by side instead of on top of each other.
DODGE_SPAN = 0.4


def _merge_levels(sequences: Sequence[Sequence[str]]) -> list[str]:
    """The levels of every planner in one order that keeps each planner's order (a
    planner without runs at a level lacks it).

    >>> _merge_levels([["a", "c"], ["a", "b", "c", "d"]])
    ['a', 'b', 'c', 'd']
    """
    out: list[str] = []
    for seq in sequences:
        at = 0
        for level in seq:
            if level in out:
                at = out.index(level) + 1
            else:
                out.insert(at, level)
                at += 1
    return out


def _plot_factor_rates(ax: Any, rows: Sequence[GroupSummary], planners: Sequence[str]) -> None:
    """Success and collision rates against one option's levels, per planner.

    Every (planner, rate) series has its own horizontal offset within the level
    (``DODGE_SPAN``), the planner's colour and marker and the rate's line style and
    fill, so that series with equal values stay visible: 'mdp success' at 100 % was
    drawn on top of 'astar collision' at 100 %, hiding A*'s collisions.
    """
    levels = _merge_levels([[str(s.level) for s in rows if s.planner == p] for p in planners])
    at = {level: i for i, level in enumerate(levels)}
    n_series = len(planners) * len(RATE_STYLES)
    step = DODGE_SPAN / (n_series - 1) if n_series > 1 else 0.0
    j = 0
    for i, p in enumerate(planners):
        mine = [s for s in rows if s.planner == p]
        for rate, (ls, fill) in RATE_STYLES.items():
            xs = np.array([at[str(s.level)] for s in mine], dtype=float)
            xs += (j - (n_series - 1) / 2) * step
            colour = f"C{i}"
            ax.plot(xs, [100 * getattr(s, f"{rate}_rate") for s in mine], ls=ls,
                    marker=PLANNER_MARKERS[i % len(PLANNER_MARKERS)], ms=6, color=colour,
                    markerfacecolor=colour if fill == "full" else "white",
                    markeredgecolor=colour, label=f"{p} {rate}",
                    # dashed lines over solid ones: a solid line shows in the gaps
                    zorder=2.5 if ls == "--" else 2.0)
            j += 1
    ax.set_xticks(np.arange(len(levels)), levels)
    ax.set_xlim(-0.5, len(levels) - 0.5)
    ax.set_ylim(-5, 105)
    ax.tick_params(axis="x", labelrotation=30)


def plot_report(
    table: pa.Table,
    summaries: Sequence[GroupSummary],
    path: str | Path,
    collision_distance: float = DEFAULT_COLLISION_DISTANCE_M,
    replace: bool = True,
) -> Path:
    """Save the sweep's figure: rates, separation histogram, planner time, factors.

    Panels: outcome rates per planner; histogram of minimum separation per planner
    with the collision distance marked; MNS intrusions histogram; planner time per
    step (box plot over runs); then, for each varied option, success and collision
    rates against its levels per planner (:func:`_plot_factor_rates`: the series are
    side by side within a level, so equal rates never hide one another), with one
    legend under those panels.

    The file is written to a temporary file in the same folder and renamed into
    place, so a failure never leaves a partial figure; ``path`` is checked first with
    :func:`check_figure_path` (a name without a suffix gets ``.png``); an existing file
    is replaced unless ``replace`` is false (``sweep-report`` checks ``--force`` first).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    SweepError
        ``path`` is refused by :func:`check_figure_path`, or cannot be written.
    """
    from matplotlib.figure import Figure

    from uascollab.sweep.store import short

    target = check_figure_path(path, replace=replace)
    o = outcomes(table, collision_distance)
    planners = [s.planner for s in summaries if s.factor is None]
    factors = list(dict.fromkeys(s.factor for s in summaries if s.factor is not None))
    n_rows = 1 + math.ceil(len(factors) / 4)
    fig = Figure(figsize=(18, 4.2 * n_rows), layout="constrained")
    axes = fig.subplots(n_rows, 4, squeeze=False)
    overall = {s.planner: s for s in summaries if s.factor is None}
    ax = axes[0, 0]
    kinds = ("success", "collision", "deadlock", "failure", "rule5", "obstacle")
    width = 0.8 / len(kinds)
    xs = np.arange(len(planners))
    for k, kind in enumerate(kinds):
        ys = [100 * getattr(overall[p], f"{kind}_rate") for p in planners]
        ax.bar(xs + (k - (len(kinds) - 1) / 2) * width, ys, width,
               label="Rule 5" if kind == "rule5" else kind)
    ax.set_xticks(xs, planners)
    ax.set_ylabel("runs (%)")
    ax.set_title("outcome rates")
    ax.legend(fontsize=8)
    for ax, key, xlabel, title in (
        (axes[0, 1], "min_sep", "minimum separation (m)", "minimum UAS-human separation"),
        (axes[0, 2], "mns", "MNS intrusions per run", "MNS intrusions"),
    ):
        finite = o[key][np.isfinite(o[key])]
        edges = np.histogram_bin_edges(finite, bins=30) if finite.size else 30
        for p in planners:
            x = o[key][(o["planner"] == p) & np.isfinite(o[key])]
            if x.size:
                ax.hist(x, bins=edges, histtype="step", label=p)
        if key == "min_sep":
            ax.axvline(collision_distance, color="k", ls="--", lw=1, label="collision distance")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("runs")
        ax.set_title(title)
        ax.legend(fontsize=8)
    ax = axes[0, 3]
    data = [o["pms"][(o["planner"] == p) & np.isfinite(o["pms"])] for p in planners]
    if any(d.size for d in data):
        ax.boxplot([d if d.size else np.array([np.nan]) for d in data])
        ax.set_xticks(np.arange(1, len(planners) + 1), planners)
    ax.set_ylabel("planner time per step, median of run (ms)")
    ax.set_title("planner time")
    for f_i, factor in enumerate(factors):
        ax = axes[1 + f_i // 4, f_i % 4]
        _plot_factor_rates(ax, [s for s in summaries if s.factor == factor], planners)
        ax.set_xlabel(factor)
        ax.set_ylabel("runs (%)")
    if factors:
        # one legend for every factor panel (they draw the same series), under them:
        # a column per planner, its success and collision rates
        handles, labels = axes[1, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center",
                   ncols=max(1, min(len(planners), 4)), fontsize=8)
    for j in range(len(factors), 4 * (n_rows - 1)):
        axes[1 + j // 4, j % 4].set_visible(False)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.stem[:40]}-", suffix=".tmp",
                                   dir=target.parent)
    except OSError as exc:
        raise SweepError(f"figure {short(str(target), 120)}: cannot write "
                         f"({exc.strerror or type(exc).__name__})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, dpi=100, format=target.suffix[1:].lower())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except OSError as exc:
        raise SweepError(f"figure {short(str(target), 120)}: cannot write "
                         f"({exc.strerror or type(exc).__name__})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target
