"""How the choice of intention model changes the closed loop's safety (issue 14, point 5).

:func:`compare_intention_models` runs one scenario over many seeds with each intention
model in the perception stage (everything else equal: humans, destinations, walkers'
random draws, planner) and collects the safety outcome of every run: minimum
separation (metres), MNS intrusions (steps × humans), steps, and whether the goal was
reached.

The model is set through the scenario's ``perception.intention_model`` (any registered
intention model), and the copy is re-validated like a sweep's override.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import DataError
from uascollab.perception.factory import intention_model_names

#: Metrics collected per run, from :attr:`SimResult.metrics`.
METRICS: tuple[str, ...] = ("min_separation_m", "mns_intrusions", "steps", "reached_goal")

#: The type of each column of the rows (``collision`` only in :func:`sweep_rows`).
_COLUMN_TYPES: dict[str, Any] = {
    "model": str, "seed": np.int64, "min_separation_m": np.float64,
    "mns_intrusions": np.int64, "steps": np.int64, "reached_goal": bool, "collision": bool,
}


def _add_run(rows: dict[str, list[Any]], model: str, seed: Any,
             metrics: Mapping[str, Any]) -> None:
    """Append one run to ``rows``: its model, seed and :data:`METRICS` (a missing
    separation, no humans, is NaN)."""
    sep = metrics["min_separation_m"]
    rows["model"].append(model)
    rows["seed"].append(int(seed))
    rows["min_separation_m"].append(float("nan") if sep is None else float(sep))
    rows["mns_intrusions"].append(int(metrics["mns_intrusions"]))
    rows["steps"].append(int(metrics["steps"]))
    rows["reached_goal"].append(bool(metrics["reached_goal"]))


def _as_columns(rows: dict[str, list[Any]]) -> dict[str, NDArray[Any]]:
    """``rows`` as arrays of the types in :data:`_COLUMN_TYPES`, in the same order."""
    return {c: np.array(v, dtype=object).astype(str) if _COLUMN_TYPES[c] is str
            else np.array(v, dtype=_COLUMN_TYPES[c]) for c, v in rows.items()}


def with_intention_model(scenario: Any, model: str) -> Any:
    """A copy of ``scenario`` whose perception uses intention model ``model``."""
    from uascollab.scenario.overrides import apply_overrides

    if model not in intention_model_names():
        raise DataError(
            f"unknown intention model {model!r}; choose one of {intention_model_names()}"
        )
    return apply_overrides(scenario, {"perception.intention_model": model})


def with_motion(scenario: Any, motion: Any) -> Any:
    """A copy of ``scenario`` where every human walks with ``motion`` (a motion spec)."""
    humans = tuple(h.model_copy(update={"motion": motion}) for h in scenario.humans)
    return scenario.model_copy(update={"humans": humans})


def compare_intention_models(
    scenario: Any,
    models: Sequence[str],
    seeds: Sequence[int],
    *,
    planner: str = "mdp",
    track: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, NDArray[Any]]:
    """Run ``scenario`` for every (model, seed) and return one row per run.

    Parameters
    ----------
    scenario : Scenario
    models : sequence of str
        Intention models (names of the factory).
    seeds : sequence of int
        The same seeds for every model (paired comparison).
    planner : str, default "mdp"
    track : bool, default False
        Fly the waypoints with the tracking controller (slower; off: discrete loop).
    progress : callable (done, total), optional

    Returns
    -------
    dict of str to ndarray
        ``model`` (str), ``seed`` (int64) and the :data:`METRICS` columns
        (``min_separation_m`` float64, NaN without humans; ``mns_intrusions`` and
        ``steps`` int64; ``reached_goal`` bool).
    """
    from uascollab.sim.loop import simulate

    rows: dict[str, list[Any]] = {c: [] for c in ("model", "seed", *METRICS)}
    total = len(models) * len(seeds)
    done = 0
    for name in models:
        sc = with_intention_model(scenario, name)
        for seed in seeds:
            m = simulate(sc, planner=planner, seed=int(seed), track=track, record_ticks=False)
            _add_run(rows, name, seed, m.metrics)
            done += 1
            if progress is not None:
                progress(done, total)
    return _as_columns(rows)


def sweep_rows(folders: Sequence[str | Path]) -> dict[str, NDArray[Any]]:
    """The runs of ``uascollab sweep`` folders as :func:`compare_intention_models` rows.

    Each folder is one sweep (``--vary perception.intention_model=[NAME]``, or several
    names); the model of a run is its ``vary.perception.intention_model`` value (the
    scenario's own model when the sweep did not vary it). Runs that raised are left
    out; ``collision`` (status ``"collision"``) is added.

    Raises
    ------
    DataError
        For a folder without sweep results.
    """
    from uascollab.errors import SweepError
    from uascollab.sweep.store import read_results

    cols: dict[str, list[Any]] = {c: [] for c in ("model", "seed", *METRICS, "collision")}
    for folder in folders:
        try:
            t = read_results(folder).to_pydict()
        except SweepError as exc:
            raise DataError(f"{folder}: no sweep results ({exc})") from None
        if not t.get("run_index"):
            raise DataError(f"{folder}: no sweep results (no run recorded)")
        col = "vary.perception.intention_model"
        if col not in t:
            raise DataError(f"{folder}: the sweep did not vary perception.intention_model")
        order = sorted(range(len(t["run_index"])), key=lambda i: t["run_index"][i])
        for i in order:
            if t["error"][i] is not None:
                continue
            _add_run(cols, str(t[col][i]), t["seed"][i], {m: t[m][i] for m in METRICS})
            cols["collision"].append(t["status"][i] == "collision")
    return _as_columns(cols)


def summarise_runs(
    rows: dict[str, NDArray[Any]], reference: str | None = None
) -> list[dict[str, Any]]:
    """Per model: runs, goal rate, median and 5th percentile of minimum separation,
    mean MNS intrusions, share of runs with an intrusion, median steps (reached runs),
    and the collision rate when ``rows`` has a ``collision`` column.

    With ``reference`` (a model name), each model's runs are paired by seed with the
    reference's: ``fewer_intrusions`` / ``more_intrusions`` count the seeds where this
    model had fewer / more MNS intrusions than the reference.
    """
    out = []
    for name in dict.fromkeys(rows["model"].tolist()):
        sel = rows["model"] == name
        sep = rows["min_separation_m"][sel]
        intr = rows["mns_intrusions"][sel]
        reached = rows["reached_goal"][sel]
        steps = rows["steps"][sel][reached]
        out.append({
            "model": name,
            "runs": int(sel.sum()),
            "reached": float(reached.mean()),
            "min_sep_median_m": float(np.nanmedian(sep)),
            "min_sep_p05_m": float(np.nanpercentile(sep, 5)),
            "mns_intrusions_mean": float(intr.mean()),
            "runs_with_intrusion": float((intr > 0).mean()),
            "steps_median": float(np.median(steps)) if steps.size else float("nan"),
        })  # fmt: skip
        if "collision" in rows:
            out[-1]["collision_rate"] = float(rows["collision"][sel].mean())
        if reference is not None:
            ref = rows["model"] == reference
            ref_intr = dict(zip(rows["seed"][ref].tolist(), rows["mns_intrusions"][ref].tolist(),
                                strict=True))  # fmt: skip
            pairs = [(i, ref_intr[s]) for s, i in zip(rows["seed"][sel].tolist(), intr.tolist(),
                                                      strict=True) if s in ref_intr]  # fmt: skip
            out[-1]["paired_seeds"] = len(pairs)
            out[-1]["fewer_intrusions"] = sum(a < b for a, b in pairs)
            out[-1]["more_intrusions"] = sum(a > b for a, b in pairs)
    return out
