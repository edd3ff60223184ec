"""The campaign table of docs/safety.md from sweep folders (``uascollab sweep --out``).

Usage::

    python docs/safety_table.py SWEEP_DIR [SWEEP_DIR ...]
    python docs/safety_table.py --check SWEEP_DIR [SWEEP_DIR ...]

``--check`` tests every run's status against its own metrics (:func:`inconsistency`)
and exits with 1 if any disagrees.

One row per sweep folder, planner and safety mode (``vary.safety.mode`` when the sweep
varied it, else the ``safety_mode`` metric) and Rule-5 supervisor: runs, success rate
with its 95 % Wilson interval, the count of every status, Rule-5 violations, obstacle
steps and ticks, NaN separations, and percentiles of the continuous minimum separation.
Every count comes from the stored rows; statuses are the runs' own
(:mod:`uascollab.sim.outcome`).
"""

from __future__ import annotations

import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from uascollab.sweep.store import read_results


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def inconsistency(r: dict[str, object]) -> str | None:
    """Why a run's stored status disagrees with its stored metrics (``None``: it agrees).

    The priority rules of docs/safety.md restated on the row (not by calling
    :func:`uascollab.sim.outcome.run_status`): a NaN separation or a stopped tracking is
    ``numerical_failure``; else a separation below 0.5 m or a shared cell (0 cells) is
    ``collision``; else a flight below the floor or off its path (tracking status
    ``ground_contact`` or ``off_track``) is ``tracking_failure``; else any Rule-5
    violation, then any obstacle step or tick, then the stall rule, then a missed goal;
    else ``reached_goal``. A run that raised is skipped.
    """
    if r.get("error"):
        return None
    sep = math.nan if r["min_separation_m"] is None else float(r["min_separation_m"])  # type: ignore[arg-type]
    cells = r.get("min_separation_cells")
    flight_failed = r.get("tracking_status") in ("ground_contact", "off_track")
    if math.isnan(sep) or r.get("tracking_status") not in ("ok", "not_run",
                                                          "ground_contact", "off_track"):
        want = "numerical_failure"
    elif sep < 0.5 or (cells is not None and float(cells) == 0.0):  # type: ignore[arg-type]
        want = "collision"
    elif flight_failed:
        want = "tracking_failure"
    elif int(r["rule5_violations"] or 0) > 0:  # type: ignore[call-overload]
        want = "rule5_violation"
    elif int(r["obstacle_entries"] or 0) + int(r["obstacle_ticks"] or 0) > 0:  # type: ignore[call-overload]
        want = "obstacle"
    elif bool(r.get("deadlock")):
        want = "deadlock"
    elif not bool(r.get("reached_goal")):
        want = "timeout"
    else:
        want = "reached_goal"
    if r["status"] != want:
        return f"run {r['run_index']} (seed {r['seed']}): status {r['status']}, metrics say {want}"
    return None


def rows(folder: Path) -> list[str]:
    """Markdown table rows of one sweep folder."""
    t = read_results(folder).to_pylist()
    scenario = t[0]["scenario"] if t else folder.name
    groups: dict[tuple[str, str, str], list[dict[str, object]]] = {}
    for r in t:
        mode = str(r.get("vary.safety.mode") or r.get("safety_mode"))
        sup = str(r.get("vary.safety.rule5_supervisor")
                  or r.get("vary.planner.rule5_supervisor") or "current")
        groups.setdefault((str(r["planner"]), mode, sup), []).append(r)
    out = []
    for (planner, mode, sup), rs in sorted(groups.items()):
        n = len(rs)
        st = Counter(str(r["status"]) for r in rs)
        errors = sum(1 for r in rs if r.get("error"))
        ok = st["reached_goal"]
        lo, hi = wilson(ok, n)
        sep = np.array([np.nan if r["min_separation_m"] is None else float(r["min_separation_m"])
                        for r in rs])
        nan = int(np.isnan(sep).sum())
        fin = sep[np.isfinite(sep)]
        pct = np.percentile(fin, [0, 1, 5, 50]) if fin.size else [math.nan] * 4
        r5 = sum(int(r["rule5_violations"] or 0) > 0 for r in rs)
        obst = sum(int(r["obstacle_entries"] or 0) + int(r["obstacle_ticks"] or 0) > 0
                   for r in rs)
        out.append(
            f"| {scenario} | {planner} | {mode} | {sup} | {n} | {100 * ok / n:.1f} "
            f"[{100 * lo:.1f}, {100 * hi:.1f}] | {st['collision']} | {r5} | {obst} | "
            f"{st['deadlock']} | {st['timeout']} | "
            f"{st['numerical_failure'] + st['tracking_failure'] + errors} | "
            f"{nan} | {pct[0]:.2f} / {pct[1]:.2f} / {pct[2]:.2f} / {pct[3]:.2f} |"
        )
    return out


HEADER = (
    "| scenario | planner | safety | Rule-5 supervisor | runs | success % [95 % CI] | "
    "collisions | runs with Rule-5 violations | runs with obstacle entries | deadlocks | "
    "timeouts | failures | NaN | min separation m: min / p1 / p5 / median |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def check(folders: list[str]) -> int:
    """Print every run whose status disagrees with its metrics; 1 if any does."""
    n = bad = 0
    for folder in folders:
        for r in read_results(Path(folder)).to_pylist():
            n += 1
            why = inconsistency(r)
            if why is not None:
                bad += 1
                print(f"{folder}: {why}")
    print(f"status check: {n} runs, {bad} whose status disagrees with its metrics")
    return 1 if bad else 0


def main(argv: list[str]) -> int:
    """Print the table of the sweep folders in ``argv`` (or check them, ``--check``).

    ``-h`` / ``--help`` or no folder prints the usage; a folder that is not a sweep's
    is an error message and exit code 2, not a traceback.
    """
    from uascollab.errors import UascollabError

    if not argv or argv[0] in ("-h", "--help") or argv == ["--check"]:
        print(__doc__.split("One row per")[0].strip())
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    try:
        if argv[:1] == ["--check"]:
            return check(argv[1:])
        return _table(argv)
    except UascollabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _table(argv: list[str]) -> int:
    blocks = [(rows(Path(f)), len(read_results(Path(f)))) for f in argv]  # all read first
    print(HEADER)
    for lines, _ in blocks:
        print("\n".join(lines))
    print(f"\n{sum(n for _, n in blocks)} runs in total")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
