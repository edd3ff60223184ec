"""Benchmark of fleet planning (``uascollab bench fleet``).

For each grid ``n × n`` (default 50 × 50 and 200 × 200, 10 % random obstacles, three
moving synthetic humans) and fleet size ``N`` (default 1, 2, 4, 8, 16; random start and
goal cells at least ``n / 3`` apart, so routes cross), the fleet flies ``--steps`` steps
of the receding-horizon loop (perfect tracking). At every step:

* the per-step time of :meth:`FleetPlanner.plan` (prioritized: ``N`` MDP solves with
  the higher-priority paths forbidden, rollouts, priorities, stall checks);
* the baseline, measured in the same run at the same cells and heat map: the paper's
  single-UAS replan :meth:`MDPPlanner.plan` (fused kernel) of every UAS, one after the
  other, summed (``N ×`` the single-UAS replan time).

The two are timed back to back, their order alternating from step to step (so neither
profits from a cache the other warmed). Printed: medians over the steps of the fleet
time, of the single-UAS replan time and of the ratio ``fleet / (sum of the N single
replans)`` (target ``<= 1.5``), in wall-clock time and in the thread's CPU time (on a
shared machine wall-clock times include waiting for a core).

``--layout ring`` puts the UAS evenly on a circle of radius ``0.4 n``, each flying to
the antipodal point, so that every route crosses the centre (dense encounters; the
plans then are ``truncated`` or ``yielding`` more often and cost extra solves).

``--campaign K`` flies ``K`` random fleets
(:func:`~uascollab.planning.fleet_sim.fleet_campaign`) with prioritized and with
independent planning and counts outcomes, collisions and separation violations.

``--optimality K`` instead runs :func:`~uascollab.planning.fleet_joint.optimality_study`
on ``K`` random two-UAS instances (grids 5-12, horizons 4-10) and prints how often and by
how much prioritized planning is suboptimal against the joint-state optimum.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from uascollab.errors import PlanningError
from uascollab.jsontext import dumps_json
from uascollab.planning import MDPPlanner, PlannerParams
from uascollab.planning.fleet import FleetParams, FleetPlanner, UASSpec
from uascollab.planning.fleet_joint import optimality_study
from uascollab.planning.fleet_sim import SyntheticHuman, fleet_campaign, synthetic_heat
from uascollab.workplace.grid import Grid

DEFAULT_GRIDS = (50, 200)
DEFAULT_FLEETS = (1, 2, 4, 8, 16)
#: Bounds of ``--grids`` (cells per side) and ``--uas``.
MIN_GRID, MAX_GRID, MAX_FLEET = 8, 2000, 256


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench fleet``."""
    from uascollab.commands.argtypes import bounded_int, non_negative_int, positive_int

    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--grids", nargs="+", type=bounded_int(MIN_GRID, MAX_GRID),
                        default=list(DEFAULT_GRIDS), metavar="N",
                        help=f"grid sizes N (N x N cells, {MIN_GRID}..{MAX_GRID})")
    parser.add_argument("--uas", nargs="+", type=bounded_int(1, MAX_FLEET),
                        default=list(DEFAULT_FLEETS), metavar="N",
                        help=f"fleet sizes (1..{MAX_FLEET})")
    parser.add_argument("--n-tau", type=bounded_int(2, 10_000), default=30,
                        help="horizon layers")
    parser.add_argument("--steps", type=positive_int, default=15, help="timed steps (medians)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--layout", choices=("random", "ring"), default="random",
                        help="random start/goal pairs, or a ring with antipodal goals "
                             "(every route crosses the centre: dense encounters)")
    parser.add_argument("--campaign", type=positive_int, default=None, metavar="K",
                        help="run K random fleets, prioritized vs independent")
    parser.add_argument("--priority", choices=("nearest", "farthest"), default="nearest",
                        help="priority rule of the fleet (all modes)")
    parser.add_argument("--optimality", type=positive_int, default=None, metavar="K",
                        help="run the prioritized-vs-joint-optimum study on K instances")


