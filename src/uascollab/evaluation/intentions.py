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
3. Goal regions: k-means on the first and last resampled positions, ``k`` by
   silhouette over ``k_range`` (:func:`uascollab.evaluation.goals.cluster_endpoints`).
   ``k`` starts at 3: both shared scenes have two sides (silhouette favours ``k = 2``),
   which would leave each pedestrian a single candidate goal. Each region's
   centre is rounded to its cell (clipped onto the grid).
4. A pedestrian whose start and goal regions differ is evaluated. Its origin is the
   start region's centre cell; its candidate goals ``R_H(p)`` are the centre cells of
   every *other* region (so the uniform guess is ``1 / (k - 1)``); the true goal is
   its goal region.
5. At each fraction ``f`` of its duration, the first ``floor(f (T - 1)) + 1``
   resampled positions (one per step since departure, the first at departure) are
   given to each model's ``goal_probabilities``. Recorded: the probability of the
   true goal and top-1 correctness, where a tie for the maximum counts as
   ``1 / (number tied)`` (the expected score of breaking the tie at random, so a
   uniform posterior scores exactly the uniform guess).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import DataError
from uascollab.evaluation.goals import GoalRegions, cluster_endpoints
from uascollab.humans import SceneMapping, load_eth_ucy, place_scene, resampled_cells
from uascollab.workplace import Grid

#: Fractions of each path observed, 10 % to 90 %.
DEFAULT_FRACTIONS: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(1, 10))

#: Name of the reference line in the summary.
UNIFORM = "uniform"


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
    fractions : ndarray of float64, shape (n_f,)
        Fractions of the path observed.
    table : dict of str to ndarray
        One row per (pedestrian, fraction, model), columns ``pedestrian`` (int64),
        ``fraction`` (float64), ``model`` (str), ``n_observed`` (int64, positions
        given), ``n_goals`` (int64, candidates), ``start_region`` and ``goal_region``
        (int64), ``p_true`` (float64, probability of the true goal, in [0, 1]) and
        ``top1`` (float64, 1 if the true goal has the unique maximum, ``1/m`` if it
        ties with ``m - 1`` others, else 0).
    summary : dict of str to ndarray
        One row per (model, fraction) plus the ``"uniform"`` guess: ``model``,
        ``fraction``, ``accuracy`` (mean ``top1``), ``mean_p_true``, ``n`` (pedestrians).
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
        Pedestrians with distinct start and goal regions (and at least ``min_steps``).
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

    def accuracy(self, model: str) -> NDArray[np.float64]:
        """Top-1 accuracy of ``model`` (or ``"uniform"``) at each fraction, shape (n_f,)."""
        return self._summary_column(model, "accuracy")

    def mean_p_true(self, model: str) -> NDArray[np.float64]:
        """Mean probability of the true goal at each fraction, shape (n_f,)."""
        return self._summary_column(model, "mean_p_true")

    def _summary_column(self, model: str, column: str) -> NDArray[np.float64]:
        sel = self.summary["model"] == model
        if not np.any(sel):
            raise DataError(f"no model {model!r} in the evaluation; have {self.models}")
        order = np.argsort(self.summary["fraction"][sel])
        return np.asarray(self.summary[column][sel][order], dtype=np.float64)


