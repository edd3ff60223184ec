"""Every registered part of each kind goes through the same checks (contract tests).

Planners, intention models, human motion models, vehicle models and tracking
controllers are looked up in their registries; a part registered by a third party (or by
an example) is checked like the built-in ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from extras import needs_social_force
from uascollab.control.registry import controller_names, make_controller
from uascollab.control.tracking import TrackingResult
from uascollab.errors import PerceptionError, PlanningError, RegistryError, UascollabError
from uascollab.humans import MotionContext, human_motion_names, make_walkers
from uascollab.perception import intention_model_names, make_intention_model
from uascollab.planning import PlannerParams, make_planner, planner_names, register_planner
from uascollab.planning.registry import PLANNER_REGISTRY
from uascollab.registry import Registry
from uascollab.scenario.schema import PaperMotion, RecordedMotion, SocialForceMotion
from uascollab.vehicle.registry import vehicle_names
from uascollab.workplace import ACTION_DELTAS, Grid, astar

# The recordings live in ../shared (next to the main checkout) or higher up.
ZARA = next(
    (p / "shared" / "data" / "pedestrians" / "crowds_zara01.txt"
     for p in Path(__file__).resolve().parents
     if (p / "shared" / "data" / "pedestrians").is_dir()),
    Path("shared/data/pedestrians/crowds_zara01.txt"),
)
FAST = settings(max_examples=12, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@st.composite
def maps(draw: st.DrawFn) -> tuple[Grid, tuple[int, int], tuple[int, int]]:
    """A random grid with obstacles and a start and goal joined by a free path."""
    n_x = draw(st.integers(3, 8))
    n_y = draw(st.integers(3, 8))
    obs = np.array(draw(st.lists(st.booleans(), min_size=n_x * n_y, max_size=n_x * n_y)),
                   dtype=bool).reshape(n_x, n_y)
    obs &= np.array(draw(st.lists(st.booleans(), min_size=n_x * n_y,
                                  max_size=n_x * n_y))).reshape(n_x, n_y)  # ~25 % blocked
    free = np.argwhere(~obs)
    if len(free) < 2:
        obs[0, 0] = obs[-1, -1] = False
        free = np.argwhere(~obs)
    i = draw(st.integers(0, len(free) - 1))
    j = draw(st.integers(0, len(free) - 2))
    j += j >= i
    start = (int(free[i][0]), int(free[i][1]))
    goal = (int(free[j][0]), int(free[j][1]))
    grid = Grid(n_x, n_y, obstacles=obs)
    try:
        astar(grid, start, goal)
    except Exception:
        from hypothesis import assume

        assume(False)
    return grid, start, goal


def _legal_move(grid: Grid, a: tuple[int, int], b: tuple[int, int]) -> bool:
    d = np.subtract(b, a)
    return bool(np.abs(d).max() <= 1 and grid.move_allowed(np.asarray(a), d))


@pytest.mark.parametrize("name", planner_names())
@FAST
@given(m=maps(), seed=st.integers(0, 2**16))
def test_planner_reaches_a_reachable_goal_and_never_enters_an_obstacle(
    name: str, m: tuple[Grid, tuple[int, int], tuple[int, int]], seed: int
) -> None:
    grid, start, goal = m
    steps = 4 * (grid.n_x + grid.n_y)
    params = PlannerParams(n_tau=steps, region="full", slip=0.0)
    planner = make_planner(name, grid, start, goal, params)
    rng = np.random.default_rng(seed)
    # A faint random heat map: a human-aware planner may detour but must still arrive.
    heat = rng.uniform(0.0, 0.01, (steps, grid.n_x, grid.n_y))
    cell = start
    for k in range(steps):
        if cell == goal:
            break
        step = planner.plan(k, cell, heat)
        assert 0 <= step.action < 9
        assert _legal_move(grid, cell, step.next_cell), (cell, step.next_cell)
        assert not grid.obstacles[step.next_cell]
        cell = step.next_cell
    assert cell == goal


@pytest.mark.parametrize("name", planner_names())
def test_planner_never_enters_a_blocked_cell(name: str) -> None:
    grid = Grid(7, 5)
    blocked = np.zeros(grid.shape, dtype=bool)
    blocked[3, :] = True  # a wall the supervisor forbids: the UAS must hold before it
    planner = make_planner(name, grid, (0, 2), (6, 2), PlannerParams(n_tau=20, slip=0.0))
    cell = (0, 2)
    for k in range(12):
        step = planner.plan(k, cell, None, blocked)
        assert not blocked[step.next_cell]
        assert _legal_move(grid, cell, step.next_cell)
        cell = step.next_cell
    assert cell[0] < 3


def test_unknown_planner_lists_the_choices() -> None:
    with pytest.raises(PlanningError, match="choose from: mdp, astar"):
        make_planner("dijkstra", Grid(3, 3), (0, 0), (2, 2))


def test_register_planner_from_outside_then_by_name() -> None:
    from uascollab.planning import MDPPlanner

    class Greedy(MDPPlanner):
        pass

    register_planner("test-greedy", Greedy)
    try:
        assert "test-greedy" in planner_names()
        p = make_planner("test-greedy", Grid(4, 4), (0, 0), (3, 3))
        assert isinstance(p, Greedy)
        with pytest.raises(RegistryError, match="already registered"):
            register_planner("test-greedy", MDPPlanner)
        with pytest.raises(PlanningError, match="built in"):
            register_planner("mdp", Greedy, replace=True)
    finally:
        PLANNER_REGISTRY.unregister("test-greedy")
    assert "test-greedy" not in planner_names()


def test_no_registry_lets_a_built_in_part_be_replaced() -> None:
    """One rule for the five registries (only the planners' had it): a scenario naming a
    built-in part always gets it."""
    from uascollab.control.registry import register_controller
    from uascollab.humans import register_human_motion
    from uascollab.perception import register_intention_model
    from uascollab.vehicle.registry import register_vehicle

    for register, name in ((register_planner, "mdp"), (register_intention_model, "heading"),
                           (register_human_motion, "paper"), (register_vehicle, "builtin"),
                           (register_controller, "robust")):
        with pytest.raises(UascollabError, match=f"'{name}' is built in and cannot be "
                           "replaced"):
            register(name, lambda *a, **k: None, replace=True)
    from uascollab.planning import MDPPlanner

    assert type(make_planner("mdp", Grid(4, 4), (0, 0), (3, 3))) is MDPPlanner


@pytest.mark.parametrize("name", ["paper ", " paper", "recorded\n", "a\x1bb"])
def test_a_name_that_would_look_like_another_is_refused(name: str) -> None:
    from uascollab.humans import register_human_motion

    with pytest.raises(RegistryError, match="printable, without spaces"):
        register_human_motion(name, lambda *a: [])


def test_registry_loads_entry_points_lazily(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import EntryPoint

    import uascollab.registry as reg_mod

    ep = EntryPoint("from-plugin", "collections:OrderedDict", "uascollab.test")
    bad = EntryPoint("broken", "no_such_module_xyz:Thing", "uascollab.test")
    calls: list[str] = []

    def fake(group: str) -> list[EntryPoint]:
        calls.append(group)
        return [ep, bad] if group == "uascollab.test" else []

    monkeypatch.setattr(reg_mod, "entry_points", fake)
    reg: Registry[object] = Registry("widget", "uascollab.test")
    reg.builtin("own", dict)
    assert calls == []  # nothing loaded at construction
    assert reg.names() == ("own", "from-plugin")
    from collections import OrderedDict

    assert isinstance(reg.create("from-plugin"), OrderedDict)
    assert calls == ["uascollab.test"]  # loaded once
    inst = reg.create({"already": "built"})
    assert inst == {"already": "built"}
    # a broken plug-in is left out of the choices and named when asked for
    with pytest.raises(RegistryError, match=r"no_such_module_xyz.*failed to load"):
        reg.get("broken")


# ------------------------------------------------------------------ intention models


@pytest.mark.parametrize("name", intention_model_names())
@FAST
@given(
    n_goals=st.integers(1, 4),
    t=st.integers(0, 12),
    seed=st.integers(0, 2**16),
)
def test_intention_model_returns_a_probability_vector(
    name: str, n_goals: int, t: int, seed: int
) -> None:
    grid = Grid(15, 15)
    rng = np.random.default_rng(seed)
    model = make_intention_model(name, grid)
    cells = rng.choice(15 * 15, size=n_goals + 1, replace=False)
    origin = np.array(divmod(int(cells[0]), 15), dtype=np.int64)
    goals = np.array([divmod(int(c), 15) for c in cells[1:]], dtype=np.int64)
    observed = origin + np.cumsum(rng.uniform(-1.0, 1.0, (t, 2)), axis=0)
    p = model.goal_probabilities(observed, origin, goals)
    assert p.shape == (n_goals,)
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    assert abs(float(p.sum()) - 1.0) < 1e-9


def test_unknown_intention_model_lists_the_choices() -> None:
    with pytest.raises(PerceptionError, match="choose from: paper, nearest, boltzmann"):
        make_intention_model("oracle", Grid(3, 3))


# ------------------------------------------------------------------ human motion models


def _motion_spec(name: str) -> object:
    if name == "paper":
        return PaperMotion(distraction=0.3)
    if name == "recorded":
        if not ZARA.exists():
            pytest.skip(f"{ZARA} not found")
        return RecordedMotion(file=str(ZARA), pedestrian=8)
    if name == "social_force":
        needs_social_force()
        return SocialForceMotion()
    pytest.skip(f"no example motion block for third-party model {name!r}")


@pytest.mark.parametrize("name", human_motion_names())
def test_human_motion_model_walks_on_the_grid_and_is_deterministic(name: str) -> None:
    grid = Grid(40, 40)
    spec = _motion_spec(name)

    def walk() -> np.ndarray:
        ctx = MotionContext(grid, [(20, 20)], 5.0, 1.0)
        (w,) = make_walkers(ctx, [spec], [np.random.default_rng(7)])
        # A recording goes where its pedestrian went.
        goal = tuple(w.destination) if name == "recorded" else (30, 25)  # type: ignore[attr-defined]
        w.start_leg((20, 20), goal, 0)
        cells = []
        for _ in range(60):
            c = w.step()
            assert c.shape == (2,) and c.dtype == np.int64
            cells.append(c)
            if w.arrived:
                break
        return np.asarray(cells)

    a, b = walk(), walk()
    assert np.array_equal(a, b)
    assert np.all((a >= 0) & (a < 40))
    if name != "recorded":
        assert tuple(a[-1]) == (30, 25)


# ------------------------------------------------------------------ vehicles, controllers


def _pairs() -> list[tuple[str, str]]:
    """Every registered (vehicle, controller) pair the controller declares it can fly."""
    out = []
    for v in vehicle_names():
        for c in controller_names():
            allowed = getattr(make_controller(c), "vehicles", None)
            if allowed is None or v in allowed:
                out.append((v, c))
    return out


def _fly(vehicle: str, controller: str, waypoints: list[list[float]], dt: float,
         ) -> TrackingResult:
    from uascollab.control.config import ControllerConfig
    from uascollab.control.flight import fly_path
    from uascollab.vehicle.config import VehicleConfig

    if vehicle == "rotorpy":
        pytest.importorskip("rotorpy")
    veh = VehicleConfig.model_validate({"model": vehicle, "params": "hummingbird"})
    return fly_path(waypoints, dt, 1.0, veh, ControllerConfig(name=controller), 100.0)


@pytest.mark.parametrize(("vehicle", "controller"), _pairs())
def test_every_vehicle_and_controller_hold_hover(vehicle: str, controller: str) -> None:
    res = _fly(vehicle, controller, [[1.0, 1.0], [1.0, 1.0]], 2.0)  # 2 s at one point
    assert res.status == "ok", res.message
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    assert res.x.shape == (201, 14) and res.r.shape == (201, 3)
    assert res.max_error_m < 1e-3  # hover is an equilibrium of every pair (still air)


@pytest.mark.parametrize(("vehicle", "controller"), _pairs())
def test_every_vehicle_and_controller_track_a_short_path(vehicle: str, controller: str) -> None:
    wp = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]
    res = _fly(vehicle, controller, wp, 2.0)
    assert res.status == "ok", res.message
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    assert res.t[-1] == pytest.approx(4.0)
    assert res.max_error_m < 0.3  # m; the built-in pairs are far below (tests/control)
    # ends near the goal (the paper law on RotorPy lags ~0.15 m: no drag term, no integral)
    np.testing.assert_allclose(res.r[-1], [2.0, 2.0, 1.0], atol=0.2)


def test_incompatible_pair_is_a_clear_error() -> None:
    from uascollab.errors import ControlError

    with pytest.raises(ControlError, match="only on vehicle model"):
        _fly("builtin", "se3", [[1.0, 1.0], [2.0, 1.0]], 2.0)


def test_action_deltas_cover_every_move() -> None:
    assert {(int(a), int(b)) for a, b in ACTION_DELTAS} == {
        (i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)}
