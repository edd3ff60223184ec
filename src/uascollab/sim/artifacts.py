"""Turning a :class:`~uascollab.sim.SimResult` into the run folder's files.

``metrics.json``, ``steps.parquet`` (one row per discrete step ``k``) and
``ticks.parquet`` (one row per control tick) always; with plots, the paper's Figs. 4, 5,
8-12, the separation over time, an animation and ``report.html``. Both Parquet files
carry units (field metadata ``unit`` and unit suffixes in the names) and the run's
provenance in their schema metadata (:func:`uascollab.sweep.schema.read_metadata`);
``docs/file-formats.md`` lists every column.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from uascollab.jsontext import dumps_json
from uascollab.metadata import provenance, with_metadata, write_portable_parquet
from uascollab.scenario import workstation_cells
from uascollab.sim.monitor import continuous_separation_m, step_safety
from uascollab.sim.outcome import COLLISION_DISTANCE_M
from uascollab.sim.result import SimResult
from uascollab.workplace import ACTIONS, astar

PathLike = str | os.PathLike[str]


def _f(name: str, typ: pa.DataType, unit: str = "", *, nullable: bool = True) -> pa.Field:
    return pa.field(name, typ, nullable=nullable, metadata={"unit": unit} if unit else None)


#: Columns of ``steps.parquet``: one row per discrete step ``k``.
STEP_SCHEMA = pa.schema([
    _f("k", pa.int64(), "step", nullable=False),
    _f("t_s", pa.float64(), "s", nullable=False),
    _f("uas_x", pa.int64(), "cell (1-based)", nullable=False),
    _f("uas_y", pa.int64(), "cell (1-based)", nullable=False),
    _f("action", pa.string()),
    _f("held", pa.bool_(), nullable=False),
    _f("separation_m", pa.float64(), "m"),
    _f("human_x", pa.list_(pa.int64()), "cell (1-based)"),
    _f("human_y", pa.list_(pa.int64()), "cell (1-based)"),
    _f("human_origin", pa.list_(pa.string())),
    _f("human_destination", pa.list_(pa.string())),
    _f("human_candidates", pa.list_(pa.list_(pa.string()))),
    _f("intention", pa.list_(pa.list_(pa.float64())), "probability"),
])

#: Columns of ``ticks.parquet``: one row per control tick (empty when not tracked).
TICK_SCHEMA = pa.schema([
    _f("tick", pa.int64(), "tick", nullable=False),
    _f("k", pa.int64(), "step", nullable=False),
    _f("t_s", pa.float64(), "s", nullable=False),
    *[_f(f"{n}_{a}_m", pa.float64(), "m") for n in ("r", "r_d") for a in "xyz"],
    _f("separation_m", pa.float64(), "m"),
])


def run_provenance(result: SimResult, command: Sequence[str] | None = None) -> dict[str, Any]:
    """The provenance written into a run's Parquet files."""
    s = result.scenario
    fidelity = getattr(s, "fidelity", None)
    return provenance(
        command=list(sys.argv) if command is None else list(command),
        scenario=s.name, scenario_sha256=result.metrics.get("scenario_sha256"),
        seed=result.metrics.get("seed"), planner=result.metrics.get("planner"),
        fidelity=None if fidelity is None else str(getattr(fidelity, "preset", fidelity)),
    )


def steps_table(result: SimResult) -> pa.Table:
    """The discrete steps of a run as a table of :data:`STEP_SCHEMA` (cells 1-based)."""
    dt = result.scenario.clock.dt
    sep = step_safety(result.grid, result.uas_cells, result.human_cells,
                      result.scenario.perception.d).separation_cells * result.grid.cell_size
    cols: dict[str, list[Any]] = {
        "k": [int(v) for v in result.k],
        "t_s": [float(v) * dt for v in result.k],
        "uas_x": [int(c[0]) + 1 for c in result.uas_cells],
        "uas_y": [int(c[1]) + 1 for c in result.uas_cells],
        "action": [ACTIONS[a] if a >= 0 else None for a in result.actions],
        "held": [bool(h) for h in result.held],
        "separation_m": [float(v) if np.isfinite(v) else None for v in sep],
        "human_x": [[int(c[0]) + 1 for c in row] for row in result.human_cells],
        "human_y": [[int(c[1]) + 1 for c in row] for row in result.human_cells],
        "human_origin": [list(r) for r in result.human_origin],
        "human_destination": [list(r) for r in result.human_destination],
        "human_candidates": [[list(c) for c in r] for r in result.human_candidates],
        "intention": [[[float(x) for x in p] for p in r] for r in result.probabilities],
    }
    return pa.Table.from_pydict(cols, schema=STEP_SCHEMA)