def _ring(grid: Grid, n_uas: int) -> list[UASSpec]:
    """UAS evenly on a circle of radius 0.4 n, each flying to the antipodal point."""
    n = grid.n_x
    free = np.argwhere(grid.free)
    c = (n - 1) / 2.0
    specs = []
    for i in range(n_uas):
        a = 2 * np.pi * i / n_uas
        ends = []
        for ang in (a, a + np.pi):
            p = np.array([c + 0.4 * n * np.cos(ang), c + 0.4 * n * np.sin(ang)])
            j = int(np.argmin(np.hypot(*(free - p).T)))
            ends.append((int(free[j][0]), int(free[j][1])))
        specs.append(UASSpec(f"u{i}", ends[0], ends[1]))
    return specs


def instance(n: int, n_uas: int, n_tau: int, seed: int = 0, layout: str = "random"
             ) -> tuple[Grid, list[UASSpec], list[SyntheticHuman], PlannerParams]:
    """Grid, fleet and humans of one benchmark case (module docstring)."""
    rng = np.random.default_rng(seed)
    obs = rng.random((n, n)) < 0.10
    obs[0, :] = False
    obs[:, -1] = False
    grid = Grid(n, n, obstacles=obs)
    params = PlannerParams(n_tau=n_tau)
    free = np.argwhere(~obs)
    specs: list[UASSpec] = _ring(grid, n_uas) if layout == "ring" else []
    used: list[tuple[int, int]] = []
    tries = 0
    while len(specs) < n_uas:
        tries += 1
        if tries > 100_000:
            raise PlanningError(f"could not place {n_uas} UAS on a {n}x{n} grid")
        s, g = [(int(free[i][0]), int(free[i][1])) for i in rng.choice(len(free), 2)]
        if max(abs(s[0] - g[0]), abs(s[1] - g[1])) < n // 3:
            continue
        if any(max(abs(c[0] - u[0]), abs(c[1] - u[1])) < 3 for u in used for c in (s, g)):
            continue
        try:
            MDPPlanner(grid, s, g, PlannerParams(n_tau=2))
        except PlanningError:
            continue
        used += [s, g]
        specs.append(UASSpec(f"u{len(specs)}", s, g))
    humans = [SyntheticHuman((float(rng.uniform(0, n)), float(rng.uniform(0, n))),
                             (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5))),
                             2.0) for _ in range(3)]
    return grid, specs, humans, params


def _timed(fn: Any, *args: Any) -> tuple[Any, float, float]:
    """``fn(*args)``, its wall and thread-CPU times in milliseconds."""
    w0, c0 = time.perf_counter(), time.thread_time()
    out = fn(*args)
    return out, (time.perf_counter() - w0) * 1e3, (time.thread_time() - c0) * 1e3


def measure(n: int, n_uas: int, n_tau: int, steps: int, seed: int = 0,
            layout: str = "random", priority: str = "nearest") -> dict[str, Any]:
    """Medians for one grid and fleet size (module docstring)."""
    grid, specs, humans, params = instance(n, n_uas, n_tau, seed, layout)
    fleet = FleetPlanner(grid, specs, params, FleetParams(priority=priority))  # type: ignore[arg-type]
    single = {s.name: MDPPlanner(grid, s.start, s.goal, params) for s in specs}
    cells = {s.name: s.start for s in specs}
    heat = synthetic_heat(grid, humans, 0, n_tau)
    fleet.plan(0, cells, heat)  # warm-up: numba compilation, page faults
    for s in specs:
        single[s.name].plan(0, s.start, heat)
    fw, fc, sw, sc, rw, rc, one_w = [], [], [], [], [], [], []
    statuses: dict[str, int] = {}
    for k in range(steps):
        if not cells:
            break
        heat = synthetic_heat(grid, humans, k, n_tau)

        if k % 2 == 0:
            step, w, cpu = _timed(fleet.plan, k, cells, heat)
            singles = [_timed(single[x].plan, k, c, heat)[1:] for x, c in cells.items()]
        else:
            singles = [_timed(single[x].plan, k, c, heat)[1:] for x, c in cells.items()]
            step, w, cpu = _timed(fleet.plan, k, cells, heat)
        s_w = sum(t[0] for t in singles)
        s_c = sum(t[1] for t in singles)
        fw.append(w)
        fc.append(cpu)
        sw.append(s_w)
        sc.append(s_c)
        rw.append(w / s_w)
        rc.append(cpu / max(s_c, 1e-9))
        one_w += [t[0] for t in singles]
        for p in step.plans.values():
            statuses[p.status] = statuses.get(p.status, 0) + 1
        cells = {x: c for x, c in step.next_cells.items() if c != fleet.mdps[x].goal}
    med = lambda v: float(np.median(v))  # noqa: E731
    return {
        "grid": n, "uas": n_uas, "n_tau": n_tau, "steps": len(fw),
        "fleet_ms": med(fw), "single_ms": med(one_w), "n_single_ms": med(sw),
        "ratio": med(rw), "fleet_cpu_ms": med(fc), "n_single_cpu_ms": med(sc),
        "ratio_cpu": med(rc), "statuses": statuses,
    }


