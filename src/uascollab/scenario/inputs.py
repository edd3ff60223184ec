"""The files a scenario is made of: the scenario file and every file it references.

A command writing output must never replace or delete any of them (see
:mod:`uascollab.outdir`): the scenario file itself, the ``grid.map`` file and the image a
ROS map names, every ``uas.vehicle.params`` file (of the single UAS and of each fleet
vehicle), and every recorded-pedestrian file (``humans[*].motion.file``).

Paths are resolved as the loaders resolve them: ``grid.map`` is already absolute in a
loaded scenario, a ROS map's ``image`` is relative to the map file's folder, a params
file is relative to the scenario file's folder when it is there, else to the current
folder, and a recording's path has its environment
variables (``$UASCOLLAB_PEDESTRIANS``) expanded and is, when relative, already made
absolute in a loaded scenario (beside the scenario file, or the current folder for an
old scenario; :func:`uascollab.humans.recordings.scenario_recording_path`).

>>> from uascollab.scenario import load_embedded
>>> referenced_files(load_embedded("paper"))
[]
>>> [p.name for p in referenced_files(load_embedded("warehouse"))]
['warehouse.yaml', 'warehouse.pgm']
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uascollab.scenario.schema import Scenario

__all__ = ["referenced_files", "scenario_input_files"]


def map_image(map_path: Path) -> Path | None:
    """The image a ROS map YAML names, or ``None`` (a Moving AI map, or unreadable)."""
    from uascollab.errors import UascollabError
    from uascollab.inputs import read_text_file
    from uascollab.workplace.map_files import load_map_yaml

    if map_path.suffix.lower() not in (".yaml", ".yml"):
        return None
    try:
        doc = load_map_yaml(read_text_file(map_path, what="map file"), map_path)
    except (UascollabError, OSError):
        return None
    image = doc.get("image") if isinstance(doc, dict) else None
    if not isinstance(image, str) or not image or "\x00" in image:
        return None
    p = Path(image)
    return p if p.is_absolute() else map_path.parent / p  # as read_ros_map reads it


def referenced_files(scenario: Scenario) -> list[Path]:
    """Every file a loaded scenario references, in order and without repeats.

    Parameters
    ----------
    scenario : Scenario
        A loaded (validated) scenario.

    Returns
    -------
    list of pathlib.Path
        The ``grid.map`` file and its image (ROS), the vehicle params files of every UAS,
        and the recorded-pedestrian files. Presets (``crazyflie``) and inline params are
        not files and are left out; files that do not exist are kept (callers ignore
        them).
    """
    from uascollab.humans.recordings import expand_recording_path
    from uascollab.scenario.schema import RecordedMotion
    from uascollab.vehicle.config import PRESETS

    found: list[Path] = []
    if scenario.grid.map is not None:
        map_path = Path(scenario.grid.map)
        found.append(map_path)
        image = map_image(map_path)
        if image is not None:
            found.append(image)
    for vehicle in (scenario.uas, *scenario.fleet):
        params = vehicle.vehicle.params
        if isinstance(params, str) and params not in PRESETS:
            found.append(Path(params))  # resolved at validation (beside the scenario)
    for human in scenario.humans:
        if isinstance(human.motion, RecordedMotion):
            found.append(expand_recording_path(human.motion.file))
    out: list[Path] = []
    for p in found:
        if p not in out:
            out.append(p)
    return out


def scenario_input_files(spec: str | os.PathLike[str], scenario: Scenario) -> list[Path]:
    """The scenario file (when ``spec`` names a file) and every file it references.

    Parameters
    ----------
    spec : str or os.PathLike
        What the user gave: a scenario file, or an embedded scenario's name.
    scenario : Scenario
        The scenario loaded from ``spec``.

    Returns
    -------
    list of pathlib.Path
        The command's input files, for the ``inputs`` of :mod:`uascollab.outdir`.
    """
    p = Path(spec)
    own = [p] if p.is_file() else []
    return own + [f for f in referenced_files(scenario) if f != p]
