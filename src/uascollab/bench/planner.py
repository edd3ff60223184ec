"""Benchmark of the MDP planner's replan (``uascollab bench planner``).

For each size ``n_x × n_y × n_τ`` and dtype, on random obstacles (10 %) and a synthetic
moving heat map, with the full state set (Eq. 18):

* median cost build, solve and whole replan (:meth:`MDPPlanner.plan`), milliseconds;
* the memory floor: the bytes one solve must move, once each, divided by the bandwidth of
  a large array copy measured in the same run. With the fused numba kernel (the default)
  the solve builds the cost itself: it reads the heat map over the box
  (``n_tau · |box| · heat.itemsize``), writes the values (``n_tau · |box| · itemsize``) and
  reads the per-cell tables once (``base``, ``weight``: ``itemsize`` each, flags: 2 bytes
  per box cell). With the numpy backend the solve reads the cost array and writes the
  values (the cost build is timed separately);
* baselines measured in the same run: the numpy backend (when numba is the default),
  the plain iterative value iteration, pymdptoolbox's ``ValueIteration`` on the same MDP
  and the time-dependent A*, each where ``|S| <= --baseline-max-states`` (else null).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from uascollab.jsontext import dumps_json
from uascollab.planning import MDPPlanner, PlannerParams, td_astar, value_iteration
from uascollab.planning._kernels import HAVE_NUMBA, default_threads
from uascollab.planning.solve import backward_induction
from uascollab.workplace.grid import ACTION_DELTAS, Grid

DEFAULT_SIZES = ("50x50x50", "200x200x100", "500x500x50")
GAMMA = 0.95


def _size(text: str) -> tuple[int, int, int]:
    try:
        nx, ny, nt = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 50x50x50, got {text!r}") from None
    if min(nx, ny) < 2 or nt < 2:
        raise argparse.ArgumentTypeError(f"size needs n_x, n_y, n_tau >= 2, got {text!r}")
    return nx, ny, nt


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench planner``."""
    from uascollab.commands.argtypes import non_negative_int, positive_int

    parser.add_argument("--json", action="store_true", help="print a JSON list")
    parser.add_argument("--sizes", nargs="+", type=_size, default=None,
                        metavar="NXxNYxNTAU", help=f"default: {' '.join(DEFAULT_SIZES)}")
    parser.add_argument("--repeats", type=positive_int, default=15,
                        help="replans per size (median)")
    parser.add_argument("--dtypes", nargs="+", choices=("float32", "float64"),
                        default=["float32", "float64"])
    parser.add_argument("--baseline-max-states", type=non_negative_int, default=200_000,
                        help="run value iteration / pymdptoolbox / TD-A* up to this |S|")
    parser.add_argument("--seed", type=non_negative_int, default=0)


def instance(nx: int, ny: int, n_tau: int, seed: int = 0) -> tuple[Grid, np.ndarray]:
    """Random obstacles (10 %, corners free) and a heat map of three moving Gaussians.

    Returns
    -------
    grid : Grid
    heat : ndarray, shape (n_tau, nx, ny), float64
    """
    rng = np.random.default_rng(seed)
    obs = rng.random((nx, ny)) < 0.10
    obs[0, :] = False  # a free border row keeps the corners connected
    obs[:, -1] = False
    t = np.arange(n_tau, dtype=np.float64)[:, None, None]
    x = np.arange(nx, dtype=np.float64)[None, :, None]
    y = np.arange(ny, dtype=np.float64)[None, None, :]
    heat = np.zeros((n_tau, nx, ny))
    for _ in range(3):
        x0, y0 = rng.uniform(0, nx), rng.uniform(0, ny)
        vx, vy = rng.uniform(-0.5, 0.5, size=2)
        heat += np.exp(-((x - x0 - vx * t) ** 2 + (y - y0 - vy * t) ** 2) / 8.0)
    return Grid(nx, ny, obstacles=obs), heat


