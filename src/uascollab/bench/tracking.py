"""Benchmark ``uascollab bench tracking``: tracking error table and real-time factors.

**Error table** (one row per case): the same RotorPy flight — RotorPy's ``Multirotor``,
aerodynamics on, wind from :mod:`uascollab.vehicle.aero`, 100 Hz, one control tick per
step — flown by three controllers: ``paper`` (Eqs. 38-43), ``robust``
(:mod:`uascollab.control.robust`) and RotorPy's stock ``SE3Control`` (the external
reference). Cases: ``--vehicle`` (crazyflie, hummingbird, rotorpy:NAME or a parameter file),
``--wind`` (none, constant, sinusoid, ladder; dryden: seed 0, mean (1, 1, 0) m/s,
sigma 1 (gust std ≈ 0.03 m/s) or dryden-strong: sigma 30 (≈ 1 m/s)),
``--trajectory``
(``paper``: the A* path of the paper scenario with ``--dt`` seconds per segment;
``circle``: RotorPy's ``ThreeDCircularTraj()`` with its defaults, two laps, 10 s;
``rotorpy-minsnap``: RotorPy's ``MinSnap`` through the paper's waypoints, flown until
3 s after it ends). Max and RMS of ``‖r - r_d‖`` over the flight; a run that stops
early (``singular``/``diverged``) is marked.

**Speed** (real-time factor = simulated s per wall s, medians): the built-in closed loop
(the 14-state model with drag, RK4) flown by ``paper`` and by ``robust`` interleaved,
and — the baseline, in the same run — RotorPy's ``SE3Control`` in RotorPy's own
``Environment`` on the same flight (Crazyflie, ``cmd_ctbm``, aero on). Printed: the
ratio built-in / RotorPy (target ≥ 100) and the robust controller's cost relative to
``paper`` (target < 1.10). Also the old figure: ``track`` (the paper's model, no drag)
with RK4 vs DOP853.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import dataclass
from statistics import median
from typing import Any

import numpy as np
from pydantic import ValidationError

from uascollab.control.config import ControllerConfig
from uascollab.control.flight import (
    Reference,
    RotorPyReference,
    fly_builtin,
    fly_reference,
    make_law,
)
from uascollab.control.rotorpy_adapter import fly_rotorpy, require_rotorpy
from uascollab.control.tracking import TrackingResult, track, with_flight_status
from uascollab.errors import ControlError, short_text
from uascollab.jsontext import dumps_json
from uascollab.trajectory.minsnap import MinSnapTrajectory
from uascollab.vehicle.aero import wind_function
from uascollab.vehicle.config import VehicleConfig
from uascollab.vehicle.params import VehicleParams
from uascollab.workplace import Grid, astar

#: 0-based start and goal cells (the paper's (6, 15) and (21, 6)).
START_CELL = (5, 14)
GOAL_CELL = (20, 5)
TRAJECTORIES = ("paper", "circle", "rotorpy-minsnap")
#: Wind cases: the wind models at their defaults, except Dryden's mean wind, set to the
#: constant case's (1, 1, 0) m/s (RotorPy's default mean is zero). RotorPy's Dryden
#: filter is fed unscaled noise, so ``sigma`` is not the gust's standard deviation: at
#: 10 ms it is about 0.033 sigma; ``dryden-strong`` (sigma 30) gives gusts of about 1 m/s.
WIND_CASES: dict[str, dict[str, Any]] = {
    "none": {}, "constant": {}, "sinusoid": {}, "ladder": {},
    "dryden": {"mean": [1.0, 1.0, 0.0]},
    "dryden-strong": {"mean": [1.0, 1.0, 0.0], "sigma": [30.0, 30.0, 30.0]},
}
WINDS = tuple(WIND_CASES)
BENCH_CONTROLLERS = ("paper", "robust", "se3")
#: Circle flight duration (two laps of RotorPy's default 0.2-Hz circle), s.
CIRCLE_SECONDS = 10.0
#: Time flown after RotorPy's MinSnap ends, s.
MINSNAP_TAIL_S = 3.0


def _paper_path() -> tuple[Grid, list[tuple[int, int]]]:
    grid = Grid(n_x=50, n_y=50, cell_size=1.0)
    return grid, [tuple(c) for c in astar(grid, START_CELL, GOAL_CELL)]


def paper_segments() -> int:
    """Segments of the benchmark's paper path (15: the A* path from (6, 15) to (21, 6))."""
    return len(_paper_path()[1]) - 1


