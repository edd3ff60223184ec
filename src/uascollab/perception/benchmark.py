"""Benchmark of the perception hot paths, each against a baseline measured in the same run.

* ``update``: :meth:`HumanPerception.update` (array operations over all humans) against
  the direct approach, a Python loop over humans calling
  :meth:`PaperIntention.goal_probabilities` on each history.
* ``heatmap``: :meth:`HumanPerception.heatmap` against a loop over humans, candidates,
  horizon layers and MNS offsets (Eq. 22 transcribed).
* ``paths``: a cached desired path against running A* again.

Meant to be wrapped as ``uascollab.bench.perception`` (``add_arguments``, ``main``).
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from collections.abc import Callable

import numpy as np

from uascollab.errors import PerceptionError
from uascollab.perception.intention import PaperIntention
from uascollab.perception.online import HumanPerception, PerceptionParams
from uascollab.perception.paths import PathCache
from uascollab.workplace import Grid, astar


def _median_time(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _scene(n_h: int, rng: np.random.Generator) -> tuple[Grid, HumanPerception, list]:
    grid = Grid(50, 50)
    perc = HumanPerception(grid, PerceptionParams(d=2, n_p=50, N_p=10))
    legs = []
    for h in range(n_h):
        origin = rng.integers(5, 45, size=2)
        cands = rng.integers(5, 45, size=(3, 2))
        perc.set_leg(h, 0, origin, cands)
        legs.append((origin, cands))
    return grid, perc, legs


def _heat_loop(perc: HumanPerception, grid: Grid, legs: list, k: int, n_tau: int) -> np.ndarray:
    d = perc.params.d
    heat = np.zeros((n_tau, grid.n_x, grid.n_y))
    alpha = perc.alpha()
    for h, (origin, cands) in enumerate(legs):
        pr = perc.probabilities(h)
        for c, goal in enumerate(cands):
            path = perc.cache.get(grid, origin, goal)
            for tau in range(1, n_tau + 1):
                cen = path.position(k + tau)
                cls = int(path.speed_class(k + tau))
                for i in range(-d, d + 1):
                    for j in range(-d, d + 1):
                        x, y = int(cen[0]) + i, int(cen[1]) + j
                        if 0 <= x < grid.n_x and 0 <= y < grid.n_y:
                            heat[tau - 1, x, y] += pr[c] * alpha[h, cls, i + d, j + d]
    return heat


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench perception``."""
    from uascollab.commands.argtypes import bounded_int

    parser.add_argument("--humans", type=bounded_int(1, 10_000), default=20,
                        help="number of humans, 1..10000 (20)")
    parser.add_argument("--steps", type=bounded_int(1, 100_000), default=30,
                        help="steps walked first (30)")
    parser.add_argument("--repeat", type=bounded_int(1, 10_000), default=15,
                        help="repetitions (15)")
    parser.add_argument("--n-tau", type=bounded_int(1, 10_000), default=10,
                        help="horizon layers (10)")


def main(args: argparse.Namespace) -> int:
    """Run the benchmark and print medians and ratios; returns 0."""
    from uascollab.resources import check_memory

    # the walked positions (steps, humans, 2) in float64, a noisy copy and the clip's
    check_memory(3.0 * args.steps * args.humans * 2 * 8,
                 f"the walk of --humans {args.humans} over --steps {args.steps}")
    rng = np.random.default_rng(0)
    grid, perc, legs = _scene(args.humans, rng)
    paths = [[astar(grid, tuple(o), tuple(g)) for g in c] for o, c in legs]
    walk = [p[0][np.minimum(np.arange(args.steps), len(p[0]) - 1)] for p in paths]
    pos = np.stack(walk, 1).astype(np.float64)  # (steps, n_h, 2): each walks to goal 0
    pos = np.clip(pos + rng.normal(0, 0.5, pos.shape), 0, 49)
    for k in range(args.steps - 1):
        perc.update(k, pos[k])
    k_last = args.steps - 1
    ref = PaperIntention(grid, window=perc.params.N_p, cache=perc.cache)

    def loop_update() -> None:
        for h, (o, c) in enumerate(legs):
            ref.goal_probabilities(pos[: k_last + 1, h], o, c)

    # Each timed update is step k_last's first, on its own copy of the state after
    # k_last - 1 steps (the same object updated again at one step added a duplicate
    # observation each time; the copies are made before the timing).
    fresh = iter([copy.deepcopy(perc) for _ in range(args.repeat)])

    def vec_update() -> None:
        next(fresh).update(k_last, pos[k_last])

    rows = []
    t_base = _median_time(loop_update, args.repeat)
    t_new = _median_time(vec_update, args.repeat)
    perc.update(k_last, pos[k_last])  # the state the heat map rows below use
    rows.append(("update (all humans, 1 step)", t_base, t_new))
    if not np.allclose(_heat_loop(perc, grid, legs, k_last, args.n_tau),
                       perc.heatmap(k_last, args.n_tau), atol=1e-12):
        raise PerceptionError("vectorised heat map disagrees with the loop baseline")
    t_base = _median_time(lambda: _heat_loop(perc, grid, legs, k_last, args.n_tau), args.repeat)
    t_new = _median_time(lambda: perc.heatmap(k_last, args.n_tau), args.repeat)
    rows.append((f"heatmap (n_tau={args.n_tau})", t_base, t_new))
    cache = PathCache()
    o, c = legs[0]
    cache.get(grid, o, c[0])
    t_base = _median_time(lambda: astar(grid, tuple(o), tuple(c[0])), args.repeat)
    t_new = _median_time(lambda: cache.get(grid, o, c[0]), args.repeat)
    rows.append(("desired path (A* vs cache)", t_base, t_new))
    out = sys.stdout
    out.write(f"perception benchmark: 50x50 grid, {args.humans} humans x 3 candidates, "
              f"N_p={perc.params.N_p}, n_p={perc.params.n_p}, d={perc.params.d}, "
              f"median of {args.repeat}\n")
    out.write(f"{'case':32s} {'baseline ms':>12s} {'ours ms':>10s} {'speed-up':>9s}\n")
    for name, base, new in rows:
        out.write(f"{name:32s} {base * 1e3:12.3f} {new * 1e3:10.3f} {base / new:9.1f}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    p = argparse.ArgumentParser(description=__doc__)
    add_arguments(p)
    raise SystemExit(main(p.parse_args()))