def bandwidth_gbs(n_bytes: int = 1 << 27, repeats: int = 5) -> float:
    """Memory bandwidth from a large array copy: (read + write) bytes / median time, GB/s."""
    a = np.ones(n_bytes // 8)
    b = np.empty_like(a)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(b, a)
        times.append(time.perf_counter() - t0)
    return 2.0 * a.nbytes / float(np.median(times)) / 1e9


def _pymdptoolbox_ms(planner: MDPPlanner) -> float | None:
    try:
        import mdptoolbox.mdp as mdp
        import scipy.sparse as sp
    except ImportError:  # pragma: no cover - optional
        return None
    cost, allowed = planner.cost, planner.allowed
    n_tau = cost.shape[0]
    states = np.flatnonzero(np.broadcast_to(allowed[8], cost.shape))
    index = -np.ones(cost.size, dtype=np.int64)
    index[states] = np.arange(states.size)
    t, x, y = np.unravel_index(states, cost.shape)
    last = t == n_tau - 1
    mats = []
    for a in range(9):
        ok = allowed[a, x, y] & ~last
        tx = np.where(ok, x + ACTION_DELTAS[a, 0], x)
        ty = np.where(ok, y + ACTION_DELTAS[a, 1], y)
        tgt = index[np.ravel_multi_index((np.minimum(t + 1, n_tau - 1), tx, ty), cost.shape)]
        n = states.size
        mats.append(sp.csr_matrix((np.ones(n), (np.arange(n), tgt)), shape=(n, n)))
    reward = -cost.ravel()[states].astype(np.float64)
    # pymdptoolbox's input check broadcasts a sparse row sum to a dense (|S|, |S|) array;
    # the matrices are stochastic by construction (one 1 per row; tests/planning run the
    # real check on a small instance), so the check is bypassed for the timing only.
    import mdptoolbox.util as mdp_util

    class _VI(mdp.ValueIteration):
        def _boundIter(self, epsilon: float) -> None:
            # the a-priori iteration bound loops over the states in Python (minutes at
            # 10^5 states); the span stopping rule of run() is unchanged
            return None

    saved = mdp_util.check
    mdp_util.check = lambda *a, **k: None
    try:
        vi = _VI(mats, reward, GAMMA, epsilon=1e-6, max_iter=100_000)
    finally:
        mdp_util.check = saved
    t0 = time.perf_counter()
    vi.run()
    return (time.perf_counter() - t0) * 1e3


def measure(nx: int, ny: int, n_tau: int, dtype: str, repeats: int, max_states: int,
            bw_gbs: float, seed: int = 0) -> dict[str, Any]:
    """All figures for one size and dtype (see the module docstring)."""
    grid, heat = instance(nx, ny, n_tau, seed)
    start, goal = (0, 0), (nx - 1, ny - 1)
    params = PlannerParams(n_tau=n_tau, gamma=GAMMA, region="full", dtype=dtype)  # type: ignore[arg-type]
    planner = MDPPlanner(grid, start, goal, params)
    planner.plan(0, start, heat)  # warm-up (numba compilation, page faults)
    cost_ms, solve_ms, replan_ms = [], [], []
    for k in range(repeats):
        t0 = time.perf_counter()
        step = planner.plan(k, start, heat)
        replan_ms.append((time.perf_counter() - t0) * 1e3)
        cost_ms.append(step.cost_ms)
        solve_ms.append(step.solve_ms)
    states = planner.region.n_cells * n_tau
    touched = solve_bytes(planner, heat)
    row: dict[str, Any] = {
        "n_x": nx, "n_y": ny, "n_tau": n_tau, "dtype": dtype, "states": states,
        "cost_ms": float(np.median(cost_ms)), "solve_ms": float(np.median(solve_ms)),
        "replan_ms": float(np.median(replan_ms)),
        "floor_ms": touched / (bw_gbs * 1e9) * 1e3,
        "numpy_solve_ms": None, "iterative_vi_ms": None, "pymdptoolbox_ms": None,
        "tdastar_ms": None, "backend": "numba" if HAVE_NUMBA else "numpy",
        "fused": bool(planner._fuse), "threads": _threads(nx * ny),
    }
    cost = planner.cost  # materialised here, outside every timed region
    ours = planner.values.copy()  # the timed solve's values, checked against the others
    finite = np.isfinite(ours)
    rel = 1e-4 if dtype == "float32" else 1e-9
    scale = float(np.max(np.abs(ours[finite]))) if finite.any() else 1.0

    def agrees(other: np.ndarray, tol: float) -> bool:
        same_set = bool(np.array_equal(np.isfinite(other), finite))
        return same_set and bool(np.max(np.abs(other[finite] - ours[finite]),
                                        initial=0.0) <= tol + rel * scale)

    row["agrees"] = {}
    if HAVE_NUMBA:
        times = []
        for _ in range(max(3, repeats // 3)):
            t0 = time.perf_counter()
            backward_induction(cost, planner.allowed, GAMMA, out=planner.values,
                               backend="numpy")
            times.append((time.perf_counter() - t0) * 1e3)
        row["numpy_solve_ms"] = float(np.median(times))
        row["agrees"]["numpy"] = agrees(planner.values, 0.0)
    if states <= max_states:
        t0 = time.perf_counter()
        v_vi, _ = value_iteration(planner.cost, planner.allowed, GAMMA, tol=1e-6)
        row["iterative_vi_ms"] = (time.perf_counter() - t0) * 1e3
        row["agrees"]["value_iteration"] = agrees(v_vi, 1e-6)  # its stopping tolerance
        row["pymdptoolbox_ms"] = _pymdptoolbox_ms(planner)
        t0 = time.perf_counter()
        td_astar(planner.cost, planner.allowed, GAMMA, start, goal)
        row["tdastar_ms"] = (time.perf_counter() - t0) * 1e3
    return row


def solve_bytes(planner: MDPPlanner, heat: np.ndarray) -> int:
    """Bytes one solve must read and write once (see the module docstring)."""
    n_tau = planner.params.n_tau
    box = int(np.prod(planner.region.shape))
    item = np.dtype(planner.params.dtype).itemsize
    values = n_tau * box * item
    if planner._fuse:
        return n_tau * box * heat.itemsize + values + box * (2 * item + 2)
    return 2 * values


def _threads(cells: int) -> int:
    return default_threads(cells)


def _fmt(v: float | None, spec: str = ".2f") -> str:
    return "null" if v is None else format(v, spec)


def main(args: argparse.Namespace) -> int:
    """Run the benchmark; prints a table (or JSON with ``--json``); returns 0, or 1 when
    a baseline's values disagree with the timed solve's."""
    from uascollab.resources import check_memory, planner_bytes

    sizes = args.sizes or [_size(s) for s in DEFAULT_SIZES]
    for nx, ny, nt in sizes:  # refuse before allocating anything (resources limit)
        cells = float(nx) * float(ny) * float(nt)
        check_memory(4 * 8 * cells + planner_bytes(nt, nx * ny, 8),
                     f"bench planner size {nx}x{ny}x{nt} (heat map, its temporaries and "
                     f"the planner's arrays)")  # fmt: skip
    bw = bandwidth_gbs()
    rows = [
        measure(nx, ny, nt, dt, int(args.repeats), int(args.baseline_max_states), bw, args.seed)
        for nx, ny, nt in sizes
        for dt in args.dtypes
    ]
    disagree = [f"{r['n_x']}x{r['n_y']}x{r['n_tau']} {r['dtype']}: {name}"
                for r in rows for name, ok in r["agrees"].items() if not ok]
    if args.json:
        print(dumps_json(rows, indent=1))
        return 1 if disagree else 0
    print(f"memory bandwidth (array copy): {bw:.1f} GB/s; solver backend: {rows[0]['backend']}"
          f" (fused cost: {rows[0]['fused']}; threads per size: "
          f"{', '.join(str(r['threads']) for r in rows[::len(args.dtypes)])})")
    head = ("size", "dtype", "|S|", "cost", "solve", "replan", "floor", "solve/floor",
            "Mstates/s", "ns/state", "x numpy", "x VI", "x mdptoolbox", "x TD-A*")
    print(" | ".join(head))
    for r in rows:
        def ratio(key: str, row: dict[str, Any] = r) -> str:
            v = row[key]
            return "null" if v is None else f"{v / row['solve_ms']:.1f}"
        print(" | ".join((
            f"{r['n_x']}x{r['n_y']}x{r['n_tau']}", r["dtype"], str(r["states"]),
            _fmt(r["cost_ms"], ".3f"), _fmt(r["solve_ms"], ".3f"), _fmt(r["replan_ms"], ".3f"),
            _fmt(r["floor_ms"], ".3f"), f"{r['solve_ms'] / r['floor_ms']:.2f}",
            f"{r['states'] / r['solve_ms'] / 1e3:.1f}", f"{r['solve_ms'] * 1e6 / r['states']:.2f}",
            ratio("numpy_solve_ms"), ratio("iterative_vi_ms"), ratio("pymdptoolbox_ms"),
            ratio("tdastar_ms"),
        )))
    print("times in ms (medians); 'x B' = B's time / MDP solve time (speed-up over B)")
    checked = sorted({name for r in rows for name in r["agrees"]})
    if disagree:
        print("VALUES DISAGREE with the timed solve: " + "; ".join(disagree))
        return 1
    print(f"values checked equal to the timed solve: {', '.join(checked) or 'none'} "
          "(numpy exactly up to float rounding; value iteration within its 1e-6 tolerance)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    p = argparse.ArgumentParser(prog="bench_planner")
    add_arguments(p)
    raise SystemExit(main(p.parse_args()))