def benchmark_trajectory(dt: float = 5.0, segments: int | None = None) -> MinSnapTrajectory:
    """The benchmark's trajectory: A* waypoints in metres, Δt per segment, z0 = 1 m.

    Raises
    ------
    ControlError
        If ``segments`` is not between 1 and the path's :func:`paper_segments` (``100``
        was silently the whole 15-segment path).
    """
    grid, path = _paper_path()
    if segments is not None:
        if not 1 <= segments <= len(path) - 1:
            raise ControlError(f"--segments {segments}: the paper path has {len(path) - 1} "
                               f"segments; give 1 to {len(path) - 1}")
        path = path[: segments + 1]
    return MinSnapTrajectory(grid.to_metres(path), dt=dt, z0=1.0)


def make_reference(
    trajectory: str, dt: float = 5.0, segments: int | None = None
) -> Reference:
    """The reference of one table case (see the module docstring)."""
    if trajectory == "paper":
        return benchmark_trajectory(dt, segments)
    if trajectory == "circle":
        circ = require_rotorpy("trajectories.circular_traj")
        return RotorPyReference(circ.ThreeDCircularTraj(), t_end=CIRCLE_SECONDS)
    if trajectory == "rotorpy-minsnap":
        ms_mod = require_rotorpy("trajectories.minsnap")
        wp = benchmark_trajectory(dt, segments).waypoints
        ms = ms_mod.MinSnap(wp, verbose=False)
        return RotorPyReference(ms, t_end=float(ms.t_keyframes[-1]) + MINSNAP_TAIL_S)
    raise ControlError(f"--trajectory must be one of {', '.join(TRAJECTORIES)}, got {trajectory!r}")


def vehicle_config(vehicle: str, wind: str, model: str = "rotorpy") -> VehicleConfig:
    """RotorPy (or built-in) vehicle with aero on and the named wind (:data:`WIND_CASES`)."""
    if wind not in WINDS:
        raise ControlError(f"--wind must be one of {', '.join(WINDS)}, got {wind!r}")
    try:
        return VehicleConfig.model_validate(
            {"model": model, "params": vehicle, "aero": True,
             "wind": {"model": wind.split("-")[0], **WIND_CASES[wind]}}
        )
    except ValidationError as exc:  # one line per problem, no input echoed
        problems = "; ".join(
            f"{'.'.join(str(x) for x in e['loc']) or 'vehicle'}: {e['msg']}"
            for e in exc.errors(include_url=False)
        )
        raise ControlError(f"--vehicle {_short(vehicle)!r}: {problems}") from None
    except ValueError as exc:
        raise ControlError(f"--vehicle {_short(vehicle)!r}: {exc}") from None


def _short(text: str, limit: int = 80) -> str:
    return short_text(text, limit)


@dataclass(frozen=True)
class Case:
    """One row of the table."""

    vehicle: str
    wind: str
    trajectory: str
    dt: float | None  # None: the trajectory sets its own timing


def table_cases(
    vehicles: list[str], winds: list[str], dts: list[float], trajectories: list[str]
) -> list[Case]:
    """All combinations; ``dt`` varies only the ``paper`` trajectory."""
    out: list[Case] = []
    for v in vehicles:
        for traj in trajectories:
            for w in winds:
                for dt in dts if traj == "paper" else [None]:
                    out.append(Case(v, w, traj, dt))
    return out


