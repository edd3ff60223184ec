"""Scenarios shipped with the package (``uascollab scenario list``)."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

from uascollab.errors import ScenarioError
from uascollab.scenario.loader import parse_text, scenario_from_document
from uascollab.scenario.schema import Scenario

_DATA = "uascollab.scenario.data"
#: ``grid: {map: maps/FILE`` of an embedded scenario (a relative map path).
_MAP_RE = re.compile(r"^(grid:.*\bmap:\s*)(maps/[^,}\s]+)", re.MULTILINE)


def embedded_names() -> list[str]:
    """Names of the embedded scenarios, sorted."""
    files = resources.files(_DATA).iterdir()
    return sorted(f.name.removesuffix(".yaml") for f in files if f.name.endswith(".yaml"))


def embedded_text(name: str) -> str:
    """The YAML text of an embedded scenario, comments included."""
    if name not in embedded_names():
        raise ScenarioError(
            [f"no embedded scenario named {name!r}; available: {', '.join(embedded_names())}"]
        )
    text = resources.files(_DATA).joinpath(f"{name}.yaml").read_text(encoding="utf-8")
    # A map file beside the embedded scenario is named by its absolute path, so that an
    # exported copy loads from any folder.
    data = Path(__file__).parent / "data"
    return _MAP_RE.sub(lambda m: m.group(1) + str(data / m.group(2)), text)


def load_embedded(name: str = "paper") -> Scenario:
    """Load and validate an embedded scenario by name (default: the paper's Section V)."""
    source = f"<embedded:{name}>"
    doc, root = parse_text(embedded_text(name), source)
    # Map files named by an embedded scenario live in the package's data folder.
    return scenario_from_document(doc, source, root, base_dir=Path(__file__).parent / "data")
