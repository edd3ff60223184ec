"""Cross-field checks of a scenario that the schema alone cannot express.

Each check appends ``(loc, message, value)``; all problems are collected, not just the
first. Checks that need a consistent net or grid run only when those are consistent.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from uascollab.control.config import MIN_TICKS_PER_STEP, pole_problem, ticks_every_step
from uascollab.control.registry import controller_vehicles
from uascollab.errors import HumanMotionError, NoPathError, PetriNetError, UascollabError
from uascollab.humans.social_force import desired_speed, substep_count
from uascollab.petri import PetriNet
from uascollab.petri.marking import rule5_mask
from uascollab.scenario.build import build_grid, build_petri_net, workstation_cells
from uascollab.scenario.schema import (
    MAX_CONTROL_RATE_HZ,
    RecordedMotion,
    Scenario,
    SocialForceMotion,
)
from uascollab.workplace import Grid, astar

Problem = tuple[tuple[int | str, ...], str, Any]


def _duplicates(values: list[str]) -> set[str]:
    return {v for v, n in Counter(values).items() if n > 1}


def cross_field_errors(s: Scenario) -> list[Problem]:
    """Every cross-field problem of a schema-valid scenario."""
    out: list[Problem] = _clock_problems(s) + _controller_problems(s)
    grid = build_grid(s)
    out.extend(_intention_problems(s, grid))
    ws_ids = [w.id for w in s.workstations]
    places = set(ws_ids)
    dup_ws = _duplicates(ws_ids)

    # Workstations: unique ids, on the grid, not on an obstacle, one per cell.
    seen_cells: dict[tuple[int, int], str] = {}
    for i, w in enumerate(s.workstations):
        if w.id in dup_ws:
            out.append((("workstations", i, "id"), "duplicate workstation id", w.id))
        x, y = w.cell
        if not (1 <= x <= s.grid.n_x and 1 <= y <= s.grid.n_y):
            out.append(
                (("workstations", i, "cell"),
                 f"workstation {w.id} is off the {s.grid.n_x}x{s.grid.n_y} grid", list(w.cell))
            )
        elif grid.obstacles[x - 1, y - 1]:
            where = ""
            if s.grid.map is not None:  # name the map's pixels or row
                from uascollab.workplace.maps import blocked_cell_source

                src = blocked_cell_source(s.grid.map, s.grid.cell_size, (x - 1, y - 1))
                where = f" ({src})" if src else ""
            out.append((("workstations", i, "cell"),
                        f"workstation {w.id} is inside an obstacle{where}", list(w.cell)))
        if w.cell in seen_cells:
            out.append((("workstations", i, "cell"),
                        f"workstation {w.id} shares its cell with workstation {seen_cells[w.cell]}",
                        list(w.cell)))
        seen_cells.setdefault(w.cell, w.id)

    # Transitions and arcs.
    trs = list(s.petri.transitions)
    for t in sorted(_duplicates(trs)):
        out.append((("petri", "transitions", trs.index(t)), "duplicate transition id", t))
    for i, t in enumerate(trs):
        if t in places:
            out.append((("petri", "transitions", i), "transition id equals a workstation id", t))
    transitions = set(trs)
    arcs_ok = not (dup_ws or _duplicates(trs) or places & transitions)
    for kind in ("human_arcs", "uas_arcs"):
        for i, arc in enumerate(getattr(s.petri, kind)):
            ends = []
            for end in ("source", "target"):
                node = getattr(arc, end)
                if node in places:
                    ends.append("place")
                elif node in transitions:
                    ends.append("transition")
                else:
                    ends.append("?")
                    out.append((("petri", kind, i, end),
                                "names neither a workstation (place) nor a transition", node))
                    arcs_ok = False
            if ends[0] == ends[1] and "?" not in ends:
                out.append((("petri", kind, i),
                            f"an arc must join a place and a transition, not two {ends[0]}s",
                            f"{arc.source} -> {arc.target}"))
                arcs_ok = False
    for kind in ("human", "uas"):
        for p in getattr(s.petri.marking, kind):
            if p not in places:
                out.append((("petri", "marking", kind, p), "marking of an unknown workstation", p))
                arcs_ok = False

    # Humans and the UAS against the net.
    dup_names = _duplicates([h.name for h in s.humans])
    for i, h in enumerate(s.humans):
        if h.name in dup_names:
            out.append((("humans", i, "name"), "duplicate human name", h.name))
        if h.start not in places:
            out.append((("humans", i, "start"), "unknown workstation", h.start))
            arcs_ok = False
        if h.destination is not None and h.destination not in places:
            out.append((("humans", i, "destination"), "unknown workstation", h.destination))
            arcs_ok = False
    for field in ("start", "goal") if not s.fleet else ():  # a fleet: _fleet_problems
        if getattr(s.uas, field) not in places:
            out.append((("uas", field), "unknown workstation", getattr(s.uas, field)))
            arcs_ok = False
    if not arcs_ok:
        return out

    try:
        net = build_petri_net(s)
    except PetriNetError as exc:
        out.append((("petri",), str(exc), None))
        return out

    m0 = net.initial_marking
    for bad in np.flatnonzero(rule5_mask(np.asarray(m0.human), np.asarray(m0.uas))):
        place, n_u, n_h = net.places[int(bad)], int(m0.uas[bad]), int(m0.human[bad])
        out.append((("petri", "marking", "uas", place),
                    f"the initial marking already breaks Rule 5 (Eq. 10) at {place}: "
                    f"M_U = {n_u}, M_H = {n_h} (where a UAS is, M_U + M_H <= 2): every run "
                    f"would start unsafe", n_u))
    starts = Counter(h.start for h in s.humans)
    for p in sorted(places):
        m = s.petri.marking.human.get(p, 0)
        if m != starts.get(p, 0):
            out.append((("petri", "marking", "human", p),
                        f"M_H({p}) = {m} but {starts.get(p, 0)} human(s) start there", m))
    if s.fleet:
        out.extend(_fleet_problems(s, net, grid, places))
        return out
    out.extend(_uas_marking_problems(s, places))

    cells = workstation_cells(s)
    unreachable: dict[tuple[str, str], bool] = {}  # one A* per (start, destination)
    for i, h in enumerate(s.humans):
        candidates = net.R_H(h.start)
        if h.motion.model != "recorded" and not candidates:
            out.append((("humans", i, "start"),
                        f"R_H({h.start}) is empty: a walking human needs a possible next "
                        "workstation", h.start))
            continue
        if h.destination is not None and h.destination not in candidates:
            out.append((("humans", i, "destination"),
                        f"not in R_H({h.start}) = {{{', '.join(candidates)}}}", h.destination))
        for c in candidates:
            if (h.start, c) not in unreachable:
                unreachable[h.start, c] = _no_path(grid, cells[h.start], cells[c])
            if unreachable[h.start, c]:
                out.append((("humans", i, "start"),
                            f"workstation {c} in R_H({h.start}) is unreachable from {h.start}",
                            h.start))
        if h.motion.model == "recorded":
            out.extend(_recorded_motion_problems(s, i, grid, cells, tuple(candidates)))
    r_u = net.R_U(s.uas.start)
    if s.uas.goal not in r_u:
        out.append((("uas", "goal"),
                    f"not in R_U({s.uas.start}) = {{{', '.join(r_u)}}}", s.uas.goal))
    else:
        try:
            astar(grid, cells[s.uas.start], cells[s.uas.goal])
        except NoPathError:
            out.append((("uas", "goal"),
                        f"the goal workstation is unreachable from {s.uas.start} on the grid",
                        s.uas.goal))
    return out


def _intention_problems(s: Scenario, grid: Grid) -> list[Problem]:
    """The intention model is built with its options, as the run builds it: an option
    its constructor does not take, or a value it refuses, is named here, not after the
    planning."""
    pc = s.perception
    if not pc.intention_options:
        return []
    from uascollab.perception.online import HumanPerception, PerceptionParams

    try:
        HumanPerception(grid, PerceptionParams(d=pc.d, n_p=pc.n_p, N_p=pc.N_p),
                        model=pc.intention_model, options=pc.intention_options)
    except (UascollabError, ValueError, TypeError) as exc:
        return [(("perception", "intention_options"), str(exc), pc.intention_options)]
    return []


def _controller_problems(s: Scenario) -> list[Problem]:
    """The robust controller's thrust saturation must leave more than the weight: it was
    refused only when the flight started, after the planning, naming no field."""
    out: list[Problem] = []
    blocks = ([(("uas", i), v) for i, v in enumerate(s.fleet)] if s.fleet
              else [(("uas",), s.uas)])
    for loc, v in blocks:
        allowed = controller_vehicles(v.controller.name)
        if allowed is not None and v.vehicle.model not in allowed:
            out.append(((*loc, "controller", "name"),
                        f"controller {v.controller.name!r} flies only on vehicle model(s) "
                        f"{', '.join(allowed)}, not {v.vehicle.model!r}: set "
                        f"uas.vehicle.model accordingly", v.controller.name))
        poles = v.controller.position_poles
        # the config bounds them at the fastest rate (pole_problem); here at this UAS's
        problem = (None if poles is None else
                   pole_problem(poles, "position_poles", v.control_rate_hz))
        if poles is not None and problem is not None:
            out.append(((*loc, "controller", "position_poles"),
                        f"{problem}; uas.control_rate_hz is {v.control_rate_hz:g}",
                        list(poles)))  # fmt: skip
        if v.controller.name != "robust":
            continue
        params = v.vehicle.resolved_params()
        f_max = v.controller.thrust_margin * params.max_thrust
        weight = params.mass * 9.81
        if f_max <= weight:
            out.append(((*loc, "controller", "thrust_margin"),
                        f"the robust controller may use {f_max:.4g} N (thrust_margin x the "
                        f"rotors' {params.max_thrust:.4g} N), not more than the weight m g "
                        f"= {weight:.4g} N: raise thrust_margin (at most 1) or use stronger "
                        f"rotors", v.controller.thrust_margin))
    return out


def _clock_problems(s: Scenario) -> list[Problem]:
    """The clock against the stages it drives: the tracking controller ticks at least
    :data:`~uascollab.control.config.MIN_TICKS_PER_STEP` times per planner step, and a
    social-force step needs a bounded number of sub-steps."""
    out: list[Problem] = []
    dt = s.clock.dt
    if dt * MAX_CONTROL_RATE_HZ < MIN_TICKS_PER_STEP:
        out.append((("clock", "dt"),
                    f"too short: the tracking controller must tick at least "
                    f"{MIN_TICKS_PER_STEP} times per step, and its fastest rate, "
                    f"{MAX_CONTROL_RATE_HZ:g} Hz, needs dt >= "
                    f"{MIN_TICKS_PER_STEP / MAX_CONTROL_RATE_HZ:g} s", dt))
    else:
        vehicles = ([(("uas", i), v.control_rate_hz) for i, v in enumerate(s.fleet)]
                    if s.fleet else [(("uas",), s.uas.control_rate_hz)])
        for loc, rate in vehicles:
            if not ticks_every_step(rate, dt):
                out.append(((*loc, "control_rate_hz"),
                            f"the tracking controller would tick fewer than "
                            f"{MIN_TICKS_PER_STEP} times per step of clock.dt = {dt:g} s "
                            f"(control_rate_hz * dt = {rate * dt:.3g}); need control_rate_hz "
                            f">= {MIN_TICKS_PER_STEP} / dt = {MIN_TICKS_PER_STEP / dt:.3g} Hz",
                            rate))
    for i, h in enumerate(s.humans):
        if isinstance(h.motion, SocialForceMotion):
            # the speed the walker is built with (humans.registry._social_force)
            speed = desired_speed(h.motion.speed, s.grid.cell_size, dt)
            try:
                substep_count(dt, s.grid.cell_size, speed)
            except HumanMotionError as exc:
                out.append((("humans", i, "motion", "speed"), str(exc), h.motion.speed))
    return out


def _no_path(grid: Grid, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """True if no collision-free grid path joins cells ``a`` and ``b``."""
    try:
        astar(grid, a, b)
    except NoPathError:
        return True
    return False


def _uas_marking_problems(s: Scenario, places: set[str]) -> list[Problem]:
    """``M_U(p)`` equal to the number of UAS starting at ``p``, for one UAS as for a fleet
    (a token of no simulated UAS would count in every Rule-5 sum at its workstation)."""
    starts = Counter(v.start for v in s.vehicles)
    out: list[Problem] = []
    for p in sorted(places | set(s.petri.marking.uas)):
        m = s.petri.marking.uas.get(p, 0)
        if m != starts.get(p, 0):
            out.append((("petri", "marking", "uas", p),
                        f"M_U({p}) = {m} but {starts.get(p, 0)} UAS start there", m))
    return out


def _fleet_problems(s: Scenario, net: PetriNet, grid: Grid, places: set[str]) -> list[Problem]:
    """A fleet (``uas`` written as a list): distinct names, known workstations, the UAS
    marking equal to the starts, each goal in ``R_U(start)`` and reachable on the grid."""
    out: list[Problem] = []
    if not s.planner.gamma > 0.0:  # fleet_mdp.MaskedMDP's rule, reported at the field
        out.append((("planner", "gamma"), "a fleet's planner needs gamma > 0 (forbidden "
                    "states propagate through gamma * V)", s.planner.gamma))
    dup_names = _duplicates([v.name for v in s.fleet])
    for i, v in enumerate(s.fleet):
        if v.name in dup_names:
            out.append((("uas", i, "name"), "duplicate UAS name", v.name))
    given = [v.priority is not None for v in s.fleet]
    if any(given) and not all(given):
        for i, v in enumerate(s.fleet):
            if v.priority is None:
                out.append((("uas", i, "priority"),
                            f"UAS {v.name}: priorities are given for some UAS, so every UAS "
                            "needs one (the fixed priority rule)", None))
    known = True
    for i, v in enumerate(s.fleet):
        for field in ("start", "goal"):
            if getattr(v, field) not in places:
                out.append((("uas", i, field), "unknown workstation", getattr(v, field)))
                known = False
    if not known:
        return out
    out.extend(_uas_marking_problems(s, places))
    cells = workstation_cells(s)
    for i, v in enumerate(s.fleet):
        r_u = net.R_U(v.start)
        if v.goal not in r_u:
            out.append((("uas", i, "goal"),
                        f"UAS {v.name}: not in R_U({v.start}) = {{{', '.join(r_u)}}}", v.goal))
            continue
        try:
            astar(grid, cells[v.start], cells[v.goal])
        except NoPathError:
            out.append((("uas", i, "goal"),
                        f"UAS {v.name}: the goal workstation is unreachable from {v.start} "
                        "on the grid", v.goal))
    return out


def _cell_text(cell: Any) -> str:
    """A 0-based cell as a scenario file writes it (1-based): ``[12, 12]``."""
    return f"[{int(cell[0]) + 1}, {int(cell[1]) + 1}]"


def _recorded_motion_problems(
    s: Scenario, i: int, grid: Grid, cells: dict[str, tuple[int, int]],
    candidates: tuple[str, ...],
) -> list[Problem]:
    """A replayed pedestrian: the file loads, the id exists, the placed track starts on
    the start workstation and stays on free cells, and a ``destination``, if given, is
    the workstation the task flow takes for it (the one nearest the recording's end)."""
    import os

    from uascollab.humans import RecordedWalker, load_eth_ucy
    from uascollab.humans.recordings import check_gaps
    from uascollab.humans.replay import first_blocked, placed_cells

    h = s.humans[i]
    motion = h.motion
    assert isinstance(motion, RecordedMotion)
    try:
        recording = load_eth_ucy(motion.file, fps=motion.fps)
    except UascollabError as exc:
        msg = str(exc)
        if not os.path.isabs(os.path.expanduser(motion.file)) and "$" not in motion.file:
            msg += f" (relative to the current folder, {os.getcwd()})"
        return [(("humans", i, "motion", "file"), msg, motion.file)]
    if motion.pedestrian not in recording:
        return [(("humans", i, "motion", "pedestrian"),
                 f"no pedestrian with this id in {motion.file}", motion.pedestrian)]
    try:
        check_gaps(recording[motion.pedestrian], motion.file)
    except UascollabError as exc:
        return [(("humans", i, "motion", "pedestrian"), str(exc), motion.pedestrian)]
    start = cells[h.start]
    try:
        placed = placed_cells(recording, motion.pedestrian, grid, start, s.clock.dt,
                              motion.offset)
    except UascollabError as exc:
        return [(("humans", i, "motion"),
                 f"the placed recording does not fit the grid: {exc}", None)]
    if tuple(int(v) for v in placed[0]) != tuple(start):
        # The person waits on its workstation and would jump to the first recorded
        # position in one step (the offset moved the whole track).
        dist = float(np.hypot(*motion.offset))
        half = 0.5 * s.grid.cell_size
        return [(("humans", i, "motion", "offset"),
                 f"the placed recording of pedestrian {motion.pedestrian} starts {dist:.4g} m "
                 f"(offset [{motion.offset[0]:g}, {motion.offset[1]:g}]) from the centre "
                 f"of start workstation {h.start} {_cell_text(start)}, in "
                 f"cell {_cell_text(placed[0])}: the person would jump there in one step of "
                 f"{s.clock.dt:g} s; a recorded walk starts on its start workstation, so the "
                 f"offset must keep the first position in that cell (less than {half:g} m "
                 f"along x and y); to replay the track elsewhere, start the human at a "
                 f"workstation there", list(motion.offset))]
    bad = first_blocked(placed, grid)
    if bad is not None:
        j, why = bad
        where = ""
        if why == "on an obstacle" and s.grid.map is not None:
            from uascollab.workplace.maps import blocked_cell_source

            src = blocked_cell_source(s.grid.map, s.grid.cell_size,
                                      (int(placed[j, 0]), int(placed[j, 1])))
            where = f" ({src})" if src else ""
        return [(("humans", i, "motion"),
                 f"the placed recording does not fit the grid: pedestrian "
                 f"{motion.pedestrian}, started on workstation {h.start} "
                 f"{_cell_text(start)}, is {j} step(s) of {s.clock.dt:g} s later in cell "
                 f"{_cell_text(placed[j])}, {why}{where} (choose another pedestrian or "
                 f"start workstation; motion.offset moves the track only within the start "
                 f"cell)", None)]
    if h.destination is not None and candidates:
        near = RecordedWalker(placed).nearest_place(candidates, cells)
        if h.destination != near:
            return [(("humans", i, "destination"),
                     f"a recorded human walks its recording, which ends in cell "
                     f"{_cell_text(placed[-1])}: its destination is the workstation of "
                     f"R_H({h.start}) = {{{', '.join(candidates)}}} nearest to that end, "
                     f"{near} {_cell_text(cells[near])}, not {h.destination} "
                     f"{_cell_text(cells[h.destination])}; omit destination or set it to "
                     f"{near}", h.destination)]
    return []