def run_case(
    case: Case, control_rate_hz: float = 100.0, segments: int | None = None,
    controllers: tuple[str, ...] = BENCH_CONTROLLERS,
) -> dict[str, Any]:
    """Fly one case with each controller (registered names) on RotorPy; a dict per one."""
    ref = make_reference(case.trajectory, case.dt if case.dt is not None else 5.0, segments)
    veh = vehicle_config(case.vehicle, case.wind)
    row: dict[str, Any] = {
        "vehicle": case.vehicle, "wind": case.wind, "trajectory": case.trajectory,
        "dt": case.dt, "sim_seconds": ref.t_end - ref.t0,
    }  # fmt: skip
    row["controllers"] = list(controllers)
    for name in controllers:
        ctrl = ControllerConfig(name=name)
        t0 = time.perf_counter()
        try:
            res = fly_reference(ref, veh, ctrl, control_rate_hz, divergence_m=10.0)
        except ControlError as exc:  # this vehicle is outside this controller's reach:
            # one row entry, not the whole table (robust refuses a thrust-to-weight
            # below 1 / thrust_margin)
            row[name] = {"max_m": None, "rms_m": None, "status": "refused",
                         "t_end": 0.0, "wall_s": time.perf_counter() - t0,
                         "message": str(exc)}
            continue
        row[name] = _summary(res, time.perf_counter() - t0, floor=case.trajectory == "paper")
    return row


#: The benchmark grid's cell, metres: a flight more than one cell off its reference, or
#: below the floor, is a failure, as in the closed loop
#: (:func:`uascollab.sim.outcome.flight_status`).
BENCH_CELL_M = 1.0


def _summary(res: TrackingResult, wall: float, *, floor: bool = True) -> dict[str, Any]:
    # The floor z = 0 exists in the paper's frame (its path flies at z0 = 1 m); RotorPy's
    # circle and minimum-snap references live in RotorPy's frame, which has none (the
    # circle is centred on z = 0).
    res = with_flight_status(res, BENCH_CELL_M, floor=floor)
    t_end = float(res.t[-1]) if len(res.t) else 0.0
    return {
        "max_m": res.max_error_m, "rms_m": res.rms_error_m, "status": res.status,
        "t_end": t_end, "wall_s": wall, "message": res.message,
        # when the status took effect: the first sample off track or below the floor
        "t_status": res.status_time_s if res.status_time_s is not None else t_end,
    }  # fmt: skip


def holds(row: dict[str, Any]) -> bool:
    """The target: robust completes wherever SE3 does, with max error <= SE3's."""
    se3, rob = row["se3"], row["robust"]
    if se3["status"] != "ok":
        return True
    return bool(rob["status"] == "ok" and rob["max_m"] <= se3["max_m"])


