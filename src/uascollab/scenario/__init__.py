"""Scenario files: the validated, immutable description of a whole problem.

>>> from uascollab.scenario import load_embedded
>>> s = load_embedded("paper")
>>> (s.grid.n_x, s.grid.n_y, len(s.workstations), len(s.humans))
(50, 50, 33, 5)
"""

from uascollab.scenario.build import (
    build_grid,
    build_petri_net,
    cell_workstations,
    obstacle_mask,
    workstation_cells,
)
from uascollab.scenario.embedded import embedded_names, embedded_text, load_embedded
from uascollab.scenario.loader import (
    dump_yaml,
    load_scenario,
    save_scenario,
    scenario_from_document,
    scenario_to_document,
)
from uascollab.scenario.overrides import apply_overrides
from uascollab.scenario.schema import Scenario


def load_any(spec: str) -> Scenario:
    """Load a scenario from a path, or an embedded one by name (``paper``)."""
    from pathlib import Path

    if spec in embedded_names() and not Path(spec).exists():
        return load_embedded(spec)
    if not Path(spec).expanduser().exists() and not Path(spec).is_symlink():
        from uascollab.errors import ScenarioError

        raise ScenarioError([f"{spec}: no such file, and no embedded scenario of that name "
                             f"(embedded: {', '.join(embedded_names())})"])
    return load_scenario(spec)


__all__ = [
    "Scenario",
    "apply_overrides",
    "build_grid",
    "build_petri_net",
    "cell_workstations",
    "dump_yaml",
    "embedded_names",
    "embedded_text",
    "load_any",
    "load_embedded",
    "load_scenario",
    "obstacle_mask",
    "save_scenario",
    "scenario_from_document",
    "scenario_to_document",
    "workstation_cells",
]
