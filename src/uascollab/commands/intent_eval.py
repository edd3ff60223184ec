"""``uascollab intent-eval FILE``: intention models on recorded pedestrians.

A thin layer over :func:`uascollab.evaluation.evaluate_intentions` and
:func:`uascollab.evaluation.write_evaluation`; see ``docs/intent-eval.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from uascollab.commands.argtypes import bounded_int, frame_rate, positive_float
from uascollab.commands.progress import ProgressBar
from uascollab.errors import DataError
from uascollab.evaluation import (
    UNIFORM,
    EvaluationResult,
    best_vs_baselines,
    builtin_weights_apply,
    evaluate_intentions,
    write_evaluation,
)
from uascollab.evaluation.goals import MAX_REGIONS, MAX_SEED
from uascollab.humans.recordings import ETH_UCY_FPS
from uascollab.outdir import check_output_dir

#: Below this many pedestrians missed by the best baseline, no model can beat it.
UNBEATABLE = 1e-9
_DEFAULT_MODELS = "paper,nearest,boltzmann,heading,ray-voronoi,ray-voronoi-near,ray-exit"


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
    _add_scene_arguments(p)
    p.add_argument(
        "--models",
        default=_DEFAULT_MODELS,
        metavar="LIST",
        help=f"comma-separated intention models (default {_DEFAULT_MODELS}, and logit, "
        "logit-time with --fit-on or --split, or with their built-in weights on a "
        "recording they were not fitted on); the baselines cv-heading, extrapolation and "
        "uniform are always scored",
    )
    p.add_argument(
        "--split",
        action="store_true",
        help="goal regions and fitted parameters from a seeded half of the pedestrians, "
        "scores on the other half",
    )
    p.add_argument(
        "--fit-on",
        type=Path,
        nargs="+",
        default=None,
        metavar="FILE",
        help="one or more other recordings to fit the fitted models (logit, logit-time) "
        "on, all together: leave-one-scene-out",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default ./intent-eval-<file stem>)",
    )
    p.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    p.set_defaults(func=run)  # fmt: skip
    _register_loso(sub)


def _add_scene_arguments(p: argparse.ArgumentParser, *, split: bool = True) -> None:
    """The scene and goal-region options shared by ``intent-eval`` and ``intent-loso``
    (``split``: the command has ``--split``, which the seed also draws)."""
    p.add_argument("--cell-size", type=positive_float, default=0.5, metavar="M",
                   help="grid cell edge in metres (default 0.5)")
    p.add_argument("--dt", type=positive_float, default=0.4, metavar="S",
                   help="planner step in seconds for resampling (default 0.4)")
    p.add_argument("--fps", type=frame_rate, default=ETH_UCY_FPS, metavar="F",
                   help=f"frame rate of the recordings' frame numbers, frames/s (default "
                   f"{ETH_UCY_FPS:g}: ETH/UCY, which step 10 frames, 0.4 s)")
    regions = bounded_int(3, MAX_REGIONS)
    p.add_argument("--k-min", type=regions, default=3,
                   help=f"fewest goal regions tried (3..{MAX_REGIONS}, default 3)")
    p.add_argument("--k-max", type=regions, default=8,
                   help=f"most goal regions tried (3..{MAX_REGIONS}, default 8)")
    p.add_argument("--k", type=regions, default=None,
                   help=f"fixed number of goal regions (3..{MAX_REGIONS}), no silhouette")
    p.add_argument("--seed", type=bounded_int(0, MAX_SEED), default=0,
                   help=("k-means (and --split) seed (default 0)" if split
                         else "k-means seed (default 0)"))  # fmt: skip


def _register_loso(sub: Any) -> None:
    p = sub.add_parser(
        "intent-loso",
        help="leave-one-scene-out over several recordings: each scored, fitted on the others",
        description=(
            "Score every recording with intent-eval's protocol, the fitted models (logit, "
            "logit-time) fitted on all the other recordings together; print issue 14's "
            "claim (best model vs best baseline, top-1, sign test) per scene and fraction. "
            "Writes one intent-eval folder per recording, claims.csv and claims.png."
        ),
    )
    p.add_argument("files", type=Path, nargs="+", metavar="FILE",
                   help="two or more ETH/UCY text files ('frame id x y', metres), or "
                   "folders standing for the *.txt files in them")
    p.add_argument("--models", default=_DEFAULT_MODELS + ",logit,logit-time", metavar="LIST",
                   help=f"comma-separated intention models (default {_DEFAULT_MODELS},"
                   "logit,logit-time)")
    _add_scene_arguments(p, split=False)
    p.add_argument("--out", type=Path, default=Path("intent-loso"), metavar="DIR",
                   help="output folder (default ./intent-loso)")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    p.set_defaults(func=run_loso)  # fmt: skip


def claims_table(claims: dict[str, Any]) -> Table:
    """A rich table of :func:`uascollab.evaluation.loso.claim_rows`."""
    table = Table(title="issue 14's claim: best of our models vs best baseline (top-1)")
    for col in ("scene", "obs.", "best model", "best baseline", "beats", "pedestrians",
                "better / worse", "sign test p", "NLL model / baseline*"):  # fmt: skip
        table.add_column(col, justify="left" if col in ("scene", "best model",
                                                         "best baseline") else "right")
    for i in range(len(claims["scene"])):
        table.add_row(
            str(claims["scene"][i]), f"{100 * claims['fraction'][i]:.0f}%",
            f"{claims['model'][i]} {claims['model_accuracy'][i]:.3f}",
            f"{claims['baseline'][i]} {claims['baseline_accuracy'][i]:.3f}",
            "yes" if claims["beats"][i] else "NO", f"{claims['walkers'][i]:+.1f}",
            f"{claims['better'][i]} / {claims['worse'][i]}", f"{claims['p_value'][i]:.2g}",
            f"{claims['nll_model'][i]:.2f} / {claims['nll_baseline'][i]:.2f}",
        )  # fmt: skip
    n_yes = int(np.count_nonzero(claims["beats"]))
    n_nll = int(np.count_nonzero(claims["nll_model"] < claims["nll_baseline"]))
    ceiling = [f"{claims['scene'][i]} {100 * claims['fraction'][i]:.0f}%"
               for i in range(len(claims["scene"]))
               if not claims["beats"][i] and claims["baseline_misses"][i] < UNBEATABLE]
    table.caption = (
        f"the claim holds in {n_yes} of {len(claims['scene'])} cells; lower NLL in {n_nll} "
        f"(* baseline mixed with the uniform weight best for it on these walkers)"
        + (f"; {len(ceiling)} of the other cells cannot be won, the best baseline being "
           f"right on every walker: {', '.join(ceiling)}" if ceiling else "")
    )  # fmt: skip
    return table


def run_loso(args: argparse.Namespace) -> int:
    """``intent-loso``: score each file fitted on the others; returns the exit code."""
    from uascollab.evaluation.loso import (
        LOSO_FILES,
        check_scenes,
        claim_rows,
        evaluate_leave_one_out,
        plot_claims,
    )
    from uascollab.evaluation.output import arrow_table
    from uascollab.metadata import write_portable_csv
    from uascollab.outdir import atomic_output_dir

    files = check_scenes(args.files)
    names = _parse_models(args.models)
    check_output_dir(args.out, args.force, inputs=files)  # before the evaluations
    console = Console(stderr=True)
    with atomic_output_dir(args.out, force=args.force, inputs=files) as tmp:
        with ProgressBar(TextColumn("[progress.description]{task.description}"), BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                      transient=True, disable=not console.is_terminal) as bar:  # fmt: skip
            task = bar.add_task("scoring", total=None)

            def advance(scene: int, n_scenes: int, done: int, total: int) -> None:
                bar.update(task, completed=done, total=total,
                           description=f"scene {scene + 1}/{n_scenes} {files[scene].name}")

            results = evaluate_leave_one_out(
                files, models=names, progress=advance, cell_size=args.cell_size, dt=args.dt,
                fps=args.fps, k_range=(args.k_min, args.k_max), k=args.k, seed=args.seed,
            )  # fmt: skip
        for stem, res in results.items():
            write_evaluation(res, tmp / stem)
        claims = claim_rows(results)
        write_portable_csv(arrow_table(claims), tmp / LOSO_FILES[0])
        plot_claims(results).savefig(tmp / LOSO_FILES[1], dpi=120)
    out_console = Console(width=max(Console().width, 140), markup=False, highlight=False)
    for stem, res in results.items():
        out_console.print(f"{stem}: {res.protocol}")
    out_console.print(claims_table(claims))
    out_console.print(
        f"wrote {args.out}/ (claims.csv, claims.png and one intent-eval folder per recording)"
    )
    return 0


def _parse_models(text: str) -> list[str]:
    names = [m.strip() for m in text.split(",") if m.strip()]
    if not names:
        raise DataError(f"--models {text!r} names no model")
    if len(set(names)) != len(names):
        raise DataError(f"--models {text!r} names a model twice")
    return names


def _models_for(args: argparse.Namespace) -> list[str]:
    """``--models``; the default adds the fitted models when they can be scored honestly:
    with training data (``--fit-on``, ``--split``) or with their built-in weights on a
    recording those were not fitted on."""
    names = _parse_models(args.models)
    if args.models == _DEFAULT_MODELS and (
        args.fit_on is not None or args.split or builtin_weights_apply(args.file)
    ):
        names.extend(("logit", "logit-time"))
    return names


def summary_table(result: EvaluationResult, metric: str = "accuracy") -> Table:
    """A rich table of one metric: one row per fraction, one column per model and baseline.

    Parameters
    ----------
    metric : {"accuracy", "nll", "brier", "ece"}
        A column of :attr:`EvaluationResult.summary`.
    """
    titles = {
        "accuracy": "top-1 accuracy (ties shared)",
        "nll": "NLL of the true goal, nats (p floored at 1e-4)",
        "brier": "Brier score Σ(p - hit)²",
        "ece": "expected calibration error (10 bins)",
    }
    table = Table(
        title=(
            f"{Path(result.source).name}: {titles[metric]}; {result.n_evaluated} of "
            f"{result.n_tracks} pedestrians, {result.regions.k} goal regions"
        )
    )
    table.add_column("obs.", justify="right")
    names = result.all_models
    for name in names:
        table.add_column(name + ("*" if name in result.baselines else ""), justify="right")
    cols = {n: result._summary_column(n, metric) for n in names}
    for i, f in enumerate(sorted(result.fractions)):
        table.add_row(f"{100 * f:.0f}%", *(f"{cols[n][i]:.2f}" for n in names))
    table.caption = "* baseline; uniform is the uniform guess"
    return table


def best_calibrated(result: EvaluationResult) -> str:
    """The model or baseline with the lowest mean ECE over the fractions (uniform excluded).

    The uniform guess is perfectly calibrated and useless; it is left out.
    """
    names = [n for n in result.all_models if n != UNIFORM]
    col = result.summary["ece"]
    ece = {n: float(np.nanmean(col[result.summary["model"] == n])) for n in names}
    best = min(names, key=lambda n: ece[n])
    return f"{best} (ECE {ece[best]:.3f})"


def run(args: argparse.Namespace) -> int:
    """Run the evaluation, write the folder, print the summary; returns the exit code."""
    out: Path = args.out if args.out is not None else Path(f"intent-eval-{args.file.stem}")
    check_output_dir(out, args.force,  # fail before the evaluation, not after
                     inputs=[args.file, *(args.fit_on or [])])
    console = Console(stderr=True)
    with ProgressBar(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,  # a log file gets no bar (and no blank line)
    ) as bar:
        task = bar.add_task(f"scoring {args.file.name}", total=None)

        def advance(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        result = evaluate_intentions(
            args.file,
            cell_size=args.cell_size,
            dt=args.dt,
            fps=args.fps,
            models=_models_for(args),
            k_range=(args.k_min, args.k_max),
            k=args.k,
            split=args.split,
            fit_on=args.fit_on,
            seed=args.seed,
            progress=advance,
        )
    write_evaluation(result, out, force=args.force, late=True)
    if "NOT held out" in result.protocol:  # allowed (a training-fit check), but say so
        Console(stderr=True, markup=False, highlight=False).print(
            f"warning: {args.file} is among the --fit-on recordings: the fitted models are "
            f"scored on walkers they were fitted on (not held out; see the protocol line)"
        )
    # Wide enough for every column name; a narrow terminal wraps rather than truncates.
    console = Console(width=max(Console().width, 10 + 15 * len(result.all_models)),
                      markup=False, highlight=False)  # names in titles are user text
    for metric in ("accuracy", "nll", "brier"):
        console.print(summary_table(result, metric))
    console.print(f"protocol: {result.protocol}")
    console.print(f"best calibrated (lowest mean ECE over fractions): {best_calibrated(result)}")
    console.print("best model vs best baseline (top-1; issue 14's claim):")
    for c in best_vs_baselines(result):
        console.print(f"  {100 * c['fraction']:3.0f}%: {c['model']} {c['model_accuracy']:.3f} vs "
                      f"{c['baseline']} {c['baseline_accuracy']:.3f}: "
                      f"{'beats' if c['beats'] else 'does not beat'} "
                      f"({c['walkers']:+.1f} pedestrians; {c['better']} better, "
                      f"{c['worse']} worse, sign test p = {c['p_value']:.2g})"
                      + ("; the baseline is right on every walker: no model can beat it"
                         if not c["beats"] and c["baseline_misses"] < UNBEATABLE
                         else ""))  # fmt: skip
    console.print(f"wrote {out}/ (intentions.csv, intentions.parquet, summary.csv, "
                  f"reliability.csv, goals.csv, intent_eval.png, meta.json)")  # fmt: skip
    return 0