def run_speed(
    control_rate_hz: float = 100.0,
    dt: float = 5.0,
    segments: int | None = None,
    repeats: int = 5,
    rotorpy_repeats: int = 1,
    vehicle: str = "crazyflie",
) -> dict[str, Any]:
    """Real-time factors (module docstring); returns the JSON object's speed keys.

    Returns
    -------
    dict
        ``sim_seconds``, ``ours_wall_s``/``ours_rtf`` (built-in loop, ``robust``, drag on),
        ``paper_wall_s``/``paper_rtf`` (same loop, ``paper``), ``robust_cost_ratio``
        (median of robust / paper wall per pair), ``rotorpy_wall_s``/``rotorpy_rtf`` (SE3 in
        RotorPy's ``Environment``), ``ratio`` (ours / RotorPy RTF, median over rounds) and
        ``ratios`` (per round), ``load_average`` (1-min, before and after),
        ``control_rate_hz``, and the
        old figure ``track_wall_s``, ``adaptive_wall_s``, ``adaptive_rtf``,
        ``rk4_vs_adaptive_max_m``, ``ours_max_error_m``, ``rotorpy_max_error_m``,
        ``repeats``, ``rotorpy_repeats`` (walls are medians, seconds).
    """
    if repeats < 1 or rotorpy_repeats < 1:
        raise ControlError(f"repeats must be >= 1, got {repeats} and {rotorpy_repeats}")
    traj = benchmark_trajectory(dt, segments)
    sim_seconds = traj.duration
    veh = vehicle_config(vehicle, "none", model="builtin")
    phys = veh.resolved_params()
    wind = wind_function(veh.wind)
    laws = {
        n: make_law(ControllerConfig(name=n), phys, control_rate_hz) for n in ("paper", "robust")
    }
    se3 = require_rotorpy("controllers.quadrotor_control")
    qp = phys.quad_params()
    results: dict[str, TrackingResult] = {}

    def fly_builtin_pair() -> tuple[float, float]:
        out = []
        for name, law in laws.items():
            t0 = time.perf_counter()
            results[name] = fly_builtin(traj, phys, law, control_rate_hz, aero=True, wind=wind)
            out.append(time.perf_counter() - t0)
        return out[0], out[1]

    fly_builtin_pair()  # warm-up: numba's cached machine code is loaded on first call
    load_before = os.getloadavg()[0]
    walls: dict[str, list[float]] = {"paper": [], "robust": []}
    rp_walls: list[float] = []
    ratios: list[float] = []
    rp_result: dict[str, Any] = {}
    # Rounds: each round flies RotorPy once between two batches of ``repeats`` built-in
    # pairs (paper, robust), so that a change of load hits both sides of the round's
    # ratio alike; the figures are medians (the ratio: over rounds, built-in per round:
    # the median of its two batches).
    for _ in range(rotorpy_repeats):
        before = [fly_builtin_pair() for _ in range(repeats)]
        controller = se3.SE3Control(qp)
        t0 = time.perf_counter()
        rp_result = fly_rotorpy(traj, controller, control_rate_hz, aero=True, quad_params=qp)
        rp_walls.append(time.perf_counter() - t0)
        pairs = before + [fly_builtin_pair() for _ in range(repeats)]
        for p_wall, r_wall in pairs:
            walls["paper"].append(p_wall)
            walls["robust"].append(r_wall)
        ratios.append(rp_walls[-1] / median(w for _, w in pairs))
    load_after = os.getloadavg()[0]
    track_walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res_track = track(traj, params=VehicleParams.crazyflie(), control_rate_hz=control_rate_hz)
        track_walls.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    res_adaptive = track(
        traj, params=VehicleParams.crazyflie(), control_rate_hz=control_rate_hz,
        integrator="adaptive",
    )  # fmt: skip
    adaptive_wall = time.perf_counter() - t0
    n = min(len(res_track.x), len(res_adaptive.x))
    rk4_vs_adaptive = float(np.max(np.abs(res_track.r[:n] - res_adaptive.r[:n])))
    cost = [r_w / p_w for p_w, r_w in zip(walls["paper"], walls["robust"], strict=True)]
    ours_wall, paper_wall = median(walls["robust"]), median(walls["paper"])
    rp_wall = median(rp_walls)
    return {
        "sim_seconds": sim_seconds,
        "ours_wall_s": ours_wall,
        "ours_rtf": sim_seconds / ours_wall,
        "paper_wall_s": paper_wall,
        "paper_rtf": sim_seconds / paper_wall,
        "robust_cost_ratio": median(cost),
        "rotorpy_wall_s": rp_wall,
        "rotorpy_rtf": sim_seconds / rp_wall,
        "ratio": median(ratios),
        "ratios": ratios,
        "load_average": [load_before, load_after],
        "control_rate_hz": float(control_rate_hz),
        "track_wall_s": median(track_walls),
        "adaptive_wall_s": adaptive_wall,
        "adaptive_rtf": sim_seconds / adaptive_wall,
        "rk4_vs_adaptive_max_m": rk4_vs_adaptive,
        "ours_max_error_m": results["robust"].max_error_m,
        "rotorpy_max_error_m": float(rp_result["max_error_m"]),
        "repeats": len(walls["robust"]),
        "rotorpy_repeats": rotorpy_repeats,
        # Each timed flight's status (flight_status of the closed loop): a speed figure
        # of a flight that did not fly is no figure (0.01 Hz "tracked" with error 0).
        "flight_status": {
            "robust": _summary(results["robust"], 0.0)["status"],
            "paper": _summary(results["paper"], 0.0)["status"],
            "track": _summary(res_track, 0.0)["status"],
            "track_adaptive": _summary(res_adaptive, 0.0)["status"],
            "rotorpy": _rotorpy_status(rp_result),
        },
    }


def _rotorpy_status(result: dict[str, Any]) -> str:
    """RotorPy's SE3 flight as ``ok`` or ``off_track`` (more than a cell off its path)."""
    err = float(result.get("max_error_m", math.inf))
    return "ok" if math.isfinite(err) and err <= BENCH_CELL_M else "off_track"


