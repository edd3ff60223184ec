"""Turning a :class:`~uascollab.sim.SimResult` into the run folder's files.

``metrics.json`` and ``trace.parquet`` always; with plots, the paper's Figs. 4, 5, 8-12,
an animation and ``report.html``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from uascollab.scenario import workstation_cells
from uascollab.sim.result import SimResult
from uascollab.workplace import astar


def _fig4_counts(result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|S| of the full state set (Eq. 18) for square grids with the scenario's obstacle
    density, against n_x and n_tau (Fig. 4), computed by the planner's own code."""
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
        free = np.argwhere(~obs)
        a, b = tuple(free[0]), tuple(free[-1])
        for i, nt in enumerate(n_tau_values):
            counts[i, j] = state_count(g, a, b, int(nt), region="full")
    return n_x_values, n_tau_values, counts


def write_figures(result: SimResult, out: Path,
                  progress: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Write the paper's figures for a run; returns caption -> PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uascollab.report import HumanPaths, figures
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
        walking = np.array([row[h] != "" for row in result.human_origin])
        actual = result.human_cells[walking, h] if walking.any() else result.human_cells[:, h]
        humans.append(HumanPaths(spec.name, leg.origin, paths, actual))
    if humans:
        save("Fig. 8: desired paths and actual positions", "fig08_desired_paths.png",
             figures.desired_paths_figure(grid.obstacles, ws, humans))
    probs = []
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
    if probs:
        save("Fig. 9: intention probabilities", "fig09_intention.png",
             figures.intention_figure(result.k, probs))
    acted = result.actions >= 0
    save("Fig. 10: UAS actions", "fig10_actions.png",
         figures.actions_figure(result.k[acted], result.actions[acted]))
    tracks = [result.human_cells[:, h] for h in range(result.human_cells.shape[1])]
    save("Fig. 11: UAS path", "fig11_uas_path.png",
         figures.uas_path_figure(grid.obstacles, ws, result.uas_cells, s.uas.start, s.uas.goal,
                                 human_tracks=tracks))
    if len(result.t):
        save("Fig. 12: x and y against t", "fig12_xy_tracking.png",
             figures.xy_tracking_figure(result.t, result.r, result.r_d))
    return made


def write_run_outputs(result: SimResult, out: Path, *, plots: bool = True,
                      progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write everything for one run into ``out`` (which must exist)."""
    written = result.write(out)
    if not plots:
        return written
    from uascollab.report import animation, html

    figs = write_figures(result, out, progress)
    written += list(figs.values())
    ws = workstation_cells(result.scenario)
    anim = animation.write_animation(out / "animation", result.grid.obstacles, ws,
                                     result.uas_cells, result.human_cells, result.heat,
                                     dpi=96)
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
