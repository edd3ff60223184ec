"""Intention models on recorded pedestrians: probability of the true goal vs time observed.

Protocol of :func:`evaluate_intentions`
---------------------------------------
1. Load the ETH/UCY file (:func:`uascollab.humans.load_eth_ucy`) and place the scene on
   an obstacle-free grid of ``cell_size`` metres (:func:`uascollab.humans.place_scene`:
   bounding-box minimum on cell ``(margin, margin)``); the recordings carry no
   obstacle map, so none is derived.
2. Resample every track to the planner's step ``dt`` (linear interpolation in time)
   and express it in continuous cell units. Tracks with fewer than ``min_steps``
   resampled positions are dropped.
3. Pedestrians are split (``split=True``: a seeded random half is the *training*
   half, the other half is *scored*) or not (all pedestrians are both; the goal regions
   then come from the end points of the walkers scored, which leaks their goals into
   the regions).
4. Goal regions: k-means on the first and last resampled positions of the training
   pedestrians, ``k`` fixed or by silhouette over ``k_range``
   (:func:`uascollab.evaluation.goals.cluster_endpoints`); a scored pedestrian's start
   and goal regions are the regions nearest its first and last point. ``k`` is at least
   3: both shared scenes have two sides (silhouette favours ``k = 2``), which would
   leave each pedestrian a single candidate goal. Each region's centre is rounded to
   its cell (clipped onto the grid).
5. A pedestrian whose start and goal regions differ is evaluated. Its origin is the
   start region's centre cell; its candidate goals ``R_H(p)`` are the centre cells of
   every *other* region (so the uniform guess is ``1 / (k - 1)``); the true goal is
   its goal region.
6. Models with parameters fitted from data (``"logit"``, ``"logit-time"``) are fitted
   on the walkers of other recordings (``fit_on``, leave-one-scene-out: each
   recording's own goal regions, the same ``k`` rule) or, with ``split`` and no
   ``fit_on``, on the training half; never on the walkers scored. Without either, they
   use their built-in weights if the scored recording is not one of those the built-in
   weights were fitted on (:func:`builtin_weights_apply`), else they must be given
   their parameters in ``model_params``.
7. At each fraction ``f`` of its duration, the first ``floor(f (T - 1)) + 1``
   resampled positions (one per step since departure, the first at departure) are
   given to every model and to the baselines (``cv-heading``, ``extrapolation``,
   ``uniform``, :mod:`uascollab.perception.motion`): the same regions, pedestrians and
   prefixes for all. Recorded: the probability of the true goal ``p_true``; top-1
   correctness, where a tie for the maximum counts as ``1 / (number tied)`` (the
   expected score of breaking the tie at random, so a uniform posterior scores exactly
   the uniform guess); the negative log-likelihood ``-ln max(p_true, 1e-4)`` (the floor
   caps the cost of a hard wrong answer at 9.2 nats); and the Brier score
   ``Σ_g (p_g - [g = true])²`` (0 perfect, 2 worst).

Every model's posteriors for all prefixes of a pedestrian are computed in one call
(``prefix_probabilities`` where a model has it; the Eq. 17 and fixed-β Boltzmann models
are batched here from their own per-step terms); the result equals calling
``goal_probabilities`` on each prefix.
"""

from __future__ import annotations

import math
import stat
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, ParamSpec, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from uascollab.arrays import integer, real_array, real_number
from uascollab.errors import DataError
from uascollab.evaluation.calibration import expected_calibration_error
from uascollab.evaluation.goals import MAX_REGIONS, MAX_SEED, GoalRegions, cluster_endpoints
from uascollab.evaluation.signtest import sign_test
from uascollab.humans import SceneMapping, load_eth_ucy, place_scene, resampled_cells
from uascollab.humans.recordings import (
    ETH_UCY_FPS,
    RecordingWarning,
    check_fps,
    check_gaps,
    frame_step_note,
)
from uascollab.perception.logit import DEFAULT_TRAINING
from uascollab.workplace import Grid

_P = ParamSpec("_P")
_R = TypeVar("_R")

#: Fractions of each path observed, 10 % to 90 %.
DEFAULT_FRACTIONS: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(1, 10))

#: Name of the reference line in the summary.
UNIFORM = "uniform"

#: Baselines always scored beside the models (and the uniform guess).
BASELINES: tuple[str, ...] = ("cv-heading", "extrapolation")

#: Models whose parameters are fitted from data; name -> fitted keyword argument.
FITTED: dict[str, str] = {"logit": "weights", "logit-time": "weights"}

#: Probabilities below this are raised to it in the NLL (a hard wrong answer: 9.2 nats).
NLL_FLOOR = 1e-4

#: Called after each scored pedestrian with (done, total).
Progress = Callable[[int, int], None]