#: Kept for callers of the old name.
run_benchmark = run_speed


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench tracking``."""
    from uascollab.commands.argtypes import positive_float, positive_int

    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--control-rate-hz", type=positive_float, default=100.0,
                        help="default 100")
    parser.add_argument("--vehicle", nargs="+", default=["crazyflie"],
                        help="crazyflie, hummingbird, rotorpy:NAME or a parameter FILE (several)")
    parser.add_argument("--wind", nargs="+", default=["none"], choices=WINDS,
                        help="wind cases (several allowed; default none)")
    parser.add_argument("--dt", nargs="+", type=positive_float, default=[5.0],
                        help="seconds per segment of the paper path (several allowed; 5)")
    parser.add_argument("--trajectory", nargs="+", default=["paper"], choices=TRAJECTORIES,
                        help="reference trajectories (several allowed; default paper)")
    parser.add_argument("--all", action="store_true",
                        help="the full table: both presets, all winds, dt 5 2 1, all trajectories")
    parser.add_argument("--segments", type=positive_int, default=None,
                        help="fly only the first N segments of the paper path")
    parser.add_argument("--repeats", type=positive_int, default=5, help="runs of the built-in loop")
    parser.add_argument("--rotorpy-repeats", type=positive_int, default=1,
                        help="runs of RotorPy for the speed figure (median; slow)")
    parser.add_argument("--no-speed", action="store_true", help="skip the speed figure")
    parser.add_argument("--no-table", action="store_true", help="skip the error table")
    from uascollab.control.registry import controller_names

    parser.add_argument("--controller", nargs="+", default=list(BENCH_CONTROLLERS),
                        choices=controller_names(), metavar="NAME",
                        help="registered controllers flown in the table (default "
                             f"{' '.join(BENCH_CONTROLLERS)}; choices: "
                             f"{', '.join(controller_names())})")


def _cell(r: dict[str, Any]) -> str:
    if r["status"] == "refused":
        return f"refused ({short_text(str(r['message']), 60)})"
    s = f"{r['max_m']:.4f} / {r['rms_m']:.4f}"
    if r["status"] != "ok":  # off_track / ground_contact: from when; else: stopped at
        s += f" ({r['status']} at {r.get('t_status', r['t_end']):.2f} s)"
    return s


def _print_speed(out: dict[str, Any], vehicle: str) -> None:
    print(f"tracking benchmark: {out['sim_seconds']:.1f} s flight at "
          f"{out['control_rate_hz']:g} Hz ({vehicle})")
    print(f"  built-in + robust (drag, RK4): median wall {out['ours_wall_s']:.4f} s over "
          f"{out['repeats']}  RTF {out['ours_rtf']:.1f}  "
          f"max err {out['ours_max_error_m']:.2e} m")
    print(f"  built-in + paper  (drag, RK4): median wall {out['paper_wall_s']:.4f} s  "
          f"RTF {out['paper_rtf']:.1f}")
    print(f"  robust / paper cost: {out['robust_cost_ratio']:.3f} (median of per-run ratios; "
          f"target < 1.10)")
    print(f"  RotorPy (SE3 + Environment):   median wall {out['rotorpy_wall_s']:.4f} s over "
          f"{out['rotorpy_repeats']}  RTF {out['rotorpy_rtf']:.2f}  "
          f"max err {out['rotorpy_max_error_m']:.3f} m")
    print(f"  ratio built-in/RotorPy RTF: {out['ratio']:.1f}x (median over "
          f"{len(out['ratios'])} rounds: {', '.join(f'{r:.0f}' for r in out['ratios'])}; "
          f"target >= 100x)")
    lb, la = out["load_average"]
    print(f"  load average (1 min) before/after: {lb:.2f} / {la:.2f}")
    print(f"  track (paper model, no drag): RK4 median wall {out['track_wall_s']:.4f} s; "
          f"DOP853 wall {out['adaptive_wall_s']:.4f} s "
          f"({out['adaptive_wall_s'] / out['track_wall_s']:.0f}x); "
          f"|RK4 - adaptive| max {out['rk4_vs_adaptive_max_m']:.1e} m", flush=True)
    bad = {k: v for k, v in out["flight_status"].items() if v != "ok"}
    if bad:
        print("  NOT A VALID FIGURE: the timed flights must all be ok; "
              + ", ".join(f"{k}: {v}" for k, v in bad.items()), flush=True)


def _print_row(r: dict[str, Any]) -> None:
    dt = f"{r['dt']:g} s" if r["dt"] is not None else "-"
    cells = " | ".join(_cell(r[c]) for c in r["controllers"])
    target = ("yes" if holds(r) else "NO") if {"robust", "se3"} <= set(r) else "-"
    print(f"| {r['vehicle']} | {r['wind']} | {r['trajectory']} | {dt} | {cells} | {target} |",
          flush=True)


def main(args: argparse.Namespace) -> int:
    """Run the benchmark and print the result (rows as they finish).

    Returns 0, or 1 when a timed flight failed (the speed figures are then not valid) or
    the table's target (robust at most SE3's error, no failure where SE3 completes)
    fails in some case, as ``bench petri`` exits 1 on a wrong count.
    """
    from uascollab.config import MAX_CONTROL_RATE_HZ, MAX_DT_S
    from uascollab.control.config import MIN_TICKS_PER_STEP

    too_long = [dt for dt in args.dt if not dt <= MAX_DT_S]
    if too_long:  # as a scenario's clock.dt (1e9 was an internal MemoryError)
        raise ControlError(f"--dt {too_long[0]:g}: at most {MAX_DT_S:g} s per segment "
                           "(as a scenario's clock.dt)")
    if args.segments is not None:
        benchmark_trajectory(5.0, args.segments)  # bad --segments: before any flight
    rate = args.control_rate_hz
    if rate > MAX_CONTROL_RATE_HZ or any(rate * dt < MIN_TICKS_PER_STEP for dt in args.dt):
        raise ControlError(
            f"--control-rate-hz {rate:g}: must be at most {MAX_CONTROL_RATE_HZ:g} Hz and give "
            f"at least {MIN_TICKS_PER_STEP} ticks per segment (rate x --dt >= "
            f"{MIN_TICKS_PER_STEP}, as a scenario's uas.control_rate_hz)")
    out: dict[str, Any] = {}
    if args.all:
        args.vehicle = ["crazyflie", "hummingbird", *[v for v in args.vehicle
                                                       if v not in ("crazyflie", "hummingbird")]]
        args.wind, args.dt, args.trajectory = list(WINDS), [5.0, 2.0, 1.0], list(TRAJECTORIES)
    for v in args.vehicle:
        vehicle_config(v, "none")  # bad --vehicle: ControlError before any flight
    if not args.no_speed:
        out.update(run_speed(args.control_rate_hz, args.dt[0], args.segments, args.repeats,
                             args.rotorpy_repeats, vehicle=args.vehicle[0]))
        if not args.json:
            _print_speed(out, args.vehicle[0])
    rows: list[dict[str, Any]] = []
    if not args.no_table:
        if not args.json:
            print("\nmax / RMS position error, m, on the same RotorPy flight "
                  f"({args.control_rate_hz:g} Hz, aero on)")
            names = " | ".join("SE3" if c == "se3" else c for c in args.controller)
            print(f"| vehicle | wind | trajectory | Δt | {names} | robust ≤ SE3 |")
            print("|---" * (5 + len(args.controller)) + "|", flush=True)
        for case in table_cases(args.vehicle, args.wind, args.dt, args.trajectory):
            rows.append(run_case(case, args.control_rate_hz, args.segments,
                                 tuple(args.controller)))
            if not args.json:
                _print_row(rows[-1])
        out["table"] = rows
        out["target_holds"] = all(holds(r) for r in rows if {"robust", "se3"} <= set(r))
    if args.json:
        print(dumps_json(out))
    elif rows:
        checked = [r for r in rows if {"robust", "se3"} <= set(r)]
        if checked:
            misses = sum(not holds(r) for r in checked)
            verdict = (f"holds in all {len(checked)} cases" if not misses
                       else f"FAILS in {misses} of {len(checked)} cases")  # fmt: skip
            print(f"\ntarget (robust max <= SE3 max, no failure where SE3 completes): "
                  f"{verdict}")
        else:
            print("\ntarget not checked (it needs --controller robust and se3)")
    speed_failed = any(v != "ok" for v in out.get("flight_status", {}).values())
    return 1 if speed_failed or out.get("target_holds") is False else 0
