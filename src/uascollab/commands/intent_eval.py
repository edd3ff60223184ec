"""``uascollab intent-eval FILE``: intention models on recorded pedestrians.

A thin layer over :func:`uascollab.evaluation.evaluate_intentions` and
:func:`uascollab.evaluation.write_evaluation`; see ``docs/intent-eval.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from uascollab.commands.argtypes import non_negative_int, positive_float
from uascollab.errors import DataError
from uascollab.evaluation import (
    UNIFORM,
    EvaluationResult,
    check_output_dir,
    evaluate_intentions,
    write_evaluation,
)
from uascollab.outdir import check_output_dir as check_safe_output_dir

_DEFAULT_MODELS = "paper,nearest,boltzmann"


def register(sub: Any) -> None:
    """Add the ``intent-eval`` sub-command to ``sub`` (an argparse subparsers action)."""
    p = sub.add_parser(
        "intent-eval",
        help="evaluate the intention models on an ETH/UCY pedestrian recording",
        description=(
            "Cluster the pedestrians' start and end points into goal regions, then score "
            "each intention model's probability of the true goal at 10%..90% of each "
            "path observed. Writes tables (CSV, Parquet), a PNG plot and meta.json."
        ),
    )
    p.add_argument("file", type=Path, help="ETH/UCY text file: 'frame id x y' per line, metres")
    p.add_argument(
        "--cell-size",
        type=positive_float,
        default=0.5,
        metavar="M",
        help="grid cell edge in metres (default 0.5)",
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=0.4,
        metavar="S",
        help="planner step in seconds for resampling (default 0.4)",
    )
    p.add_argument(
        "--models",
        default=_DEFAULT_MODELS,
        metavar="LIST",
        help=f"comma-separated intention models (default {_DEFAULT_MODELS})",
    )
    p.add_argument("--k-min", type=int, default=3, help="fewest goal regions tried (>= 3)")
    p.add_argument("--k-max", type=int, default=8, help="most goal regions tried")
    p.add_argument("--seed", type=non_negative_int, default=0, help="k-means seed (default 0)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default ./intent-eval-<file stem>)",
    )
    p.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    p.set_defaults(func=run)  # fmt: skip


def _parse_models(text: str) -> list[str]:
    names = [m.strip() for m in text.split(",") if m.strip()]
    if not names:
        raise DataError(f"--models {text!r} names no model")
    if len(set(names)) != len(names):
        raise DataError(f"--models {text!r} names a model twice")
    return names


def summary_table(result: EvaluationResult) -> Table:
    """A rich table: one row per fraction, ``accuracy / mean Pr(true goal)`` per model."""
    table = Table(
        title=(
            f"{Path(result.source).name}: {result.n_evaluated} of {result.n_tracks} "
            f"pedestrians, {result.regions.k} goal regions"
        )
    )
    table.add_column("observed", justify="right")
    names = (*result.models, UNIFORM)
    for name in names:
        table.add_column(f"{name}\nacc / P", justify="right")
    cols = {n: (result.accuracy(n), result.mean_p_true(n)) for n in names}
    for i, f in enumerate(sorted(result.fractions)):
        cells = [f"{100 * f:.0f}%"]
        for name in names:
            acc, mp = cols[name]
            cells.append(f"{acc[i]:.2f} / {mp[i]:.2f}")
        table.add_row(*cells)
    table.caption = "acc: top-1 accuracy; P: mean probability of the true goal"
    return table


def run(args: argparse.Namespace) -> int:
    """Run the evaluation, write the folder, print the summary; returns the exit code."""
    out: Path = args.out if args.out is not None else Path(f"intent-eval-{args.file.stem}")
    check_output_dir(out, force=args.force)  # fail before the evaluation, not after
    check_safe_output_dir(out, args.force, inputs=[args.file])
    result = evaluate_intentions(
        args.file,
        cell_size=args.cell_size,
        dt=args.dt,
        models=_parse_models(args.models),
        k_range=(args.k_min, args.k_max),
        seed=args.seed,
    )
    write_evaluation(result, out, force=args.force)
    console = Console(markup=False, highlight=False)  # names in titles are user text
    console.print(summary_table(result))
    console.print(f"wrote {out}/ (intentions.csv, intentions.parquet, summary.csv, "
                  f"goals.csv, intent_eval.png, meta.json)")  # fmt: skip
    return 0
