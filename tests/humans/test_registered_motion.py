"""A motion model registered from outside the package, used from a scenario file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from uascollab.errors import ScenarioError
from uascollab.humans import register_human_motion
from uascollab.humans.registry import HUMAN_MOTIONS
from uascollab.scenario import load_any, load_embedded, scenario_to_document
from uascollab.sim import simulate


class DiagonalWalker:
    """Moves one cell a step, diagonally first (Chebyshev steps), ``pause`` steps idle
    at the start of a leg: a model nobody in the package wrote."""

    def __init__(self, pause: int) -> None:
        self.pause = pause
        self.cell = self.goal = np.zeros(2, dtype=np.int64)

    def start_leg(self, origin, destination, k):  # type: ignore[no-untyped-def]
        self.cell = np.asarray(origin, dtype=np.int64)
        self.goal = np.asarray(destination, dtype=np.int64)
        self.wait = self.pause

    def step(self) -> np.ndarray:
        if self.wait > 0:
            self.wait -= 1
        else:
            self.cell = self.cell + np.sign(self.goal - self.cell)
        return self.cell.copy()

    @property
    def arrived(self) -> bool:
        return bool(np.array_equal(self.cell, self.goal))


SEEN: list[object] = []


def diagonal(ctx, specs, rngs):  # type: ignore[no-untyped-def]
    SEEN.extend(specs)
    return [DiagonalWalker(int(s.options.get("pause", 0))) for s in specs]


@pytest.fixture
def registered() -> Iterator[None]:
    register_human_motion("test-diagonal", diagonal)
    SEEN.clear()
    try:
        yield
    finally:
        HUMAN_MOTIONS.unregister("test-diagonal")


def _scenario(tmp_path: Path, motion: object) -> Path:
    doc = scenario_to_document(load_embedded("paper"))
    doc["humans"][0]["motion"] = motion
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_registered_motion_is_used_from_a_scenario(tmp_path: Path, registered: None) -> None:
    path = _scenario(tmp_path, {"model": "test-diagonal", "options": {"pause": 3}})
    scenario = load_any(str(path))
    assert scenario.humans[0].motion.model == "test-diagonal"
    res = simulate(scenario, seed=0, track=False)
    assert SEEN and SEEN[0].options == {"pause": 3}  # type: ignore[attr-defined]
    cells = res.human_cells[:, 0]
    dep = int(scenario.humans[0].departure_step)
    moves = np.abs(np.diff(cells[dep:], axis=0)).max(axis=1)
    # the first steps of its leg are the pause, then one Chebyshev cell a step
    assert moves[:3].tolist() == [0, 0, 0] and moves[3] == 1
    assert set(moves.tolist()) <= {0, 1}
    # the block survives export: the same file again
    again = scenario_to_document(scenario)["humans"][0]["motion"]
    assert again == {"model": "test-diagonal", "options": {"pause": 3}}


class Unready(DiagonalWalker):
    @property
    def arrived(self) -> bool:
        return bool(np.array_equal(self.position, self.goal))  # no position before a leg


def test_a_walker_that_fails_before_its_first_leg_is_named(tmp_path: Path) -> None:
    from uascollab.errors import HumanMotionError
    from uascollab.humans.registry import MotionContext, make_walkers
    from uascollab.scenario.schema import RegisteredMotion
    from uascollab.workplace import Grid

    register_human_motion("test-unready", lambda ctx, specs, rngs: [Unready(0) for _ in specs])
    try:
        spec = RegisteredMotion(model="test-unready")
        with pytest.raises(HumanMotionError, match=r"lacks arrived \(reading `arrived` raised"):
            make_walkers(MotionContext(Grid(5, 5), [(0, 0)], 1.0), [spec],
                         [np.random.default_rng(0)])
    finally:
        HUMAN_MOTIONS.unregister("test-unready")


def test_unregistered_or_builtin_shaped_blocks_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.model.*unknown human "
                       r"motion model 'test-diagonal'; choose from: paper, recorded"):
        load_any(str(_scenario(tmp_path, {"model": "test-diagonal"})))
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion: a motion block is a "
                       r"mapping"):
        load_any(str(_scenario(tmp_path, "paper")))
    # " paper" was read as "paper" and reported as an unknown model named 'paper'
    with pytest.raises(ScenarioError, match="has no spaces around it, got ' paper'"):
        load_any(str(_scenario(tmp_path, {"model": " paper"})))
    with pytest.raises(ScenarioError, match=r"motion\.options are a registered model's: "
                                            r"name the model"):
        load_any(str(_scenario(tmp_path, {"options": {"pause": 1}})))
    # a built-in name keeps its own fields: no options block
    with pytest.raises(ScenarioError, match=r"humans\[0\]\.motion\.options: unknown key"):
        load_any(str(_scenario(tmp_path, {"model": "paper", "options": {}})))


class _Scripted(DiagonalWalker):
    """Steps to the cells it is given (a faulty plug-in walker)."""

    def __init__(self, cells: list[object]) -> None:
        super().__init__(0)
        self.cells = cells

    def step(self) -> np.ndarray:
        return self.cells.pop(0) if self.cells else self.cell  # type: ignore[return-value]


@pytest.mark.parametrize(("cells", "message"), [
    ([np.array([1, 2, 3])], r"step\(\) returned array\(\[1, 2, 3\]\); a cell is two whole"),
    ([np.array([1.5, 2.5])], "a cell is two whole numbers"),
    ([np.array([np.nan, 1.0])], "a cell is two whole numbers"),
    ([np.array([-1, 0])], r"in cell \[0, 1\], off the 50x50 grid"),
    ([["1", "2"]], "a cell is two whole numbers"),
    ([[True, False]], "a cell is two whole numbers"),
])
def test_a_walker_stepping_badly_is_named(tmp_path: Path, cells: list[object],
                                          message: str) -> None:
    register_human_motion("test-scripted", lambda ctx, specs, rngs: [
        _Scripted(list(cells)) for _ in specs])
    try:
        s = load_any(str(_scenario(tmp_path, {"model": "test-scripted"})))
        from uascollab.errors import HumanMotionError

        with pytest.raises(HumanMotionError, match=rf"human 'h1' at step \d+: .*{message}"):
            simulate(s, seed=0, track=False)
    finally:
        HUMAN_MOTIONS.unregister("test-scripted")


def test_a_walker_stepping_onto_an_obstacle_is_named(tmp_path: Path) -> None:
    s0 = load_embedded("paper")
    from uascollab.scenario.build import build_grid

    blocked = np.argwhere(~build_grid(s0).free)[0]
    register_human_motion("test-scripted", lambda ctx, specs, rngs: [
        _Scripted([blocked]) for _ in specs])
    try:
        s = load_any(str(_scenario(tmp_path, {"model": "test-scripted"})))
        from uascollab.errors import HumanMotionError

        with pytest.raises(HumanMotionError, match="on an obstacle"):
            simulate(s, seed=0, track=False)
    finally:
        HUMAN_MOTIONS.unregister("test-scripted")


@pytest.mark.parametrize(("factory", "message"), [
    (lambda ctx, specs, rngs: None, "returned NoneType, not a list of walkers"),
    (lambda ctx, specs, rngs: 1 / 0, r"\(registered from outside uascollab\) raised "
                                     "ZeroDivisionError"),
])
def test_a_failing_factory_is_named_as_the_plug_in(tmp_path: Path, factory: object,
                                                   message: str) -> None:
    from uascollab.errors import HumanMotionError

    register_human_motion("test-broken", factory)  # type: ignore[arg-type]
    try:
        s = load_any(str(_scenario(tmp_path, {"model": "test-broken"})))
        with pytest.raises(HumanMotionError, match=message):
            simulate(s, seed=0, track=False)
    finally:
        HUMAN_MOTIONS.unregister("test-broken")


@pytest.mark.parametrize(("options", "message"), [
    ({"b": b"\xff"}, "b: a plain value"),
    ({"x": float("inf")}, "x: numbers must be finite"),
    ({"x": [1, {"y": float("nan")}]}, r"x\[1\]\.y: numbers must be finite"),
])
def test_options_must_be_plain_data(tmp_path: Path, registered: None,
                                    options: dict[str, object], message: str) -> None:
    """A !!binary option validated, then the run exited 3 writing its metadata."""
    with pytest.raises(ScenarioError, match=rf"humans\[0\]\.motion\.options.*{message}"):
        from uascollab.scenario import scenario_from_document

        doc = scenario_to_document(load_embedded("paper"))
        doc["humans"][0]["motion"] = {"model": "test-diagonal", "options": options}
        scenario_from_document(doc)