def ticks_table(result: SimResult) -> pa.Table:
    """The control ticks of a run as a table of :data:`TICK_SCHEMA` (metres, seconds)."""
    t = np.asarray(result.t, dtype=np.float64)
    dt = result.scenario.clock.dt
    cols: dict[str, Any] = {
        "tick": np.arange(len(t), dtype=np.int64),
        "k": np.floor(t / dt + 1e-9).astype(np.int64),
        "t_s": t,
    }
    for name, arr in (("r", result.r), ("r_d", result.r_d)):
        a = np.asarray(arr, dtype=np.float64).reshape(-1, 3)
        for j, axis in enumerate("xyz"):
            cols[f"{name}_{axis}_m"] = a[:, j]
    if len(t) and result.human_cells.shape[1]:
        step_t = np.asarray(result.k, dtype=np.float64) * dt
        sep = continuous_separation_m(t, np.asarray(result.r)[:, :2], step_t,
                                      result.grid.to_metres(result.human_cells))
        cols["separation_m"] = pa.array(sep, mask=~np.isfinite(sep))
    else:
        cols["separation_m"] = pa.nulls(len(t), pa.float64())
    return pa.Table.from_pydict(cols, schema=TICK_SCHEMA)


def write_parquet(table: pa.Table, path: PathLike, prov: dict[str, Any],
                  description: str) -> Path:
    """Write ``table`` with the units and provenance metadata of ``docs/file-formats.md``."""
    p = Path(path)
    schema = with_metadata(table.schema, prov, description)
    write_portable_parquet(table.replace_schema_metadata(schema.metadata), p)
    return p


def write_run_files(result: SimResult, out: PathLike,
                    command: Sequence[str] | None = None) -> list[Path]:
    """Write ``metrics.json``, ``steps.parquet`` and ``ticks.parquet`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics_path = out / "metrics.json"
    metrics_path.write_text(dumps_json(result.metrics, indent=2, sort_keys=True) + "\n")
    prov = run_provenance(result, command)
    steps = write_parquet(steps_table(result), out / "steps.parquet", prov,
                          "one row per discrete step k")
    ticks = write_parquet(ticks_table(result), out / "ticks.parquet", prov,
                          "one row per control tick of the tracked flight")
    return [metrics_path, steps, ticks]


def _fig4_counts(result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|S| of the full state set (Eq. 18) for square grids with the scenario's obstacle
    density, against n_x and n_tau (Fig. 4), computed by the planner's own code."""
    from scipy import ndimage

    from uascollab.planning import state_count
    from uascollab.workplace import Grid

    n_x_values = np.array([10, 25, 50, 100, 200])
    n_tau_values = np.array([10, 20, 50, 100])
    counts = np.zeros((len(n_tau_values), len(n_x_values)), dtype=np.int64)
    base = result.grid.obstacles
    for j, n in enumerate(n_x_values):
        # Tile/crop the scenario's obstacle map onto an n x n grid.
        reps = (int(np.ceil(n / base.shape[0])), int(np.ceil(n / base.shape[1])))
        obs = np.tile(base, reps)[:n, :n]
        g = Grid(int(n), int(n), result.grid.cell_size, obs)
        # start and goal in the largest 4-connected free region (a tiled map with walls,
        # as a map file's, splits into rooms)
        labels, n_lab = ndimage.label(~obs)
        sizes = np.bincount(labels.ravel())[1:]
        free = np.argwhere(labels == 1 + int(np.argmax(sizes))) if n_lab else np.argwhere(~obs)
        a, b = tuple(free[0]), tuple(free[-1])
        for i, nt in enumerate(n_tau_values):
            counts[i, j] = state_count(g, a, b, int(nt), region="full")
    return n_x_values, n_tau_values, counts


def first_walk_steps(origins: list[str], origin: str) -> NDArray[np.bool_]:
    """The steps of a human's first walk, from its per-step walk origins (``""`` while
    not walking): the first unbroken run of steps walking from ``origin``, and the step
    after it, where the walk ended.

    Fig. 8 draws the desired paths of the first walk only; its dots were every walking
    step, so a second walk's positions looked like strays on the way to the first goal.
    The step after the walk is the cell the human arrived at (recorded as not walking):
    without it the dots stopped one cell short, and a human who stood at the end of
    their walk for the rest of the run had that cell missing from the figure.

    >>> first_walk_steps(["", "35", "35", "", "22", "22"], "35").tolist()
    [False, True, True, True, False, False]
    """
    walking = np.array([o == origin for o in origins], dtype=bool)
    if walking.any():
        first = int(np.argmax(walking))
        after = np.flatnonzero(~walking[first:])
        if len(after):
            end = first + int(after[0])  # the first step no longer walking: the arrival
            walking[end] = True
            walking[end + 1:] = False
    return walking


