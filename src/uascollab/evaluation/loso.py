"""Leave-one-scene-out over several recordings: every scene scored, fitted on the others.

The protocol of the pedestrian-prediction literature on ETH/UCY (train on the other
scenes, test on the held-out one), with the scoring of
:func:`~uascollab.evaluation.evaluate_intentions`: for each recording ``S`` of
``paths``, the fitted models (``logit``, ``logit-time``) are fitted on *all the other*
recordings together (each with its own goal regions) and ``S`` is scored, beside the
baselines. :func:`claim_rows` gathers issue 14's claim (best of our models against the
best baseline, top-1, with the paired sign test) for every scene and fraction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import DataError
from uascollab.evaluation.intentions import (
    UNIFORM,
    EvaluationResult,
    RecordingCache,
    _same_recording,
    best_vs_baselines,
    evaluate_intentions,
    training_files,
)
from uascollab.labels import figure_labels

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Called with (scene index, number of scenes, done, total pedestrians of that scene).
SceneProgress = Callable[[int, int, int, int], None]


#: The files ``intent-loso`` writes beside the per-recording folders (a recording may
#: not be named after them).
LOSO_FILES: tuple[str, ...] = ("claims.csv", "claims.png")


def check_scenes(paths: Sequence[str | Path]) -> list[Path]:
    """The recordings of a leave-one-scene-out run, checked.

    A folder among ``paths`` stands for the ``*.txt`` files in it (any case of the
    suffix: ``A.TXT`` too; sorted by name).

    Raises
    ------
    DataError
        For fewer than two recordings, a missing file, two files with the same name
        stem (their output folders would clash), a stem that is one of the run's own
        files (:data:`LOSO_FILES`) or ``.``/``..``, or the same recording given twice.
    """
    given = [Path(p) for p in paths]
    expanded: list[Path] = []
    for p in given:  # a folder stands for the ETH/UCY files (*.txt) in it
        if p.is_dir():
            inside = sorted(f for f in p.iterdir()
                            if f.suffix.lower() == ".txt" and f.is_file())  # fmt: skip
            if not inside:
                raise DataError(f"{p}: folder holds no recording (*.txt)")
            expanded.extend(inside)
        else:
            expanded.append(p)
    files = training_files(expanded, what="recording") if expanded else []
    if len(files) < 2:
        found = ", ".join(str(f) for f in files) or "none"
        raise DataError(f"leave-one-scene-out needs 2 or more recordings, got {len(files)} "
                        f"from {', '.join(str(p) for p in given)} (found: {found})")
    for i, a in enumerate(files):
        for b in files[i + 1 :]:
            if _same_recording(a, b):
                raise DataError(f"{a} and {b} are the same recording")
    stems: dict[str, Path] = {}
    for f in files:
        if f.stem in (*LOSO_FILES, ".", ".."):
            raise DataError(
                f"{f}: its results would go to the folder {f.stem!r} of --out, "
                + ("which is the output folder itself" if f.stem in (".", "..") else
                   "the name of the run's own summary file")
                + "; rename the recording (or copy it under another name)"
            )
        if f.stem in stems:
            raise DataError(f"{f} and {stems[f.stem]}: two recordings named {f.stem!r}")
        stems[f.stem] = f
    return files


def evaluate_leave_one_out(
    paths: Sequence[str | Path],
    *,
    models: Sequence[str] = (
        "paper", "nearest", "boltzmann", "heading", "ray-voronoi", "ray-voronoi-near", "ray-exit",
        "logit", "logit-time",
    ),
    progress: SceneProgress | None = None,
    **kwargs: Any,
) -> dict[str, EvaluationResult]:
    """Score every recording with the fitted models fitted on all the others.

    Parameters
    ----------
    paths : sequence of str or Path
        Two or more ETH/UCY recordings (:func:`check_scenes`).
    models : sequence of str
        Model names (fitted ones are fitted on the other recordings).
    progress : callable (scene, n_scenes, done, total), optional
    **kwargs
        Passed to :func:`~uascollab.evaluation.evaluate_intentions` (``cell_size``,
        ``dt``, ``k``, ``k_range``, ``seed``, ``fractions``, ...); ``fit_on`` and
        ``split`` are set here and may not be given.

    Returns
    -------
    dict of str to EvaluationResult
        By file stem, in the order of ``paths``.
    """
    if "fit_on" in kwargs or "split" in kwargs or "cache" in kwargs:
        raise DataError(
            "evaluate_leave_one_out sets fit_on and cache itself (and does not split)"
        )
    files = check_scenes(paths)
    out: dict[str, EvaluationResult] = {}
    cache: RecordingCache = {}  # each recording loaded, clustered and featurised once
    for i, f in enumerate(files):
        others = [g for g in files if g is not f]

        def step(done: int, total: int, i: int = i) -> None:
            if progress is not None:
                progress(i, len(files), done, total)

        out[f.stem] = evaluate_intentions(f, models=tuple(models), fit_on=others,
                                          progress=step, cache=cache, **kwargs)  # fmt: skip
    return out


def claim_rows(results: dict[str, EvaluationResult]) -> dict[str, NDArray[Any]]:
    """Issue 14's claim for every scene and fraction, as table columns.

    Columns: ``scene``, ``fraction``, ``n`` (pedestrians scored), ``model``,
    ``model_accuracy``, ``baseline``, ``baseline_accuracy``, ``beats``, ``walkers``,
    ``better``, ``worse``, ``baseline_misses``, ``p_value`` (see
    :func:`~uascollab.evaluation.best_vs_baselines`), then ``nll_model``,
    ``nll_baseline`` and ``baseline_eps`` (:func:`nll_claims`: the best model's NLL
    against the best baseline's, softened as kindly as possible).
    """
    rows: dict[str, list[Any]] = {c: [] for c in CLAIM_COLUMNS}
    nll = nll_claims(results)
    for i, (scene, res) in enumerate(results.items()):
        for j, c in enumerate(best_vs_baselines(res)):
            rows["scene"].append(scene)
            rows["n"].append(res.n_evaluated)
            for key in CLAIM_COLUMNS[2:-3]:
                rows[key].append(c[key])
            for key in CLAIM_COLUMNS[-3:]:
                rows[key].append(float(nll[key][i, j]))
    dtypes = {"scene": object, "model": object, "baseline": object, "beats": bool,
              "n": np.int64, "better": np.int64, "worse": np.int64}  # fmt: skip
    return {k: np.asarray(v, dtype=dtypes.get(k, np.float64)) for k, v in rows.items()}


CLAIM_COLUMNS: tuple[str, ...] = (
    "scene", "n", "fraction", "model", "model_accuracy", "baseline", "baseline_accuracy",
    "beats", "walkers", "better", "worse", "baseline_misses", "p_value", "nll_model",
    "nll_baseline", "baseline_eps",
)  # fmt: skip


def nll_claims(
    results: dict[str, EvaluationResult],
) -> dict[str, NDArray[np.float64]]:
    """Best model's mean NLL against the best *softened* baseline's, per scene and fraction.

    The probabilities half of the claim: the planner consumes the goal distribution. The
    baselines put probability 1 on their choice, so their raw NLL pays the floor each
    time they are wrong; here each baseline is instead given its best mixture with the
    uniform (:func:`~uascollab.evaluation.calibration.best_uniform_mixture`), its weight
    chosen per cell on the scored walkers themselves, an advantage our models do not get.
    The best model is the one with the lowest mean NLL among ``result.models``.

    Returns
    -------
    dict of str to ndarray, each shape (n_scenes, n_fractions)
        ``nll_model`` and ``nll_baseline`` (nats), and ``baseline_eps`` (the uniform
        weight of the best softened baseline).
    """
    from uascollab.evaluation.calibration import best_uniform_mixture

    out: dict[str, list[list[float]]] = {"nll_model": [], "nll_baseline": [], "baseline_eps": []}
    for res in results.values():
        fr = np.sort(res.fractions)
        ours = np.min([res.nll(m) for m in res.models], axis=0)
        t = res.table
        base_rows, eps_rows = [], []
        for f in fr:
            best = (np.inf, 0.0)
            for b in (b for b in res.baselines if b != UNIFORM):
                sel = (t["model"] == b) & np.isclose(t["fraction"], f)
                eps, nll = best_uniform_mixture(t["p_true"][sel], t["n_goals"][sel])
                best = min(best, (nll, eps))
            base_rows.append(best[0])
            eps_rows.append(best[1])
        out["nll_model"].append([float(v) for v in ours])
        out["nll_baseline"].append(base_rows)
        out["baseline_eps"].append(eps_rows)
    return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}


def plot_claims(results: dict[str, EvaluationResult]) -> Figure:
    """One picture of the claim over every scene and fraction (``claims.png``).

    Left: pedestrians the best of our models gets right beyond the best baseline
    (``walkers`` of :func:`claim_rows`), blue where a model is ahead; each cell is
    labelled with the margin, ``*`` where the sign test gives p < 0.05, and outlined in
    red where the claim does not hold (no model strictly ahead). Right: minus
    :func:`nll_claims`' margin, blue (positive) where one of our models has the lower NLL,
    outlined where none has; the baselines are softened as kindly as possible
    (:func:`nll_claims`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    claims = claim_rows(results)
    scenes = list(results)
    fr = np.sort(next(iter(results.values())).fractions)
    shape = (len(scenes), len(fr))
    walkers = claims["walkers"].reshape(shape)
    p_value = claims["p_value"].reshape(shape)
    nll = (claims["nll_model"] - claims["nll_baseline"]).reshape(shape)
    fig = Figure(figsize=(13.0, 1.6 + 0.55 * len(scenes)), layout="constrained")
    axes = fig.subplots(1, 2)
    panels = (
        (walkers, "RdBu", "top-1: best model - best baseline (pedestrians)", "{:+.0f}"),
        (-nll, "RdBu", "NLL: best softened baseline - best model (nats; > 0: model better)",
         "{:+.2f}"),
    )
    for ax, (values, cmap, title, fmt) in zip(axes, panels, strict=True):
        lim = max(float(np.max(np.abs(values))), 1e-9)
        im = ax.imshow(values, cmap=cmap, norm=TwoSlopeNorm(0.0, -lim, lim), aspect="auto")
        fails = ~claims["beats"].reshape(shape) if ax is axes[0] else ~(nll < 0)
        for i in range(shape[0]):
            for j in range(shape[1]):
                star = "*" if ax is axes[0] and p_value[i, j] < 0.05 else ""
                dark = abs(values[i, j]) > 0.6 * lim
                label = fmt.format(values[i, j])
                if ax is axes[0] and abs(values[i, j] - round(values[i, j])) > 1e-9:
                    label = f"{values[i, j]:+.1f}"  # ties count 1/m: -0.5 is not "-0"
                ax.text(j, i, label + star, ha="center", va="center",
                        fontsize=8, color="white" if dark else "black")  # fmt: skip
                if fails[i, j]:  # the claim does not hold here: outlined
                    ax.add_patch(Rectangle((j - 0.46, i - 0.44), 0.92, 0.88, fill=False,
                                           edgecolor="crimson", linewidth=1.5))  # fmt: skip
        ax.set_xticks(range(len(fr)), [f"{100 * f:.0f}%" for f in fr])
        ax.set_yticks(range(len(scenes)), figure_labels(list(scenes)))
        ax.set_xlabel("path observed")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.9)
    n_yes = int(np.count_nonzero(claims["beats"]))
    n_nll = int(np.count_nonzero(nll < 0))
    fig.suptitle(  # two lines: one was wider than the figure and lost both its ends
        f"leave-one-scene-out over {len(scenes)} recordings: top-1 claim holds in "
        f"{n_yes} of {walkers.size} cells (* sign test p < 0.05)\n"
        f"lower NLL in {n_nll} of {nll.size} (baselines softened with their best uniform "
        f"weight)", fontsize=10,
    )
    return fig
