"""The result of one fleet run (:mod:`uascollab.sim.fleet_loop`) and its run folder.

``metrics.json`` (fleet figures and a ``per_uas`` section), ``fleet_steps.parquet`` (one row
per step and UAS, 1-based cells), ``per_uas.md`` (the per-UAS table), and with plots a
figure of every UAS's path and an animation, each UAS in its own colour, and
``report.html``.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from uascollab.labels import figure_labels
from uascollab.planning.fleet import FleetStep
from uascollab.scenario import Scenario
from uascollab.sim.outcome import STATUSES
from uascollab.workplace import Grid


def _field(name: str, kind: pa.DataType, unit: str | None = None, *,
           nullable: bool = True) -> pa.Field:
    return pa.field(name, kind, nullable=nullable,
                    metadata=None if unit is None else {"unit": unit})


#: The fleet's step table (``fleet_steps.parquet``): integer indices, units per column.
FLEET_STEP_SCHEMA = pa.schema([
    _field("k", pa.int64(), "step", nullable=False),
    _field("uas", pa.string(), nullable=False),
    _field("airborne", pa.bool_(), nullable=False),
    _field("x_cell", pa.int64(), "cell (1-based)"),
    _field("y_cell", pa.int64(), "cell (1-based)"),
    _field("action", pa.string()),
    _field("plan_status", pa.string()),
    _field("rank", pa.int64()),
    _field("human_x", pa.list_(pa.int64()), "cell (1-based)"),
    _field("human_y", pa.list_(pa.int64()), "cell (1-based)"),
])

#: Statuses a fleet run (and each of its UAS) ends with: the single run's
#: (:data:`~uascollab.sim.outcome.STATUSES`, in priority order).
FLEET_STATUSES = STATUSES

#: Columns of the per-UAS table.
PER_UAS_COLUMNS = ("status", "start", "goal", "departure_step", "arrival_step",
                   "flight_steps", "path_length_m", "min_human_separation_m",
                   "min_uas_separation_m", "rule5_violations",
                   "rule5_goal_blocked_steps", "rule5_holds", "shield_holds", "tracking_rms_m",
                   "tracking_status")


@dataclass(frozen=True)
class UASTrack:
    """One UAS's tracked flight.

    Attributes
    ----------
    name : str
    t : ndarray, shape (N,)
        Control-tick times, s (the run's clock: take-off at ``departure_step · dt``).
    r, r_d : ndarray, shape (N, 3)
        Actual and desired position, m.
    rms_m, max_m : float
        Tracking error, m.
    status : str
        The tracker's status (``"ok"`` or a failure).
    """

    name: str
    t: NDArray[np.float64]
    r: NDArray[np.float64]
    r_d: NDArray[np.float64]
    rms_m: float
    max_m: float
    status: str

    def without_ticks(self) -> UASTrack:
        """The same figures without the per-tick arrays."""
        empty = np.zeros((0, 3))
        return replace(self, t=np.zeros(0), r=empty, r_d=empty)


@dataclass(frozen=True)
class FleetSimResult:
    """Everything a fleet run produced.

    Attributes
    ----------
    status : str
        One of :data:`FLEET_STATUSES`: the worst of the UAS's statuses
        (:func:`~uascollab.sim.fleet_metrics.fleet_status`).
    metrics : dict
        ``metrics.json``; ``metrics["per_uas"][name]`` the per-UAS figures.
    scenario : Scenario
    grid : Grid
    uas_cells : dict of str to ndarray of int64, shape (T, 2)
        Each UAS's 0-based cell at each step, ``(-1, -1)`` when not in the air (on the
        ground before take-off, landed after its landing step).
    human_cells : ndarray of int, shape (T, n_h, 2)
    heat : ndarray, shape (T, n_x, n_y)
        The predicted occupancy at ``τ = 1``.
    tracks : dict of str to UASTrack
    steps : list of FleetStep
        The fleet planner's decisions.
    """

    status: str
    metrics: dict[str, Any]
    scenario: Scenario
    grid: Grid
    uas_cells: dict[str, NDArray[np.int64]]
    human_cells: NDArray[np.int64]
    heat: NDArray[np.float32]
    tracks: dict[str, UASTrack] = field(default_factory=dict)
    steps: list[FleetStep] = field(default_factory=list, repr=False)

    @property
    def per_uas(self) -> dict[str, dict[str, Any]]:
        """The per-UAS section of the metrics."""
        out: dict[str, dict[str, Any]] = self.metrics["per_uas"]
        return out

    def trace_table(self) -> pa.Table:
        """One row per (step, UAS) of :data:`FLEET_STEP_SCHEMA`: ``k``, ``uas``,
        ``airborne``, ``x_cell``, ``y_cell`` (1-based, null when not in the air), the
        action name, the planner's status, the UAS's priority rank, and ``human_x``,
        ``human_y``: every human's 1-based cell at step ``k`` (the same in each UAS's row
        of the step), so that separations can be recomputed from the file."""
        rows: dict[str, list[Any]] = {f.name: [] for f in FLEET_STEP_SCHEMA}
        for n, cells in self.uas_cells.items():
            for k, c in enumerate(cells):
                air = bool(c[0] >= 0)
                plan = self.steps[k].plans.get(n) if k < len(self.steps) else None
                rows["k"].append(k)
                rows["uas"].append(n)
                rows["airborne"].append(air)
                rows["x_cell"].append(int(c[0]) + 1 if air else None)
                rows["y_cell"].append(int(c[1]) + 1 if air else None)
                rows["action"].append(plan.action_name if plan else None)
                rows["plan_status"].append(plan.status if plan else None)
                rows["rank"].append(plan.rank if plan else None)
                hk = self.human_cells[k] + 1
                rows["human_x"].append([int(v) for v in hk[:, 0]])
                rows["human_y"].append([int(v) for v in hk[:, 1]])
        return pa.table(rows, schema=FLEET_STEP_SCHEMA)

    def per_uas_markdown(self) -> str:
        """The per-UAS table in Markdown."""
        head = "| UAS | " + " | ".join(PER_UAS_COLUMNS) + " |"
        lines = [head, "|" + "---|" * (len(PER_UAS_COLUMNS) + 1)]
        for n, row in self.per_uas.items():
            cells = []
            for c in PER_UAS_COLUMNS:
                v = row.get(c)
                cells.append(per_uas_cell(v, "-"))
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def write(self, out: str | os.PathLike[str]) -> list[Path]:
        """Write ``metrics.json``, ``fleet_steps.parquet`` (units and provenance in its
        schema metadata, docs/file-formats.md) and ``per_uas.md`` into ``out``."""
        from uascollab.jsontext import dumps_json
        from uascollab.metadata import provenance, with_metadata, write_portable_parquet

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        m = out / "metrics.json"
        m.write_text(dumps_json(self.metrics, indent=2, sort_keys=True) + "\n")
        t = out / "fleet_steps.parquet"
        table = self.trace_table()
        fidelity = self.metrics.get("fidelity")
        prov = provenance(command=list(sys.argv), scenario=self.metrics.get("scenario"),
                          scenario_sha256=self.metrics.get("scenario_sha256"),
                          seed=self.metrics.get("seed"),
                          fidelity=None if fidelity is None else str(fidelity))
        schema = with_metadata(table.schema, prov, "one row per discrete step and UAS")
        write_portable_parquet(table.replace_schema_metadata(schema.metadata), t)
        p = out / "per_uas.md"
        p.write_text(self.per_uas_markdown())
        return [m, t, p]


def per_uas_cell(value: Any, none: str) -> str:
    """One cell of the per-UAS table: a float to 3 significant digits, ``NaN`` (a
    diverged flight) as ``n/a`` (``f"{nan:.3g}"`` showed ``nan``), ``None`` as ``none``."""
    if value is None:
        return none
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.3g}"
    return str(value)


def per_uas_html(result: FleetSimResult) -> str:
    """The per-UAS table as HTML (the report's)."""
    import html as _html

    from uascollab.report.html import NO_VALUE

    head = "".join(f"<th>{_html.escape(c)}</th>" for c in ("UAS", *PER_UAS_COLUMNS))
    rows = []
    for n, row in result.per_uas.items():
        cells = []
        for c in PER_UAS_COLUMNS:
            v = row.get(c)
            cells.append(_html.escape(per_uas_cell(v, NO_VALUE)))
        rows.append(f"<tr><th scope=\"row\">{_html.escape(n)}</th>"
                    + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return (f'<table class="metrics"><thead><tr>{head}</tr></thead><tbody>'
            + "".join(rows) + "</tbody></table>")


def fleet_path_figure(result: FleetSimResult) -> Any:
    """Every UAS's path in its own colour over the obstacles and workstations, with the
    humans' tracks in grey (a matplotlib figure)."""
    import matplotlib.pyplot as plt

    from uascollab.scenario import workstation_cells

    grid = result.grid
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.imshow(grid.obstacles.T, origin="lower", cmap="Reds", alpha=0.6,
              extent=(0.5, grid.n_x + 0.5, 0.5, grid.n_y + 0.5))
    for p, c in workstation_cells(result.scenario).items():
        ax.plot(c[0] + 1, c[1] + 1, "s", color="0.6", ms=4)
        ax.annotate(p, (c[0] + 1, c[1] + 1), fontsize=6, color="0.4")
    for h in range(result.human_cells.shape[1]):
        hc = result.human_cells[:, h] + 1
        ax.plot(hc[:, 0], hc[:, 1], "-", color="0.5", lw=0.8, alpha=0.7)
    colours = plt.get_cmap("tab10")
    shown = figure_labels(list(result.uas_cells))
    for i, (n, cells) in enumerate(result.uas_cells.items()):
        air = cells[(cells >= 0).all(axis=1)] + 1
        if not len(air):
            continue
        col = colours(i % 10)
        ax.plot(air[:, 0], air[:, 1], "o-", color=col, ms=2.5, lw=1.5, label=shown[i])
        ax.plot(air[0, 0], air[0, 1], "^", color=col, ms=8)
        ax.plot(air[-1, 0], air[-1, 1], "*", color=col, ms=11)
        tr = result.tracks.get(n)
        if tr is not None and len(tr.t):
            # metres are (0-based cell + 1) · cell_size: the 1-based cell number
            ax.plot(tr.r[:, 0] / grid.cell_size, tr.r[:, 1] / grid.cell_size, "-",
                    color=col, lw=0.6, alpha=0.8)
    ax.set_xlim(0.5, grid.n_x + 0.5)
    ax.set_ylim(0.5, grid.n_y + 0.5)
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("y (cell)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{result.scenario.name}: {result.status}")
    fig.tight_layout()
    return fig


def write_fleet_animation(result: FleetSimResult, path: str | os.PathLike[str],
                          fps: int = 4) -> Path:
    """An animated GIF of the run: the heat map, the humans (black), every airborne UAS
    in its own colour (the colours of :func:`fleet_path_figure`) with its trail."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    grid = result.grid
    names = list(result.uas_cells)
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ext = (0.5, grid.n_x + 0.5, 0.5, grid.n_y + 0.5)
    ax.imshow(grid.obstacles.T, origin="lower", cmap="Reds", alpha=0.6, extent=ext)
    heat0 = result.heat[0] if len(result.heat) else np.zeros(grid.shape)
    img = ax.imshow(heat0.T, origin="lower", cmap="Blues", alpha=0.5, extent=ext, vmin=0,
                    vmax=1)
    (hum,) = ax.plot([], [], "ko", ms=4, ls="none")
    dots = [ax.plot([], [], "o", color=colours(i % 10), ms=7, ls="none", label=label)[0]
            for i, label in enumerate(figure_labels(names))]
    trails = [ax.plot([], [], "-", color=colours(i % 10), lw=1.2)[0]
              for i in range(len(names))]
    ax.set_xlim(*ext[:2])
    ax.set_ylim(*ext[2:])
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    title = ax.set_title("")
    n_t = len(result.human_cells)

    def frame(k: int) -> list[Any]:
        if k < len(result.heat):
            img.set_data(result.heat[k].T)
        h = result.human_cells[k] + 1
        hum.set_data(h[:, 0], h[:, 1])
        for i, n in enumerate(names):
            c = result.uas_cells[n][: k + 1]
            air = c[(c >= 0).all(axis=1)] + 1
            now = result.uas_cells[n][k]
            dots[i].set_data(([now[0] + 1], [now[1] + 1]) if now[0] >= 0 else ([], []))
            trails[i].set_data(air[:, 0], air[:, 1])
        title.set_text(f"{result.scenario.name}: k = {k}")
        return [img, hum, title, *dots, *trails]

    anim = FuncAnimation(fig, frame, frames=n_t, blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path


def write_fleet_outputs(result: FleetSimResult, out: str | os.PathLike[str], *,
                        plots: bool = True,
                        progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write a fleet run's folder: the files of :meth:`FleetSimResult.write` and, with
    ``plots``, ``fleet_paths.png``, ``animation.gif`` (one colour per UAS) and
    ``report.html`` (metrics and the per-UAS table)."""
    out = Path(out)
    written = result.write(out)
    if not plots:
        return written
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uascollab.report import html

    fig = fleet_path_figure(result)
    path = out / "fleet_paths.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    if progress:
        progress("fleet paths")
    anim = write_fleet_animation(result, out / "animation.gif")
    written.append(anim)
    if progress:
        progress("animation")
    flat = {k: v for k, v in result.metrics.items() if k != "per_uas"}
    page = html.render_report(
        title=f"uascollab fleet run: {result.scenario.name}", metrics=flat,
        figures={"Every UAS's path (one colour each; triangle: take-off, star: landing)": path},
        animation=anim, notes=[f"{len(result.per_uas)} UAS; the per-UAS table is below "
                               "(also in per_uas.md)."],
        animation_caption="The heat map of the humans' predicted occupancy (blue), the "
        "humans (black) and every airborne UAS in its own colour with its trail")
    page = page.replace("<h2>Metrics</h2>", "<h2>Per UAS</h2>\n" + per_uas_html(result)
                        + "\n<h2>Metrics</h2>", 1)
    report = out / "report.html"
    report.write_text(page, encoding="utf-8")
    written.append(report)
    return written