def write_figures(result: SimResult, out: PathLike,
                  progress: Callable[[str], None] | None = None,
                  collision_distance: float = COLLISION_DISTANCE_M) -> dict[str, Path]:
    """Write the paper's figures and the separation over time (with ``collision_distance``,
    metres, drawn) for a run; returns caption -> PNG path."""
    out = Path(out)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uascollab.report import HumanPaths, figures
    from uascollab.report._style import human_colour
    from uascollab.trajectory import beta_closed_form

    s = result.scenario
    grid = result.grid
    ws = workstation_cells(s)
    out.mkdir(parents=True, exist_ok=True)
    made: dict[str, Path] = {}

    def save(caption: str, name: str, fig: object) -> None:
        path = out / name
        fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        made[caption] = path
        if progress:
            progress(caption)

    n_x, n_tau, counts = _fig4_counts(result)
    save("Fig. 4: |S| against n_x and n_tau", "fig04_state_count.png",
         figures.state_count_figure(n_x, n_tau, counts))
    dt = s.clock.dt
    tt = np.linspace(0.0, dt, 201)
    save("Fig. 5: beta and its derivatives", "fig05_beta.png",
         figures.beta_figure(tt, beta_closed_form(tt, dt).T, dt))

    humans = []
    for h, spec in enumerate(s.humans):
        legs = [leg for leg in result.legs if leg.human == h]
        if not legs:
            continue
        leg = legs[0]
        paths = {c: astar(grid, ws[leg.origin], ws[c]) for c in leg.candidates}
        walking = first_walk_steps([row[h] for row in result.human_origin], leg.origin)
        actual = result.human_cells[walking, h] if walking.any() else result.human_cells[:, h]
        humans.append(HumanPaths(spec.name, leg.origin, paths, actual, colour=human_colour(h)))
    if humans:
        save("Fig. 8: desired paths and actual positions", "fig08_desired_paths.png",
             figures.desired_paths_figure(grid.obstacles, ws, humans))
    probs = []
    prob_colours: list[str] = []
    for h, spec in enumerate(s.humans):
        legs = [leg for leg in result.legs if leg.human == h]
        if not legs:
            continue
        cands = list(legs[0].candidates)
        # Before departure the belief is the uniform prior; after arrival it holds the
        # last estimate of the leg.
        rows = []
        last = np.full(len(cands), 1.0 / len(cands))
        for p, o in zip(result.probabilities, result.human_origin, strict=True):
            if len(p[h]) == len(cands) and o[h] == legs[0].origin:
                last = p[h]
            rows.append(last)
        probs.append((spec.name, cands, np.asarray(rows)))
        prob_colours.append(human_colour(h))
    if probs:
        save("Fig. 9: intention probabilities", "fig09_intention.png",
             figures.intention_figure(result.k, probs, colours=prob_colours))
    acted = result.actions >= 0
    save("Fig. 10: UAS actions", "fig10_actions.png",
         figures.actions_figure(result.k[acted], result.actions[acted]))
    tracks = [result.human_cells[:, h] for h in range(result.human_cells.shape[1])]
    save("Fig. 11: UAS path", "fig11_uas_path.png",
         figures.uas_path_figure(grid.obstacles, ws, result.uas_cells, s.uas.start, s.uas.goal,
                                 human_tracks=tracks, human_names=[h.name for h in s.humans]))
    if result.human_cells.shape[1]:
        diff = (result.human_cells - result.uas_cells[:, None, :]).astype(np.float64)
        sep = np.sqrt((diff ** 2).sum(axis=2)) * grid.cell_size
        tick_sep = None
        if len(result.t):
            tick_sep = ticks_table(result)["separation_m"].to_numpy(zero_copy_only=False)
        save("UAS-human separation over time", "fig_separation.png",
             figures.separation_figure(result.k * s.clock.dt, sep, collision_distance,
                                       names=[h.name for h in s.humans],
                                       t_ticks=result.t if len(result.t) else None,
                                       separation_ticks=tick_sep))
    if len(result.t):
        save("Fig. 12: x and y against t, and the altitude", "fig12_xy_tracking.png",
             figures.xy_tracking_figure(result.t, result.r, result.r_d))
    return made


def write_run_outputs(result: SimResult, out: PathLike, *, plots: bool = True,
                      progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write everything for one run into ``out``."""
    out = Path(out)
    written = write_run_files(result, out)
    if not plots:
        return written
    from uascollab.report import animation, html

    figs = write_figures(result, out, progress)
    written += list(figs.values())
    ws = workstation_cells(result.scenario)
    anim = animation.write_animation(out / "animation", result.grid.obstacles, ws,
                                     result.uas_cells, result.human_cells, result.heat,
                                     dpi=96, goal=ws[result.scenario.uas.goal],
                                     start=ws[result.scenario.uas.start],
                                     human_names=[h.name for h in result.scenario.humans])
    if progress:
        progress("animation")
    written.append(anim)
    notes = [
        "Cells are the paper's 1-based numbers; the scenario's reconstructed values are "
        "marked in its file.",
        f"Planner: {result.metrics['planner']}; seed {result.metrics['seed']}.",
    ]
    report = html.write_report(out / "report.html", title=f"uascollab run: {result.scenario.name}",
                               metrics=result.metrics, figures=figs, animation=anim, notes=notes)
    written.append(report)
    return written
