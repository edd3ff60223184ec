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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import DataError
from uascollab.evaluation.intentions import (
    EvaluationResult,
    RecordingCache,
    _same_recording,
    best_vs_baselines,
    evaluate_intentions,
    training_files,
)

#: Called with (scene index, number of scenes, done, total pedestrians of that scene).
SceneProgress = Callable[[int, int, int, int], None]


def check_scenes(paths: Sequence[str | Path]) -> list[Path]:
    """The recordings of a leave-one-scene-out run, checked.

    A folder among ``paths`` stands for the ``*.txt`` files in it (sorted by name).

    Raises
    ------
    DataError
        For fewer than two recordings, a missing file, two files with the same name
        stem (their output folders would clash) or the same recording given twice.
    """
    given = [Path(p) for p in paths]
    expanded: list[Path] = []
    for p in given:  # a folder stands for the ETH/UCY files (*.txt) in it
        if p.is_dir():
            inside = sorted(f for f in p.glob("*.txt") if f.is_file())
            if not inside:
                raise DataError(f"{p}: folder holds no recording (*.txt)")
            expanded.extend(inside)
        else:
            expanded.append(p)
    files = training_files(expanded, what="recording") if expanded else []
    if len(files) < 2:
        raise DataError(f"leave-one-scene-out needs 2 or more recordings, got {len(files)}")
    for i, a in enumerate(files):
        for b in files[i + 1 :]:
            if _same_recording(a, b):
                raise DataError(f"{a} and {b} are the same recording")
    stems: dict[str, Path] = {}
    for f in files:
        if f.stem in stems:
            raise DataError(f"{f} and {stems[f.stem]}: two recordings named {f.stem!r}")
        stems[f.stem] = f
    return files


def evaluate_leave_one_out(
    paths: Sequence[str | Path],
    *,
    models: Sequence[str] = (
        "paper", "nearest", "boltzmann", "heading", "ray-voronoi", "ray-voronoi-near",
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
    ``better``, ``worse``, ``p_value`` (see
    :func:`~uascollab.evaluation.best_vs_baselines`).
    """
    rows: dict[str, list[Any]] = {c: [] for c in CLAIM_COLUMNS}
    for scene, res in results.items():
        for c in best_vs_baselines(res):
            rows["scene"].append(scene)
            rows["n"].append(res.n_evaluated)
            for key in CLAIM_COLUMNS[2:]:
                rows[key].append(c[key])
    dtypes = {"scene": object, "model": object, "baseline": object, "beats": bool,
              "n": np.int64, "better": np.int64, "worse": np.int64}  # fmt: skip
    return {k: np.asarray(v, dtype=dtypes.get(k, np.float64)) for k, v in rows.items()}


CLAIM_COLUMNS: tuple[str, ...] = (
    "scene", "n", "fraction", "model", "model_accuracy", "baseline", "baseline_accuracy",
    "beats", "walkers", "better", "worse", "p_value",
)  # fmt: skip