def main(args: argparse.Namespace) -> int:
    """Run the benchmark; prints a table (or JSON with ``--json``); returns 0."""
    from uascollab.errors import PlanningError
    from uascollab.resources import check_memory, planner_bytes

    if args.campaign is not None and args.optimality is not None:
        raise PlanningError("--campaign and --optimality are two studies: give one (the "
                            "campaign ran alone, the study was silently skipped)")
    if args.campaign is None and args.optimality is None:
        for n in args.grids:  # refuse before allocating anything (resources limit)
            for u in args.uas:
                # the fleet's planners and the baseline's, one each per UAS, over the whole
                # grid at worst, and the heat map
                check_memory(2 * u * planner_bytes(int(args.n_tau), n * n, 8)
                             + 8.0 * int(args.n_tau) * n * n,
                             f"bench fleet grid {n}x{n} with {u} UAS (n_tau={args.n_tau})")
    if args.campaign is not None:
        t0 = time.perf_counter()
        camp = fleet_campaign(int(args.campaign), int(args.seed), priority=args.priority)
        if args.json:
            print(dumps_json(camp, indent=1))
            return 0
        keys = list(camp["prioritized"])
        print(" | ".join(["mode", *keys]))
        for mode, row in camp.items():
            print(" | ".join([mode, *(f"{row[k]:.6g}" for k in keys)]))
        print(f"{time.perf_counter() - t0:.1f} s")
        return 0
    if args.optimality is not None:
        t0 = time.perf_counter()
        study = optimality_study(int(args.optimality), int(args.seed),
                                 priority=args.priority)
        study["seconds"] = time.perf_counter() - t0
        if args.json:
            print(dumps_json(study, indent=1))
            return 0
        for key, v in study.items():
            print(f"{key:>20}: {v:.4g}")
        return 0
    rows = [measure(n, u, int(args.n_tau), int(args.steps), int(args.seed), args.layout,
                    args.priority) for n in args.grids for u in args.uas]
    if args.json:
        print(dumps_json(rows, indent=1))
        return 0
    print(" | ".join(("grid", "N", "fleet ms", "single ms", "N x single ms", "ratio",
                      "fleet cpu ms", "N x single cpu ms", "ratio cpu", "plans")))
    for r in rows:
        print(" | ".join((
            f"{r['grid']}x{r['grid']}x{r['n_tau']}", str(r["uas"]), f"{r['fleet_ms']:.3f}",
            f"{r['single_ms']:.3f}", f"{r['n_single_ms']:.3f}", f"{r['ratio']:.2f}",
            f"{r['fleet_cpu_ms']:.3f}", f"{r['n_single_cpu_ms']:.3f}", f"{r['ratio_cpu']:.2f}",
            ",".join(f"{k}:{v}" for k, v in sorted(r["statuses"].items())),
        )))
    print("medians over the steps; ratio = fleet per-step time / sum of the N single-UAS "
          "replans at the same step (target <= 1.5)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    p = argparse.ArgumentParser(prog="bench_fleet")
    add_arguments(p)
    raise SystemExit(main(p.parse_args()))