def top1_score(probabilities: NDArray[np.float64], true_index: int, rtol: float = 1e-9) -> float:
    """Top-1 score with ties shared: ``1/m`` if the true goal is among ``m`` maxima, else 0.

    Parameters
    ----------
    probabilities : ndarray, shape (n_g,)
    true_index : int
    rtol : float
        Relative tolerance under which two probabilities count as tied.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    top = p.max()
    tied = p >= top * (1.0 - rtol)
    return float(1.0 / np.count_nonzero(tied)) if tied[true_index] else 0.0


def _make_models(
    models: Sequence[str | tuple[str, GoalModel]],
    grid: Grid,
    model_params: Mapping[str, Mapping[str, Any]] | None,
) -> dict[str, GoalModel]:
    params = dict(model_params or {})
    out: dict[str, GoalModel] = {}
    for item in models:
        if isinstance(item, str):
            from uascollab.perception import make_intention_model

            out[item] = make_intention_model(item, grid, **dict(params.pop(item, {})))
        else:
            name, model = item
            out[str(name)] = model
    if params:
        raise DataError(f"model_params given for models not evaluated: {sorted(params)}")
    if not out:
        raise DataError("no intention model to evaluate (models is empty)")
    if UNIFORM in out:
        raise DataError(f"{UNIFORM!r} is reserved for the reference line; rename that model")
    return out


def evaluate_intentions(
    path: str | Path,
    *,
    cell_size: float = 0.5,
    dt: float = 0.4,
    models: Sequence[str | tuple[str, GoalModel]] = ("paper", "nearest", "boltzmann"),
    model_params: Mapping[str, Mapping[str, Any]] | None = None,
    fractions: Sequence[float] = DEFAULT_FRACTIONS,
    k_range: tuple[int, int] = (3, 8),
    min_steps: int = 5,
    margin: int = 2,
    seed: int = 0,
) -> EvaluationResult:
    """Evaluate intention models on the pedestrians of an ETH/UCY file.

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
        (anything with ``goal_probabilities(observed, origin, goals)``).
    model_params : mapping of str to mapping, optional
        Keyword arguments per model name, e.g. ``{"paper": {"window": 5}}``.
    fractions : sequence of float, default 0.1 .. 0.9
        Fractions of each path observed, in (0, 1].
    k_range : tuple of int, default (3, 8)
        Range of ``k`` for the goal clustering; at least 3, since with 2 regions every
        pedestrian has a single candidate goal and any model scores 1 by construction.
    min_steps : int, default 5
        Tracks with fewer resampled positions are dropped (at least 2).
    margin : int, default 2
        Free cells around the scene.
    seed : int, default 0
        Seed of k-means.

    Returns
    -------
    EvaluationResult

    Raises
    ------
    DataError
        For a missing or malformed file, bad parameters, or a scene without any
        pedestrian whose start and goal regions differ.
    PerceptionError
        For an unknown model name or parameter.
    """
    fr = np.asarray(fractions, dtype=np.float64)
    if fr.ndim != 1 or len(fr) == 0 or np.any(~(fr > 0)) or np.any(fr > 1):
        raise DataError(f"fractions must be a non-empty list in (0, 1], got {list(fractions)}")
    if int(k_range[0]) < 3:
        raise DataError(
            f"k_range must start at 3 or more (2 regions leave a single candidate goal), "
            f"got {k_range}"
        )
    if int(min_steps) < 2:
        raise DataError(f"min_steps must be at least 2, got {min_steps}")
    rec = load_eth_ucy(path)
    mapping = place_scene(rec, cell_size, margin=margin)
    if not dt > 0:
        raise DataError(f"dt must be positive, got {dt!r}")
    grid = mapping.grid
    tracks = {pid: c for pid, c in resampled_cells(rec, mapping, dt).items() if len(c) >= min_steps}
    if len(tracks) < 2:
        raise DataError(
            f"{path}: only {len(tracks)} pedestrian(s) with at least {min_steps} steps of "
            f"{dt} s; need 2 or more"
        )
    pids = np.array(sorted(tracks), dtype=np.int64)
    starts = mapping.to_world(np.stack([tracks[p][0] for p in pids]))
    ends = mapping.to_world(np.stack([tracks[p][-1] for p in pids]))
    regions = cluster_endpoints(starts, ends, k_range=k_range, seed=seed)
    region_cells = np.clip(
        mapping.to_cells(regions.centres), 0, np.array([grid.n_x - 1, grid.n_y - 1])
    )
    built = _make_models(models, grid, model_params)
    names = tuple(built)
    evaluated = np.flatnonzero(regions.start_labels != regions.end_labels)
    if len(evaluated) == 0:
        raise DataError(f"{path}: no pedestrian goes from one goal region to another")

    cols: dict[str, list[Any]] = {
        c: []
        for c in (
            "pedestrian", "fraction", "model", "n_observed", "n_goals",
            "start_region", "goal_region", "p_true", "top1",
        )
    }  # fmt: skip
    k = regions.k
    for i in evaluated:
        pid = int(pids[i])
        obs_all = tracks[pid]
        s_lab, g_lab = int(regions.start_labels[i]), int(regions.end_labels[i])
        cand = np.array([r for r in range(k) if r != s_lab], dtype=np.int64)
        true_index = int(np.flatnonzero(cand == g_lab)[0])
        goals = region_cells[cand]
        origin = region_cells[s_lab]
        n_t = len(obs_all)
        for f in fr:
            n_obs = int(np.floor(f * (n_t - 1) + 1e-9)) + 1
            observed = obs_all[:n_obs]
            for name, model in built.items():
                p = np.asarray(model.goal_probabilities(observed, origin, goals), dtype=np.float64)
                cols["pedestrian"].append(pid)
                cols["fraction"].append(float(f))
                cols["model"].append(name)
                cols["n_observed"].append(n_obs)
                cols["n_goals"].append(len(cand))
                cols["start_region"].append(s_lab)
                cols["goal_region"].append(g_lab)
                cols["p_true"].append(float(p[true_index]))
                cols["top1"].append(top1_score(p, true_index))
    table: dict[str, NDArray[Any]] = {
        "pedestrian": np.array(cols["pedestrian"], dtype=np.int64),
        "fraction": np.array(cols["fraction"], dtype=np.float64),
        "model": np.array(cols["model"], dtype=object).astype(str),
        "n_observed": np.array(cols["n_observed"], dtype=np.int64),
        "n_goals": np.array(cols["n_goals"], dtype=np.int64),
        "start_region": np.array(cols["start_region"], dtype=np.int64),
        "goal_region": np.array(cols["goal_region"], dtype=np.int64),
        "p_true": np.array(cols["p_true"], dtype=np.float64),
        "top1": np.array(cols["top1"], dtype=np.float64),
    }
    return EvaluationResult(
        source=str(path),
        models=names,
        fractions=fr,
        table=table,
        summary=summarise(table, names, fr),
        regions=regions,
        region_cells=region_cells.astype(np.int64),
        mapping=mapping,
        dt=float(dt),
        n_tracks=len(rec),
        n_evaluated=len(evaluated),
        params={
            "cell_size": float(cell_size),
            "dt": float(dt),
            "k_range": [int(k_range[0]), int(k_range[1])],
            "min_steps": int(min_steps),
            "margin": int(margin),
            "seed": int(seed),
            "model_params": {m: dict(v) for m, v in (model_params or {}).items()},
        },
    )


def summarise(
    table: Mapping[str, NDArray[Any]], models: Sequence[str], fractions: NDArray[np.float64]
) -> dict[str, NDArray[Any]]:
    """Per-(model, fraction) means of ``top1`` and ``p_true``, plus the uniform guess.

    The uniform guess gives every candidate ``1 / n_goals``; its accuracy and mean
    probability are both the mean of ``1 / n_goals`` over the pedestrians.
    """
    rows: dict[str, list[Any]] = {
        "model": [],
        "fraction": [],
        "accuracy": [],
        "mean_p_true": [],
        "n": [],
    }
    for name in (*models, UNIFORM):
        for f in fractions:
            ref = models[0] if name == UNIFORM else name
            sel = (table["model"] == ref) & np.isclose(table["fraction"], f)
            n = int(np.count_nonzero(sel))
            if name == UNIFORM:
                guess = 1.0 / table["n_goals"][sel]
                acc = mean_p = float(np.mean(guess)) if n else float("nan")
            else:
                acc = float(np.mean(table["top1"][sel])) if n else float("nan")
                mean_p = float(np.mean(table["p_true"][sel])) if n else float("nan")
            rows["model"].append(name)
            rows["fraction"].append(float(f))
            rows["accuracy"].append(acc)
            rows["mean_p_true"].append(mean_p)
            rows["n"].append(n)
    return {
        "model": np.array(rows["model"], dtype=object).astype(str),
        "fraction": np.array(rows["fraction"], dtype=np.float64),
        "accuracy": np.array(rows["accuracy"], dtype=np.float64),
        "mean_p_true": np.array(rows["mean_p_true"], dtype=np.float64),
        "n": np.array(rows["n"], dtype=np.int64),
    }
