"""The result of one closed-loop run and how it is written to disk."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from uascollab.jsontext import dumps_json
from uascollab.metadata import write_portable_parquet
from uascollab.scenario import Scenario
from uascollab.workplace import ACTIONS, Grid


@dataclass(frozen=True)
class HumanLeg:
    """One walk of a human between workstations."""

    human: int
    k_start: int
    origin: str
    destination: str
    candidates: tuple[str, ...]


#: Columns of :meth:`SimResult.trace_table` (``trace.parquet``): typed once, so that a
#: run without humans or without ticks has the columns of any other run (typed from the
#: values, its empty lists were ``list<null>`` and its tick columns ``null``).
TRACE_SCHEMA = pa.schema([
    pa.field("record", pa.string(), nullable=False),
    pa.field("k", pa.int64()),
    pa.field("t", pa.float64(), nullable=False),
    pa.field("uas_x", pa.int64()),
    pa.field("uas_y", pa.int64()),
    pa.field("action", pa.string()),
    pa.field("held", pa.bool_()),
    pa.field("human_x", pa.list_(pa.int64())),
    pa.field("human_y", pa.list_(pa.int64())),
    pa.field("human_origin", pa.list_(pa.string())),
    pa.field("human_candidates", pa.list_(pa.list_(pa.string()))),
    pa.field("intention", pa.list_(pa.list_(pa.float64()))),
    *[pa.field(f"{n}_{a}", pa.float64()) for n in ("r", "r_d") for a in "xyz"],
])


# eq=False, as every result holding arrays: the generated == compared the arrays
# element-wise and raised numpy's 'truth value of an array is ambiguous'
@dataclass(frozen=True, eq=False)
class SimResult:
    """Everything a closed-loop run produced.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES` (:mod:`uascollab.sim.outcome`).
    metrics : dict
        The ``metrics.json`` fields (JSON scalars).
    k : ndarray of int, shape (T,)
        Discrete steps ``0..T-1``.
    uas_cells : ndarray of int, shape (T, 2)
        The UAS's cell at each step (0-based).
    actions : ndarray of int, shape (T,)
        Action taken at each step (index into ``ACTIONS``; -1 at the last step).
    held : ndarray of bool, shape (T,)
        Whether the Rule-5 supervisor changed the planner's choice.
    human_cells : ndarray of int, shape (T, n_h, 2)
    human_origin, human_destination : list of list of str, (T, n_h)
        The origin workstation and the (hidden) true destination; ``""`` when idle.
    human_candidates : list of list of tuple of str, (T, n_h)
    probabilities : list of list of ndarray, (T, n_h)
        Intention probabilities over the candidates (empty when idle).
    heat : ndarray, shape (T, n_x, n_y)
        The predicted occupancy at ``τ = 1`` at each step (for the animation).
    t, r, r_d : ndarray, shapes (N,), (N, 3), (N, 3)
        Control ticks: time (s), actual and desired position (m). Empty if not tracked.
    legs : list of HumanLeg
    """

    status: str
    metrics: dict[str, Any]
    scenario: Scenario
    grid: Grid
    k: NDArray[np.int64]
    uas_cells: NDArray[np.int64]
    actions: NDArray[np.int64]
    held: NDArray[np.bool_]
    human_cells: NDArray[np.int64]
    human_origin: list[list[str]]
    human_destination: list[list[str]]
    human_candidates: list[list[tuple[str, ...]]]
    probabilities: list[list[NDArray[np.float64]]]
    heat: NDArray[np.float32]
    t: NDArray[np.float64]
    r: NDArray[np.float64]
    r_d: NDArray[np.float64]
    legs: list[HumanLeg] = field(default_factory=list)
    timings_ms: dict[str, list[float]] = field(default_factory=dict)

    @property
    def reached_goal(self) -> bool:
        return self.status == "reached_goal" or bool(self.metrics.get("reached_goal"))

    def trace_table(self) -> pa.Table:
        """The run as one long-format table (``trace.parquet``).

        Column ``record`` is ``"step"`` for a discrete step (UAS cell and action, every
        human's cell, origin, candidates and intention probabilities, as lists over the
        humans) and ``"tick"`` for a control tick (``t``, ``r``, ``r_d``); the columns of
        the other kind are null. Cells are 1-based, as in scenario files. The columns
        and types are :data:`TRACE_SCHEMA`'s in every run.
        """
        n_steps = len(self.k)
        n_ticks = len(self.t)
        dt = self.scenario.clock.dt
        null_s: list[None] = [None] * n_ticks
        step_cols: dict[str, list[Any]] = {
            "record": ["step"] * n_steps + ["tick"] * n_ticks,
            "k": [int(v) for v in self.k] + null_s,
            "t": [float(v) * dt for v in self.k] + [float(v) for v in self.t],
            "uas_x": [int(c[0]) + 1 for c in self.uas_cells] + null_s,
            "uas_y": [int(c[1]) + 1 for c in self.uas_cells] + null_s,
            "action": [ACTIONS[a] if a >= 0 else None for a in self.actions] + null_s,
            "held": [bool(h) for h in self.held] + null_s,
            "human_x": [[int(c[0]) + 1 for c in row] for row in self.human_cells] + null_s,
            "human_y": [[int(c[1]) + 1 for c in row] for row in self.human_cells] + null_s,
            "human_origin": [list(r) for r in self.human_origin] + null_s,
            "human_candidates": [[list(c) for c in r] for r in self.human_candidates] + null_s,
            "intention": [[[float(x) for x in p] for p in r] for r in self.probabilities]
            + null_s,
        }
        tick_pad: list[None] = [None] * n_steps
        for name, arr in (("r", self.r), ("r_d", self.r_d)):
            for j, axis in enumerate("xyz"):
                step_cols[f"{name}_{axis}"] = tick_pad + [float(v) for v in arr[:, j]]
        return pa.table(step_cols, schema=TRACE_SCHEMA)

    def write(self, out: str | os.PathLike[str]) -> list[Path]:
        """Write ``metrics.json`` and ``trace.parquet`` into the folder ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        metrics_path = out / "metrics.json"
        metrics_path.write_text(dumps_json(self.metrics, indent=2, sort_keys=True) + "\n")
        trace_path = out / "trace.parquet"
        write_portable_parquet(self.trace_table(), trace_path)
        return [metrics_path, trace_path]