class GoalModel(Protocol):
    """What the evaluation needs of an intention model (see ``uascollab.perception``)."""

    def goal_probabilities(
        self, observed: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Probabilities over ``goals`` (shape (n_g,)) given ``observed`` (T, 2) cells."""
        ...


@dataclass(frozen=True, eq=False)
class EvaluationResult:
    """Outcome of :func:`evaluate_intentions`.

    Attributes
    ----------
    source : str
        The evaluated file.
    models : tuple of str
        Model names, in the order given.
    baselines : tuple of str
        The baselines scored beside them, ``("cv-heading", "extrapolation", "uniform")``.
    fractions : ndarray of float64, shape (n_f,)
        Fractions of the path observed.
    table : dict of str to ndarray
        One row per (pedestrian, fraction, model or baseline), columns ``pedestrian``
        (int64), ``fraction`` (float64), ``model`` (str), ``n_observed`` (int64,
        positions given), ``n_goals`` (int64, candidates), ``start_region`` and
        ``goal_region`` (int64), ``p_true`` (float64, probability of the true goal),
        ``top1`` (float64, 1 if the true goal has the unique maximum, ``1/m`` if it
        ties with ``m - 1`` others, else 0), ``nll`` (nats) and ``brier`` (in [0, 2]).
    candidates : dict of str to ndarray
        One row per (pedestrian, fraction, model, candidate): ``model``, ``fraction``,
        ``p`` (predicted probability) and ``hit`` (1 for the true goal, else 0); the
        input of the reliability diagram.
    summary : dict of str to ndarray
        One row per (model or baseline, fraction): ``model``, ``fraction``,
        ``accuracy`` (mean ``top1``), ``mean_p_true``, ``nll``, ``brier`` (means),
        ``ece`` (expected calibration error over 10 bins of the candidates'
        probabilities) and ``n`` (pedestrians).
    regions : GoalRegions
        The clustering (centres in world metres).
    region_cells : ndarray of int64, shape (k, 2)
        Region centre cells on the grid.
    mapping : SceneMapping
        World ↔ grid placement.
    dt : float
        Planner step, seconds.
    n_tracks : int
        Pedestrians in the file.
    n_evaluated : int
        Pedestrians scored (distinct start and goal regions, at least ``min_steps``).
    protocol : str
        How regions, fitted parameters and scored pedestrians were obtained.
    fitted : dict of str to dict
        Parameters fitted from data, per model.
    params : dict
        The arguments of the run.
    """

    source: str
    models: tuple[str, ...]
    fractions: NDArray[np.float64]
    table: dict[str, NDArray[Any]]
    summary: dict[str, NDArray[Any]]
    regions: GoalRegions
    region_cells: NDArray[np.int64]
    mapping: SceneMapping
    dt: float
    n_tracks: int
    n_evaluated: int
    params: dict[str, Any] = field(default_factory=dict)
    baselines: tuple[str, ...] = (*BASELINES, UNIFORM)
    candidates: dict[str, NDArray[Any]] = field(default_factory=dict)
    protocol: str = ""
    fitted: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def all_models(self) -> tuple[str, ...]:
        """Models, then baselines, as in :attr:`summary`."""
        return (*self.models, *self.baselines)

    def accuracy(self, model: str) -> NDArray[np.float64]:
        """Top-1 accuracy of ``model`` (or a baseline) at each fraction, shape (n_f,)."""
        return self._summary_column(model, "accuracy")

    def mean_p_true(self, model: str) -> NDArray[np.float64]:
        """Mean probability of the true goal at each fraction, shape (n_f,)."""
        return self._summary_column(model, "mean_p_true")

    def nll(self, model: str) -> NDArray[np.float64]:
        """Mean negative log-likelihood of the true goal at each fraction, nats, (n_f,)."""
        return self._summary_column(model, "nll")

    def brier(self, model: str) -> NDArray[np.float64]:
        """Mean Brier score at each fraction, shape (n_f,)."""
        return self._summary_column(model, "brier")

    def _summary_column(self, model: str, column: str) -> NDArray[np.float64]:
        sel = self.summary["model"] == model
        if not np.any(sel):
            raise DataError(f"no model {model!r} in the evaluation; have {self.all_models}")
        order = np.argsort(self.summary["fraction"][sel])
        return np.asarray(self.summary[column][sel][order], dtype=np.float64)


def best_vs_baselines(result: EvaluationResult) -> list[dict[str, Any]]:
    """Issue 14's claim per fraction: the best model's top-1 against the best baseline's.

    The uniform guess is not counted among the baselines here (it never wins).

    Returns
    -------
    list of dict
        One per fraction (ascending): ``fraction``, ``model`` and ``baseline`` (the
        best names, ties joined by ``", "``), ``model_accuracy``,
        ``baseline_accuracy``, ``beats`` (strictly better), ``walkers`` (the
        difference in scored pedestrians, ``n`` times the accuracy difference), and a
        paired comparison of the first best model with the first best baseline on the
        same pedestrians: ``better`` and ``worse`` (pedestrians scored higher / lower by
        the model), ``baseline_misses`` (``n`` times one minus the best baseline's
        accuracy: the most any model can be ahead by; 0 means no model can beat it, the
        baseline being right on every walker) and ``p_value``, the two-sided exact sign
        test of those counts (1.0 when they agree on everyone). A difference of a few
        pedestrians has a large ``p_value``: it says the claim could go either way on
        another recording.
    """
    out = []
    base = [b for b in result.baselines if b != UNIFORM]
    t = result.table
    for i, f in enumerate(np.sort(result.fractions)):
        acc = {m: float(result.accuracy(m)[i]) for m in (*result.models, *base)}
        best_m = max(acc[m] for m in result.models)
        best_b = max(acc[b] for b in base)
        sel = (result.summary["model"] == result.models[0]) & np.isclose(
            result.summary["fraction"], f
        )
        n = int(result.summary["n"][sel][0])
        m0 = next(m for m in result.models if acc[m] == best_m)
        b0 = next(b for b in base if acc[b] == best_b)
        at = np.isclose(t["fraction"], f)
        diff = _paired(t, at, m0) - _paired(t, at, b0)
        better, worse = int(np.count_nonzero(diff > 1e-12)), int(np.count_nonzero(diff < -1e-12))
        p_value = 1.0 if better + worse == 0 else sign_test(better, better + worse)
        out.append({
            "fraction": float(f),
            "model": ", ".join(m for m in result.models if acc[m] == best_m),
            "model_accuracy": best_m,
            "baseline": ", ".join(b for b in base if acc[b] == best_b),
            "baseline_accuracy": best_b,
            "beats": bool(best_m > best_b + 1e-12),
            "walkers": (best_m - best_b) * n,
            "better": better,
            "worse": worse,
            "baseline_misses": (1.0 - best_b) * n,
            "p_value": p_value,
        })  # fmt: skip
    return out


def _paired(table: Mapping[str, NDArray[Any]], rows: NDArray[np.bool_], model: str) -> NDArray[Any]:
    """Top-1 of ``model`` on the selected rows, ordered by pedestrian."""
    sel = rows & (table["model"] == model)
    order = np.argsort(table["pedestrian"][sel], kind="stable")
    return np.asarray(table["top1"][sel][order])


def top1_score(probabilities: NDArray[np.float64], true_index: int, rtol: float = 1e-9) -> float:
    """Top-1 score with ties shared: ``1/m`` if the true goal is among ``m`` maxima, else 0.

    Parameters
    ----------
    probabilities : ndarray, shape (n_g,)
    true_index : int
    rtol : float
        Relative tolerance under which two probabilities count as tied.

    Raises
    ------
    DataError
        If ``probabilities`` is not finite numbers of shape (n_g,) with ``n_g >= 1``,
        ``true_index`` not an integer in ``0..n_g - 1`` or ``rtol`` not in [0, 1].
    """
    p = real_array(probabilities, "probabilities", DataError, shape=(None,), nonempty=True)
    return float(top1_scores(p[None], true_index, rtol)[0])


def _score_rows(probabilities: object, true_index: object
                ) -> tuple[NDArray[np.float64], int]:
    """``probabilities`` (n, n_g) and ``true_index`` checked for the score functions."""
    p = real_array(probabilities, "probabilities", DataError, shape=(None, None))
    if p.shape[1] < 1:
        raise DataError(f"probabilities must have at least one goal column, got shape {p.shape}")
    return p, integer(true_index, "true_index", DataError, low=0, high=p.shape[1] - 1)


def top1_scores(
    probabilities: NDArray[np.float64], true_index: int, rtol: float = 1e-9
) -> NDArray[np.float64]:
    """:func:`top1_score` of every row of ``probabilities`` (shape (n, n_g)), shape (n,).

    Raises
    ------
    DataError
        As :func:`top1_score`, for shape (n, n_g).
    """
    p, true_index = _score_rows(probabilities, true_index)
    real_number(rtol, "rtol", DataError, low=0.0, high=1.0)
    tied = p >= p.max(axis=1, keepdims=True) * (1.0 - rtol)
    return np.asarray(np.where(tied[:, true_index], 1.0 / np.count_nonzero(tied, axis=1), 0.0))


def brier_scores(probabilities: NDArray[np.float64], true_index: int) -> NDArray[np.float64]:
    """Brier score ``Σ_g (p_g - [g = true])²`` of every row, shape (n,).

    ``DataError`` as :func:`top1_scores`.
    """
    p, true_index = _score_rows(probabilities, true_index)
    hit = np.zeros(p.shape[1])
    hit[true_index] = 1.0
    return np.asarray(np.sum((p - hit) ** 2, axis=1))


def nll_scores(probabilities: NDArray[np.float64], true_index: int) -> NDArray[np.float64]:
    """``-ln max(p_true, NLL_FLOOR)`` of every row, nats, shape (n,).

    ``DataError`` as :func:`top1_scores`.
    """
    p, true_index = _score_rows(probabilities, true_index)
    return np.asarray(-np.log(np.maximum(p[:, true_index], NLL_FLOOR)))


def prefix_probabilities(
    model: Any, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
) -> NDArray[np.float64]:
    """``model``'s goal posterior after every prefix ``track[:e + 1]``, shape (T, n_g).

    Uses the model's ``prefix_probabilities`` if it has one; batches the Eq. 17 models
    (from their per-step ``log_delta``) and the fixed-β Boltzmann model (from its
    cost-to-go); otherwise calls ``goal_probabilities`` once per prefix.
    """
    from uascollab.perception.boltzmann import BoltzmannIntention
    from uascollab.perception.intention import _normalise_log, _WindowedDelta
    from uascollab.perception.paths import stack_paths

    t_len, n_g = track.shape[0], goals.shape[0]
    if n_g == 1:
        return np.ones((t_len, 1))
    if hasattr(model, "prefix_probabilities"):
        return np.asarray(model.prefix_probabilities(track, origin, goals), dtype=np.float64)
    if isinstance(model, _WindowedDelta):
        paths = stack_paths(model.cache.get_many(model.grid, origin, goals))
        tiled = np.broadcast_to(paths[None], (t_len, *paths.shape))
        logd = model.log_delta(track, np.arange(t_len, dtype=np.int64), tiled)  # (T, n_g)
        w = model.window
        pad = np.concatenate([np.full((w - 1, n_g), -np.inf), logd])
        win = np.lib.stride_tricks.sliding_window_view(pad, w, axis=0)  # (T, n_g, w)
        return _normalise_log(logsumexp(win, axis=2), axis=1)
    if isinstance(model, BoltzmannIntention) and model.beta is not None:
        v = model.cost_to_go(goals, track)  # (T, n_g)
        return _normalise_log(-model.beta * (v - v[:1]), axis=1)
    return np.stack([np.asarray(model.goal_probabilities(track[: e + 1], origin, goals))
                     for e in range(t_len)])  # fmt: skip


# ----------------------------------------------------------------------------- scene


@dataclass(frozen=True, eq=False)
class _Scene:
    path: str
    mapping: SceneMapping
    tracks: dict[int, NDArray[np.float64]]
    pids: NDArray[np.int64]
    n_tracks: int


@dataclass(frozen=True, eq=False)
class _Leg:
    pid: int
    track: NDArray[np.float64]
    origin: NDArray[np.int64]
    goals: NDArray[np.int64]
    true_index: int
    start_region: int
    goal_region: int
    label_margin_m: float


def label_margins(ends: NDArray[np.float64], centres: NDArray[np.float64]) -> NDArray[np.float64]:
    """How far each end point is from being labelled with another region, metres.

    The label is the nearest centre ``c_g``; the margin is the distance from the end
    point ``x`` to the nearest bisector with another centre, ``min_r (|x - c_r|² -
    |x - c_g|²) / (2 |c_r - c_g|)`` (0 on a bisector). A walker that ends a few
    centimetres inside its region is labelled by a coin toss of its last step.

    Parameters
    ----------
    ends : ndarray, shape (n, 2)
        End points, metres.
    centres : ndarray, shape (k, 2)
        Region centres, metres (k >= 2).

    Returns
    -------
    ndarray, shape (n,)
    """
    d2 = np.sum((ends[:, None, :] - centres[None, :, :]) ** 2, axis=-1)  # (n, k)
    g = np.argmin(d2, axis=1)
    gap = np.linalg.norm(centres[None, :, :] - centres[g][:, None, :], axis=-1)  # (n, k)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = (d2 - d2[np.arange(len(g)), g][:, None]) / (2.0 * gap)
    m[np.arange(len(g)), g] = np.inf
    m[gap == 0.0] = np.inf
    return np.asarray(np.min(m, axis=1), dtype=np.float64)


def _load_scene(
    path: str | Path, cell_size: float, dt: float, min_steps: int, margin: int,
    fps: float = ETH_UCY_FPS,
) -> _Scene:
    rec = load_eth_ucy(path, fps=fps)
    _check_resampled_size(path, rec, dt)
    note = frame_step_note(rec)
    mapping = place_scene(rec, cell_size, margin=margin)
    tracks = {pid: c for pid, c in resampled_cells(rec, mapping, dt).items() if len(c) >= min_steps}
    if len(tracks) < 2:
        raise DataError(
            f"{path}: only {len(tracks)} pedestrian(s) with at least {min_steps} steps of "
            f"{dt} s; need 2 or more" + (f" ({note})" if note else "")
        )
    if note:
        warnings.warn(f"{path}: {note}", RecordingWarning, stacklevel=2)
    pids = np.array(sorted(tracks), dtype=np.int64)
    return _Scene(str(path), mapping, tracks, pids, len(rec))


#: Most positions one pedestrian's track may be resampled into (2.2 hours at 0.4 s).
MAX_TRACK_STEPS = 20_000
#: Most positions all tracks of a recording may be resampled into together.
MAX_SCENE_STEPS = 2_000_000


def _check_fps(fps: float) -> None:
    """Refuse a frame rate :func:`~uascollab.humans.load_eth_ucy` would refuse, early."""
    check_fps(fps, "fps (--fps)")


def _check_resampled_size(path: str | Path, rec: Any, dt: float) -> None:
    """Refuse a recording or a ``dt`` that would resample into more positions than can be
    scored in reasonable time: a pedestrian id seen again after a gap of more than
    :data:`~uascollab.humans.recordings.MAX_GAP_S` (another walk under the same id), a
    track of more than :data:`MAX_TRACK_STEPS` positions at ``dt``, or more than
    :data:`MAX_SCENE_STEPS` in all (``dt`` far below the frame step)."""
    for tr in rec.values():
        check_gaps(tr, path)
    steps = {pid: _resampled_count(tr.duration, dt) for pid, tr in rec.items()}
    pid = max(steps, key=lambda p: steps[p])
    if steps[pid] > MAX_TRACK_STEPS:
        raise DataError(
            f"{path}: --dt {dt:g} s resamples pedestrian {pid}'s {rec[pid].duration:.6g} s "
            f"into {_count_text(steps[pid])} positions (at most {MAX_TRACK_STEPS} per "
            f"pedestrian); "
            f"use a larger --dt (ETH/UCY files step 0.4 s)"
        )
    total = sum(steps.values())
    if total > MAX_SCENE_STEPS:
        raise DataError(
            f"{path}: --dt {dt:g} s resamples the {len(steps)} tracks into {_count_text(total)} "
            f"positions (at most {MAX_SCENE_STEPS}); use a larger --dt (ETH/UCY files "
            f"step 0.4 s)"
        )


def _count_text(count: float) -> str:
    """A position count for a message: digits, or ``4e+301`` beyond 15 of them."""
    return str(int(count)) if count < 1e15 else f"{count:.3g}"


def _resampled_count(duration: float, dt: float) -> float:
    """Positions of a track of ``duration`` seconds resampled at ``dt`` (as a float: a
    tiny ``dt`` gives numbers beyond any integer worth printing)."""
    q = duration / dt
    return math.floor(q + 1e-9) + 1.0 if math.isfinite(q) else math.inf


def _endpoints(scene: _Scene, pids: NDArray[np.int64]) -> tuple[NDArray[Any], NDArray[Any]]:
    starts = scene.mapping.to_world(np.stack([scene.tracks[int(p)][0] for p in pids]))
    ends = scene.mapping.to_world(np.stack([scene.tracks[int(p)][-1] for p in pids]))
    return starts, ends


def _regions(
    scene: _Scene, pids: NDArray[np.int64], k_range: tuple[int, int], seed: int
) -> tuple[GoalRegions, NDArray[np.int64]]:
    starts, ends = _endpoints(scene, pids)
    try:
        regions = cluster_endpoints(starts, ends, k_range=k_range, seed=seed)
    except DataError as exc:
        raise DataError(f"{scene.path}: {exc}") from None
    grid = scene.mapping.grid
    cells = np.clip(
        scene.mapping.to_cells(regions.centres), 0, np.array([grid.n_x - 1, grid.n_y - 1])
    )
    cells = np.asarray(cells, dtype=np.int64)
    for i in range(len(cells)):
        for j in range(i + 1, len(cells)):
            if np.array_equal(cells[i], cells[j]):
                raise DataError(
                    f"{scene.path}: goal regions {i} and {j} (centres "
                    f"{_metres(regions.centres[i])} and {_metres(regions.centres[j])} m) fall "
                    f"on the same cell {tuple(int(v) for v in cells[i])} at --cell-size "
                    f"{scene.mapping.cell_size:g} m: every model would see one goal twice; "
                    f"use a smaller --cell-size"
                )
    return regions, cells


def _metres(xy: NDArray[np.float64]) -> str:
    return f"({xy[0]:.3g}, {xy[1]:.3g})"


def _legs(
    scene: _Scene, pids: NDArray[np.int64], regions: GoalRegions, cells: NDArray[np.int64]
) -> list[_Leg]:
    """The legs of ``pids``: start/goal region = nearest centre (metres)."""
    starts, ends = _endpoints(scene, pids)
    c = regions.centres

    def nearest(x: NDArray[Any]) -> NDArray[np.int64]:
        d = np.linalg.norm(x[:, None, :] - c[None, :, :], axis=-1)
        return np.asarray(np.argmin(d, axis=1), dtype=np.int64)

    s_lab, g_lab = nearest(starts), nearest(ends)
    margins = label_margins(ends, c)
    out = []
    for p, s, g, mg in zip(pids, s_lab, g_lab, margins, strict=True):
        if s == g:
            continue
        cand = np.array([r for r in range(regions.k) if r != s], dtype=np.int64)
        out.append(_Leg(int(p), scene.tracks[int(p)], cells[s], cells[cand],
                        int(np.flatnonzero(cand == g)[0]), int(s), int(g), float(mg)))  # fmt: skip
    return out


def _prefix_rows(n_t: int, fr: NDArray[np.float64]) -> NDArray[np.int64]:
    """Number of positions observed at each fraction: ``floor(f (T - 1)) + 1``."""
    return np.floor(fr * (n_t - 1) + 1e-9).astype(np.int64) + 1


def training_files(
    fit_on: str | Path | Sequence[str | Path] | None, what: str = "training recording (--fit-on)"
) -> list[Path]:
    """``fit_on`` as a list of paths (a single path or a sequence; ``None``: empty).

    ``what`` names the files in messages.

    Raises
    ------
    DataError
        For an empty sequence or a file that does not exist or is not a regular file.
    """
    if fit_on is None:
        return []
    files = [Path(fit_on)] if isinstance(fit_on, str | Path) else [Path(f) for f in fit_on]
    if not files:
        raise DataError(f"no {what} given: the list names no recording")
    for f in files:
        try:
            mode = f.stat().st_mode
        except FileNotFoundError:
            dangling = " (a symbolic link to a file that does not exist)" if f.is_symlink() else ""
            raise DataError(f"{f}: {what} not found{dangling}") from None
        except OSError as exc:  # a symlink loop, a folder that cannot be searched, ...
            raise DataError(f"{f}: cannot read the {what} "
                            f"({exc.strerror or type(exc).__name__})") from None  # fmt: skip
        if not stat.S_ISREG(mode):
            raise DataError(f"{f}: {what} is not a regular file")
    return files


def _recording_bytes(path: str | Path) -> bytes:
    """The bytes of a recording: a regular file under the input size cap, else DataError."""
    from uascollab.inputs import read_bytes_file

    return read_bytes_file(path, what="recording", error=DataError)


def _sha256(path: str | Path) -> str:
    import hashlib

    return hashlib.sha256(_recording_bytes(path)).hexdigest()


def builtin_weights_apply(path: str | Path) -> bool:
    """True if the fitted models' built-in weights are held out from recording ``path``.

    They were fitted on the recordings of
    :data:`uascollab.perception.logit.DEFAULT_TRAINING`. ``path`` is one of those if its
    bytes are (SHA-256, whatever its name) or if its content is: the same number of
    pedestrians and positions and the same mean position within 0.01 m (a re-formatted
    copy). An unreadable or malformed file gives False. A cropped or shifted copy of a
    training recording is not recognised. The answer is cached per file (path, size and
    modification time): the CLI and :func:`evaluate_intentions` both ask.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return False
    return _builtin_weights_apply(str(p.resolve()), st.st_size, st.st_mtime_ns)


@lru_cache(maxsize=16)
def _builtin_weights_apply(path: str, size: int, mtime_ns: int) -> bool:
    """:func:`builtin_weights_apply` of the file at ``path`` (size and time: cache key)."""
    try:
        digest = _sha256(path)
    except DataError:
        return False
    if any(d["sha256"] == digest for d in DEFAULT_TRAINING.values()):
        return False
    try:
        rec = load_eth_ucy(path)
    except DataError:
        return False
    xy = np.concatenate([t.xy for t in rec.values()]) if len(rec) else np.zeros((0, 2))
    for d in DEFAULT_TRAINING.values():
        if len(rec) == d["pedestrians"] and len(xy) == d["positions"] and np.allclose(
            xy.mean(axis=0), np.asarray(d["mean_xy"], dtype=np.float64), atol=0.01
        ):
            return False
    return True


def _same_recording(a: str | Path, b: str | Path) -> bool:
    """True if ``a`` and ``b`` are the same file or have the same bytes."""
    pa, pb = Path(a), Path(b)
    try:
        if pa.resolve() == pb.resolve() or pa.samefile(pb):
            return True
        if pa.stat().st_size != pb.stat().st_size:
            return False
        return _recording_bytes(pa) == _recording_bytes(pb)
    except (OSError, DataError):
        return False


#: One training leg set's samples for a fitted model: feature rows (one per leg and
#: fraction), the true candidate of each, and the index of its walker within the set.
_Samples = tuple[list[NDArray[np.float64]], list[int], list[int]]


def _fitted_class(name: str) -> type[Any]:
    from uascollab.perception.logit import LogitIntention, TimedLogitIntention

    return {"logit": LogitIntention, "logit-time": TimedLogitIntention}[name]


def _leg_samples(
    names: Sequence[str], grid: Grid, legs: Sequence[_Leg], fractions: NDArray[np.float64]
) -> dict[str, _Samples]:
    """The training samples of ``legs`` for each fitted model of ``names`` (one per leg
    and fraction), in one pass over the legs: ``logit-time``'s features are ``logit``'s
    and the lateness, computed once per leg (``logit_features`` keeps the last)."""
    models = {name: _fitted_class(name)(grid) for name in names}
    out: dict[str, _Samples] = {name: ([], [], []) for name in names}
    for i, leg in enumerate(legs):
        rows = _prefix_rows(len(leg.track), fractions)
        for name, model in models.items():
            f = model.features(leg.track, leg.origin, leg.goals)
            feats, truth, walker = out[name]
            for n in rows:
                feats.append(f[n - 1])
                truth.append(leg.true_index)
                walker.append(i)
    return out


def _fit_samples(
    names: Sequence[str], parts: Callable[[str], Sequence[_Samples]]
) -> dict[str, dict[str, Any]]:
    """Fit the models of :data:`FITTED` among ``names`` on the samples ``parts(name)``."""
    from uascollab.perception.logit import fit_logit_weights, fit_timed_logit

    out: dict[str, dict[str, Any]] = {}
    for name in ("logit", "logit-time"):
        if name not in names:
            continue
        feats: list[NDArray[np.float64]] = []
        truth: list[int] = []
        groups: list[int] = []
        offset = 0
        for f, t, w in parts(name):
            feats.extend(f)
            truth.extend(t)
            groups.extend(offset + i for i in w)
            offset += (max(w) + 1) if w else 0
        if not feats:
            raise DataError(f"no training pedestrian to fit the {name!r} model on")
        if name == "logit":
            out[name] = {"weights": [float(w) for w in fit_logit_weights(feats, truth)]}
        else:
            out[name] = dict(fit_timed_logit(feats, truth, groups))
    return out


def fit_parameters(
    names: Sequence[str],
    scenes: Sequence[tuple[Grid, Sequence[_Leg]]],
    fractions: NDArray[np.float64],
) -> dict[str, dict[str, Any]]:
    """Fit the models of :data:`FITTED` among ``names`` on training walkers.

    Parameters
    ----------
    names : sequence of str
    scenes : sequence of (Grid, legs)
        Training walkers with the grid of their scene.
    fractions : ndarray, shape (n_f,)
        Every training leg contributes one sample per fraction (its prefix there), as
        the walkers are scored.

    Returns
    -------
    dict
        The fitted keyword arguments per model.
    """
    fr = np.asarray(fractions, dtype=np.float64)
    fitted = [name for name in FITTED if name in names]
    per_scene = [_leg_samples(fitted, g, lg, fr) for g, lg in scenes] if fitted else []
    return _fit_samples(names, lambda name: [samples[name] for samples in per_scene])


@dataclass(eq=False)
class _Recording:
    """A recording placed, clustered and cut into legs (every pedestrian), with the
    training samples of the fitted models computed so far (by model and fractions)."""

    scene: _Scene
    regions: GoalRegions
    cells: NDArray[np.int64]
    legs: list[_Leg]
    samples: dict[tuple[str, tuple[float, ...]], _Samples] = field(default_factory=dict)

    def samples_for(self, name: str, fractions: NDArray[np.float64]) -> _Samples:
        """The samples of fitted model ``name``; a first call computes every fitted
        model's, in one pass over the legs (their features are shared)."""
        fr = tuple(float(f) for f in fractions)
        if (name, fr) not in self.samples:
            for other, samples in _leg_samples(tuple(FITTED), self.scene.mapping.grid,
                                               self.legs, fractions).items():  # fmt: skip
                self.samples.setdefault((other, fr), samples)
        return self.samples[(name, fr)]


#: A cache of :class:`_Recording` for :func:`evaluate_intentions` (``cache=``).
RecordingCache = dict[tuple[Any, ...], _Recording]


def _recording(
    path: str | Path,
    cache: RecordingCache | None,
    cell_size: float,
    dt: float,
    min_steps: int,
    margin: int,
    k_range: tuple[int, int],
    seed: int,
    fps: float = ETH_UCY_FPS,
) -> _Recording:
    """Load, cluster (all pedestrians) and cut ``path`` into legs, or take it from ``cache``.

    The key is the resolved path, its size and modification time, and the parameters.
    """
    key: tuple[Any, ...] | None = None
    if cache is not None:
        p = Path(path)
        try:
            st = p.stat()
            key = (str(p.resolve()), st.st_size, st.st_mtime_ns, float(cell_size),
                   float(dt), int(min_steps), int(margin), int(k_range[0]), int(k_range[1]),
                   int(seed), float(fps))  # fmt: skip
        except OSError:
            key = None  # the loader gives the error
        if key is not None and key in cache:
            return cache[key]
    sc = _load_scene(path, cell_size, dt, min_steps, margin, fps)
    regions, cells = _regions(sc, sc.pids, k_range, seed)
    rec = _Recording(sc, regions, cells, _legs(sc, sc.pids, regions, cells))
    if cache is not None and key is not None:
        cache[key] = rec
    return rec


def fit_on_recordings(
    paths: Sequence[str | Path],
    *,
    models: Sequence[str] = ("logit",),
    cell_size: float = 0.5,
    dt: float = 0.4,
    fractions: Sequence[float] = DEFAULT_FRACTIONS,
    k_range: tuple[int, int] = (3, 8),
    min_steps: int = 5,
    margin: int = 2,
    seed: int = 0,
    fps: float = ETH_UCY_FPS,
) -> dict[str, dict[str, Any]]:
    """Fit the fitted models on all walkers of ``paths`` (each with its own regions).

    This is how ``--fit-on`` trains, on several recordings at once; it is also how the
    default weights of :class:`~uascollab.perception.logit.LogitIntention` were made.
    Never score a model on a recording it was fitted on. ``fps`` is the recordings'
    frame rate (as in :func:`evaluate_intentions`).
    """
    _check_fps(fps)
    scenes = []
    for path in paths:
        rec = _recording(path, None, cell_size, dt, min_steps, margin, k_range, seed, fps)
        scenes.append((rec.scene.mapping.grid, rec.legs))
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # as in evaluate_intentions
        return fit_parameters(models, scenes, np.asarray(fractions, dtype=np.float64))


def _make_models(
    models: Sequence[str | tuple[str, GoalModel]],
    grid: Grid,
    model_params: Mapping[str, Mapping[str, Any]] | None,
) -> dict[str, GoalModel]:
    from uascollab.perception import make_intention_model

    params = dict(model_params or {})
    out: dict[str, GoalModel] = {}
    for item in models:
        if isinstance(item, str):
            out[item] = make_intention_model(item, grid, **dict(params.pop(item, {})))
        else:
            name, model = item
            out[str(name)] = model
    if params:
        raise DataError(f"model_params given for models not evaluated: {sorted(params)}")
    if not out:
        raise DataError("no intention model to evaluate (models is empty)")
    reserved = {UNIFORM, *BASELINES} & set(out)
    if reserved:
        raise DataError(
            f"{sorted(reserved)} are scored as baselines anyway; leave them out of the models"
        )
    return out


def _silhouette_text(regions: GoalRegions, k_range: tuple[int, int]) -> str:
    s = regions.silhouette[regions.k]
    if k_range[0] == k_range[1]:
        return f"k = {regions.k} (fixed), silhouette {s:.3f}"
    return f"k = {regions.k} by silhouette over {k_range[0]}..{k_range[1]}, silhouette {s:.3f}"


def _one_blas_thread(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run ``fn`` with one BLAS thread.

    Small matrices: BLAS threads only contend (a shared 2-core machine ran the fits ~3x
    slower with them); the results do not depend on it.
    """
    import functools

    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            return fn(*args, **kwargs)

    return wrapper


@_one_blas_thread
def evaluate_intentions(
    path: str | Path,
    *,
    cell_size: float = 0.5,
    dt: float = 0.4,
    models: Sequence[str | tuple[str, GoalModel]] = ("paper", "nearest", "boltzmann"),
    model_params: Mapping[str, Mapping[str, Any]] | None = None,
    fractions: Sequence[float] = DEFAULT_FRACTIONS,
    k_range: tuple[int, int] = (3, 8),
    k: int | None = None,
    split: bool = False,
    fit_on: str | Path | Sequence[str | Path] | None = None,
    min_steps: int = 5,
    margin: int = 2,
    seed: int = 0,
    progress: Progress | None = None,
    cache: RecordingCache | None = None,
    fps: float = ETH_UCY_FPS,
) -> EvaluationResult:
    """Evaluate intention models and the baselines on the pedestrians of an ETH/UCY file.

    See the module docstring for the protocol.

    Parameters
    ----------
    path : str or Path
        ETH/UCY text file (``frame id x y``, metres).
    cell_size : float, default 0.5
        Grid cell edge, metres.
    dt : float, default 0.4
        Planner step, seconds (0.4 s is the recordings' own sampling period).
    models : sequence of str or (name, model), default ("paper", "nearest", "boltzmann")
        Names for :func:`uascollab.perception.make_intention_model`, or ready models
        (anything with ``goal_probabilities(observed, origin, goals)``). The baselines
        are always added.
    model_params : mapping of str to mapping, optional
        Keyword arguments per model name, e.g. ``{"paper": {"window": 5}}``; given
        parameters of a fitted model are used as they are (no fit).
    fractions : sequence of float, default 0.1 .. 0.9
        Fractions of each path observed, in (0, 1].
    k_range : tuple of int, default (3, 8)
        Range of ``k`` for the goal clustering (silhouette); at least 3.
    k : int, optional
        A fixed number of goal regions (at least 3) instead of the silhouette choice.
    split : bool, default False
        Goal regions (and, without ``fit_on``, fitted parameters) from a seeded random
        half of the pedestrians; scores on the other half.
    fit_on : str, Path or sequence of them, optional
        Other recordings to fit the fitted models on, all together (leave-one-scene-out;
        each keeps its own goal regions). A recording that is the scored one is
        allowed but said in the protocol ("NOT held out").
    min_steps : int, default 5
        Tracks with fewer resampled positions are dropped (at least 2).
    margin : int, default 2
        Free cells around the scene.
    seed : int, default 0
        Seed of k-means and of the split.
    progress : callable (done, total), optional
        Called after each scored pedestrian.
    cache : dict, optional
        Recordings already loaded, clustered and cut into legs, and their fitted models'
        training features, to reuse across calls (pass the same empty ``{}`` to every
        call; :func:`~uascollab.evaluation.loso.evaluate_leave_one_out` does). Keyed by
        file (resolved path, size, modification time) and the parameters above; the
        results are identical with or without it.
    fps : float, default 25
        Frame rate of the recordings (the scored one and the ``fit_on`` ones), frames
        per second: frame numbers are divided by it to give seconds. The ETH/UCY files
        step 10 frames at 25 frames/s (0.4 s); the format does not carry its rate.

    Returns
    -------
    EvaluationResult

    Raises
    ------
    DataError
        For a missing or malformed file, bad parameters, a fitted model without
        training data, or a scene without any pedestrian whose start and goal regions
        differ.
    PerceptionError
        For an unknown model name or parameter.
    """
    fr = np.asarray(fractions, dtype=np.float64)
    if fr.ndim != 1 or len(fr) == 0 or np.any(~(fr > 0)) or np.any(fr > 1):
        raise DataError(f"fractions must be a non-empty list in (0, 1], got {list(fractions)}")
    if k is not None:
        if int(k) < 3:
            raise DataError(
                f"k (--k) must be 3 or more (2 regions leave a single candidate), got {k}"
            )
        k_range = (int(k), int(k))
    if int(k_range[0]) < 3:
        raise DataError(
            f"k_range (--k-min) must start at 3 or more (2 regions leave a single candidate "
            f"goal), got {k_range}"
        )
    if int(k_range[1]) < int(k_range[0]):
        raise DataError(f"k_range (--k-min, --k-max) must have min <= max, got {k_range}")
    if int(k_range[1]) > MAX_REGIONS:
        raise DataError(
            f"k_range (--k-max, --k) goes up to {k_range[1]}: at most {MAX_REGIONS} goal "
            f"regions are tried"
        )
    if not 0 <= int(seed) <= MAX_SEED:
        raise DataError(f"seed (--seed) must be in 0..{MAX_SEED}, got {seed}")
    if int(min_steps) < 2:
        raise DataError(f"min_steps must be at least 2, got {min_steps}")
    if not dt > 0:
        raise DataError(f"dt must be positive, got {dt!r}")
    _check_fps(fps)
    train_files = training_files(fit_on)
    if split:
        scene = _load_scene(path, cell_size, dt, min_steps, margin, fps)
        perm = np.random.default_rng(seed).permutation(scene.pids)
        half = len(perm) // 2
        train_pids, test_pids = np.sort(perm[:half]), np.sort(perm[half:])
        regions, region_cells = _regions(scene, train_pids, k_range, seed)
        legs = _legs(scene, test_pids, regions, region_cells)
    else:
        scored = _recording(path, cache, cell_size, dt, min_steps, margin, k_range, seed,
                            fps)
        scene, regions, region_cells, legs = scored.scene, scored.regions, scored.cells, scored.legs
        train_pids = scene.pids
    grid = scene.mapping.grid
    if not legs:
        raise DataError(f"{path}: no pedestrian goes from one goal region to another")

    names_req = [m for m in models if isinstance(m, str)]
    given = dict(model_params or {})
    to_fit = [n for n in names_req if n in FITTED and FITTED[n] not in given.get(n, {})]
    fitted: dict[str, dict[str, Any]] = {}
    fit_text = "none fitted"
    if to_fit:
        if train_files:
            recs = [_recording(f, cache, cell_size, dt, min_steps, margin, k_range, seed,
                               fps) for f in train_files]  # fmt: skip
            training = [(r.scene, r.regions, r.legs) for r in recs]
            try:
                fitted = _fit_samples(to_fit,
                                      lambda name: [r.samples_for(name, fr) for r in recs])
            except DataError as exc:  # say which recordings had no walker to fit on
                raise DataError(f"{exc} (--fit-on {', '.join(str(f) for f in train_files)}: "
                                f"no pedestrian there moves between two goal regions)") from None
            held_out = not any(_same_recording(f, path) for f in train_files)
            fit_text = (
                f"{', '.join(to_fit)} fitted on "
                + " + ".join(f"{len(lg)} pedestrians of {Path(o.path).name}"
                             for o, _, lg in training)
                + (" (leave-one-scene-out; their own regions, "
                   if held_out else " (NOT held out: the scored recording is among them; ")
                + "; ".join(_silhouette_text(r, k_range) for _, r, _ in training) + ")"
            )  # fmt: skip
        elif split:
            tr_legs = _legs(scene, train_pids, regions, region_cells)
            fitted = fit_parameters(to_fit, [(grid, tr_legs)], fr)
            fit_text = f"{', '.join(to_fit)} fitted on {len(tr_legs)} training-half pedestrians"
        elif builtin_weights_apply(path):
            fit_text = (
                f"{', '.join(to_fit)}: built-in weights, fitted on "
                f"{' + '.join(DEFAULT_TRAINING)} (held out unless the scored recording "
                f"is part of one: it is neither of them, by SHA-256 and content, but a "
                f"cropped or edited copy is not recognised)"
            )
        else:
            raise DataError(
                f"model(s) {to_fit} are fitted from data and their built-in weights were "
                f"fitted on {Path(path).name} itself: give fit_on (another recording, "
                f"--fit-on) or split=True (--split), or their parameters in model_params"
            )
    # sorted: a set's order changes from run to run, and meta.json keeps this order
    params_all = {n: {**dict(given.get(n, {})), **fitted.get(n, {})}
                  for n in sorted(given.keys() | fitted)}
    built = _make_models(models, grid, params_all)
    names = tuple(built)
    from uascollab.perception.motion import (
        ConstantVelocityIntention,
        ExtrapolationIntention,
        UniformIntention,
    )

    every: dict[str, Any] = {
        **built,
        "cv-heading": ConstantVelocityIntention(grid),
        "extrapolation": ExtrapolationIntention(grid),
        UNIFORM: UniformIntention(grid),
    }
    table, candidates = _score_legs(legs, every, fr, progress)
    summary = summarise(table, tuple(every), fr)
    summary["ece"] = _ece_per_cell(candidates, summary["model"], summary["fraction"], fr)
    region_pids = len(train_pids)
    protocol = (
        "goal regions: k-means on the start/end points of "
        + (f"a training half ({region_pids} pedestrians, seed {seed})" if split
           else f"all {region_pids} pedestrians (the scored ones too: regions not held out)")
        + f", {_silhouette_text(regions, k_range)}; parameters: {fit_text}; scored: "
        + (f"{len(legs)} pedestrians of the held-out half" if split
           else f"{len(legs)} pedestrians")
    )  # fmt: skip
    return EvaluationResult(
        source=str(path),
        models=names,
        fractions=fr,
        table=table,
        summary=summary,
        regions=regions,
        region_cells=region_cells,
        mapping=scene.mapping,
        dt=float(dt),
        n_tracks=scene.n_tracks,
        n_evaluated=len(legs),
        candidates=candidates,
        protocol=protocol,
        fitted=fitted,
        params={
            "cell_size": float(cell_size),
            "dt": float(dt),
            "fps": float(fps),
            "k_range": [int(k_range[0]), int(k_range[1])],
            "k_fixed": None if k is None else int(k),
            "split": bool(split),
            "fit_on": [str(f) for f in train_files] or None,
            "builtin_weights": sorted(n for n in names_req if n in FITTED and n not in
                                      params_all),
            "min_steps": int(min_steps),
            "margin": int(margin),
            "seed": int(seed),
            "model_params": {m: dict(v) for m, v in params_all.items()},
        },
    )


_TABLE_COLUMNS = (
    "pedestrian", "fraction", "model", "n_observed", "n_goals",
    "start_region", "goal_region", "p_true", "top1", "nll", "brier", "label_margin_m",
)  # fmt: skip


def _score_legs(
    legs: Sequence[_Leg],
    every: Mapping[str, Any],
    fr: NDArray[np.float64],
    progress: Callable[[int, int], None] | None,
) -> tuple[dict[str, NDArray[Any]], dict[str, NDArray[Any]]]:
    """The per-pedestrian table and the per-candidate rows of every model on ``legs``.

    Rows are walker-major, then model (in ``every``'s order), then fraction; each
    walker's posteriors of every model are one ``(n_models, n_fractions, n_goals)``
    array, scored in one call per metric.
    """
    names = list(every)
    n_m, n_f = len(names), len(fr)
    rows: dict[str, list[NDArray[Any]]] = {c: [] for c in _TABLE_COLUMNS}
    cand_rows: dict[str, list[NDArray[Any]]] = {c: [] for c in ("model", "fraction", "p", "hit")}
    model_of_row = np.repeat(np.arange(n_m), n_f)
    for done, leg in enumerate(legs, start=1):
        n_obs = _prefix_rows(len(leg.track), fr)
        n_g = leg.goals.shape[0]
        p = np.stack([prefix_probabilities(model, leg.track, leg.origin, leg.goals)[n_obs - 1]
                      for model in every.values()]).reshape(n_m * n_f, n_g)  # fmt: skip
        rows["pedestrian"].append(np.full(n_m * n_f, leg.pid, dtype=np.int64))
        rows["model"].append(model_of_row)
        rows["fraction"].append(np.tile(fr, n_m))
        rows["n_observed"].append(np.tile(n_obs, n_m))
        rows["n_goals"].append(np.full(n_m * n_f, n_g, dtype=np.int64))
        rows["start_region"].append(np.full(n_m * n_f, leg.start_region, dtype=np.int64))
        rows["goal_region"].append(np.full(n_m * n_f, leg.goal_region, dtype=np.int64))
        rows["p_true"].append(p[:, leg.true_index])
        rows["top1"].append(top1_scores(p, leg.true_index))
        rows["nll"].append(nll_scores(p, leg.true_index))
        rows["brier"].append(brier_scores(p, leg.true_index))
        rows["label_margin_m"].append(np.full(n_m * n_f, leg.label_margin_m))
        hit = np.zeros((n_m * n_f, n_g))
        hit[:, leg.true_index] = 1.0
        cand_rows["model"].append(np.repeat(model_of_row, n_g))
        cand_rows["fraction"].append(np.repeat(np.tile(fr, n_m), n_g))
        cand_rows["p"].append(p.ravel())
        cand_rows["hit"].append(hit.ravel())
        if progress is not None:
            progress(done, len(legs))
    table = {c: np.concatenate(v) for c, v in rows.items()}
    table["model"] = np.asarray(names)[table["model"]]
    candidates = {c: np.concatenate(v) for c, v in cand_rows.items()}
    candidates["model"] = np.asarray(names)[candidates["model"]]
    return table, candidates


def _ece_per_cell(
    candidates: Mapping[str, NDArray[Any]],
    models: NDArray[Any],
    fractions: NDArray[np.float64],
    fr: NDArray[np.float64],
) -> NDArray[np.float64]:
    """:func:`expected_calibration_error` of each ``(models[i], fractions[i])`` cell over
    the candidate rows (one stable sort instead of a scan of every row per cell)."""
    names, m_code = np.unique(np.asarray(candidates["model"]), return_inverse=True)
    f_code = np.abs(candidates["fraction"][:, None] - fr[None]).argmin(axis=1)
    code = m_code.ravel() * len(fr) + f_code
    order = np.argsort(code, kind="stable")
    bounds = np.searchsorted(code[order], np.arange(len(names) * len(fr) + 1))
    out = []
    for m, f in zip(models, fractions, strict=True):
        i = int(np.searchsorted(names, m))
        if i < len(names) and names[i] == m:
            c = i * len(fr) + int(np.abs(fr - f).argmin())
            sel = order[bounds[c]:bounds[c + 1]]
        else:
            sel = order[:0]
        out.append(expected_calibration_error(candidates["p"][sel], candidates["hit"][sel]))
    return np.array(out)


def summarise(
    table: Mapping[str, NDArray[Any]], models: Sequence[str], fractions: NDArray[np.float64]
) -> dict[str, NDArray[Any]]:
    """Per-(model, fraction) means of ``top1``, ``p_true``, ``nll`` and ``brier``.

    ``models`` must include the baselines to be summarised (they are rows of ``table``).
    """
    out: dict[str, list[Any]] = {
        c: [] for c in ("model", "fraction", "accuracy", "mean_p_true", "nll", "brier", "n")
    }
    for name in models:
        for f in fractions:
            sel = (table["model"] == name) & np.isclose(table["fraction"], f)
            n = int(np.count_nonzero(sel))
            out["model"].append(name)
            out["fraction"].append(float(f))
            for col, src in (("accuracy", "top1"), ("mean_p_true", "p_true"),
                             ("nll", "nll"), ("brier", "brier")):  # fmt: skip
                out[col].append(float(np.mean(table[src][sel])) if n else float("nan"))
            out["n"].append(n)
    return {
        "model": np.array(out["model"], dtype=object).astype(str),
        "fraction": np.array(out["fraction"], dtype=np.float64),
        "accuracy": np.array(out["accuracy"], dtype=np.float64),
        "mean_p_true": np.array(out["mean_p_true"], dtype=np.float64),
        "nll": np.array(out["nll"], dtype=np.float64),
        "brier": np.array(out["brier"], dtype=np.float64),
        "n": np.array(out["n"], dtype=np.int64),
    }
