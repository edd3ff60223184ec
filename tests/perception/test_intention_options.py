"""``perception.intention_options``: a scenario configures its intention model (an audit
found no way to pass a model's options from a scenario, only ``N_p`` as ``window``)."""

from __future__ import annotations

import pytest

from uascollab.errors import PerceptionError, ScenarioError
from uascollab.perception.online import HumanPerception
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.scenario.build import build_grid
from uascollab.sim import simulate
from uascollab.sim.core import make_perception


def _with(model: str, options: dict[str, object]) -> object:
    return apply_overrides(load_embedded("paper"), {
        "perception.intention_model": model, "perception.intention_options": options})


def test_options_reach_the_model_and_change_the_run() -> None:
    s = _with("ray-voronoi", {"sigma": 0.6, "eps": 0.2})
    perception = make_perception(s, build_grid(s))  # type: ignore[arg-type]
    assert (perception.model.sigma, perception.model.eps) == (0.6, 0.2)  # type: ignore[attr-defined]
    plain = _with("ray-voronoi", {})
    assert make_perception(plain, build_grid(plain)).model.sigma == 0.15  # type: ignore[arg-type, attr-defined]
    a = simulate(s, seed=0, track=False)  # type: ignore[arg-type]
    b = simulate(plain, seed=0, track=False)  # type: ignore[arg-type]
    assert a.heat.shape == b.heat.shape and (a.heat != b.heat).any()  # other posteriors


@pytest.mark.parametrize(("model", "options", "message"), [
    ("paper", {"sigma": 0.3}, "intention model 'paper' has no option sigma; its options"),
    ("ray-voronoi", {"sigmaa": 0.3}, "unexpected keyword argument 'sigmaa'"),
    ("ray-voronoi", {"sigma": -1.0}, "need sigma >= 0"),
    ("paper", {"window": 3}, "window cannot be given here"),
    ("boltzmann", {"beta": 1e308}, "beta must be in 0..1e+06"),  # overflowed at run time
])
def test_bad_options_are_named_at_validation(model: str, options: dict[str, object],
                                             message: str) -> None:
    with pytest.raises(ScenarioError, match=r"perception\.intention_options") as info:
        _with(model, options)
    assert message in str(info.value)


def test_options_are_for_a_named_model() -> None:
    from uascollab.perception import make_intention_model
    from uascollab.workplace import Grid

    grid = Grid(5, 5)
    with pytest.raises(PerceptionError, match="options are for a model given by name"):
        HumanPerception(grid, model=make_intention_model("nearest", grid),
                        options={"window": 2})
