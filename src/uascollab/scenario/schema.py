"""The scenario document: a pydantic v2 schema of a whole problem.

Cells in a scenario file are the paper's **1-based** ``[x, y]`` (``X = {1..n_x}``);
:meth:`Scenario.cell` converts a workstation to the library's 0-based cell. Unknown keys
are errors everywhere (``extra="forbid"``). Cross-field checks (workstations on the grid
and off obstacles, arcs naming known nodes, reachability, ...) live in
:mod:`uascollab.scenario.checks`.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    SerializerFunctionWrapHandler,
    StrictFloat,
    StrictInt,
    Tag,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from uascollab.config import (
    DEFAULTS,
    MAX_CONTROL_RATE_HZ,
    MAX_HUMAN_SPEED_M_S,
    MOVED_PLANNER_KEYS,
    ClockConfig,
    Fidelity,
    PerceptionConfig,
    PlannerConfig,
    SafetyConfig,
    plain_options,
    resolve_fidelity,
)
from uascollab.control.config import ControllerConfig
from uascollab.humans.recordings import ETH_UCY_FPS, FPS_RANGE
from uascollab.vehicle.config import VehicleConfig

if TYPE_CHECKING:
    from uascollab.petri import PetriNet
    from uascollab.workplace import Grid

#: Largest integer accepted for counts, steps, weights and markings (fits every int64
#: computation downstream; a larger value is an error at its line, not an overflow later).
MAX_INT = 2**31 - 1
#: Largest absolute cell coordinate accepted (cells off the grid are then reported as such).
MAX_COORD = 10**9

#: Longest name, id or label accepted, characters (a scenario name, a workstation,
#: transition, human or UAS id).
MAX_NAME_CHARS = 200
#: Longest free text accepted (a scenario's ``description``), characters.
MAX_TEXT_CHARS = 10_000
#: Longest file path accepted (``grid.map``, a recording's ``file``), characters.
MAX_PATH_CHARS = 4096
#: Largest seed of a run (the scenario's ``seed``, ``run --seed``, ``compare``, ``sweep``
#: and ``fleet-campaign`` seeds): an int64, as the results' seed columns store it.
MAX_RUN_SEED = 2**63 - 1

# Numbers are strict: a boolean (YAML ``true``) or a text is not a number, and a float
# is not an integer (``StrictFloat`` takes an integer).
PosInt = Annotated[StrictInt, Field(ge=1, le=MAX_INT)]
Count = Annotated[StrictInt, Field(ge=0, le=MAX_INT)]
Coord = Annotated[StrictInt, Field(ge=-MAX_COORD, le=MAX_COORD)]
Cell = tuple[Coord, Coord]
def _printable_name(value: str) -> str:
    """Refuse control characters in a name: names go into terminal tables, Markdown,
    figures, Parquet columns and JSON keys (an escape sequence or a NUL in a UAS name
    reached the terminal and ``per_uas.md`` raw; a newline split a table row)."""
    for i, ch in enumerate(value):
        if not ch.isprintable():
            raise ValueError(f"contains the control character {ch!r} at position {i + 1}; "
                             "names are shown in tables, figures and files: use printable "
                             "characters")
    return value


NodeId = Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS),
                   AfterValidator(_printable_name)]
PathText = Annotated[str, Field(min_length=1, max_length=MAX_PATH_CHARS)]


class _Model(BaseModel):
    # allow_inf_nan=False: `.inf` / `.nan` in any float field is an error at its line.
    model_config = ConfigDict(
        extra="forbid", frozen=True, str_strip_whitespace=True, allow_inf_nan=False
    )


def _to_id(value: object) -> object:
    """Workstation / transition ids may be written as integers; they are strings inside."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return str(value)
    return value


#: Largest grid side accepted, cells (a 10000 x 10000 grid's maps take ~100 MB each).
MAX_CELLS_PER_AXIS = 10_000
#: Smallest cell edge, metres: a 1e-300 m cell made every run a "collision" (the 0.5 m
#: collision distance spans the whole grid) with path lengths of 1e-299 m.
MIN_CELL_SIZE_M = 1e-3


class GridSpec(_Model):
    """The workplace grid ``D = X × Y`` (Section III), optionally read from a map file.

    With ``map`` (a ROS map YAML or a Moving AI ``.map``, see
    :mod:`uascollab.workplace.maps`), ``n_x`` and ``n_y`` come from the map and may be
    omitted; ``cell_size`` defaults to the map's resolution. A relative path is relative
    to the scenario file's folder.
    """

    n_x: StrictInt = Field(ge=1, le=MAX_CELLS_PER_AXIS, description="cells along x")
    n_y: StrictInt = Field(ge=1, le=MAX_CELLS_PER_AXIS, description="cells along y")
    cell_size: StrictFloat = Field(1.0, ge=MIN_CELL_SIZE_M, le=1000.0,
                                   description="cell edge length, metres (1 mm .. 1 km)")
    map: PathText | None = Field(None, description="ROS map YAML or Moving AI .map file")

    @model_validator(mode="before")
    @classmethod
    def _from_map(cls, data: Any, info: ValidationInfo) -> Any:
        if not isinstance(data, dict) or data.get("map") is None:
            return data
        from uascollab.workplace.maps import grid_fields_from_map

        base = (info.context or {}).get("base_dir")
        return grid_fields_from_map(data, base)

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        out: dict[str, Any] = handler(self)
        if self.map is None:
            out.pop("map", None)
        else:  # the map gives the size: keep the document valid after a cell_size change
            out.pop("n_x", None)
            out.pop("n_y", None)
        return out


class Rectangle(_Model):
    """An axis-aligned block of obstacle cells, bounds inclusive (1-based cells)."""

    x_min: Coord
    y_min: Coord
    x_max: Coord
    y_max: Coord


class Disc(_Model):
    """A disc of obstacle cells: every cell whose centre lies within ``radius`` of ``centre``."""

    centre: tuple[StrictFloat, StrictFloat] = Field(description="1-based cell coordinates")
    radius: StrictFloat = Field(gt=0, description="cells")


class ObstacleSpec(_Model):
    """The obstacle set ``O``: single cells, rectangles and discs (their union)."""

    cells: tuple[Cell, ...] = ()
    rectangles: tuple[Rectangle, ...] = ()
    discs: tuple[Disc, ...] = ()


class Workstation(_Model):
    """A workstation: a place of the Petri net at a grid cell (Eq. 11)."""

    id: NodeId
    cell: Cell = Field(description="1-based [x, y]")
    reconstruction: bool = Field(False, description="cell not given by the paper")

    _id = field_validator("id", mode="before")(_to_id)


class ArcSpec(_Model):
    """A weighted arc ``(source, target)``; one end a place, the other a transition."""

    source: NodeId
    target: NodeId
    weight: PosInt = 1

    _src = field_validator("source", "target", mode="before")(_to_id)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, value: object) -> object:
        """Accept ``[source, target]`` or ``[source, target, weight]``."""
        if isinstance(value, list | tuple) and len(value) in (2, 3):
            keys = ("source", "target", "weight")
            return dict(zip(keys, value, strict=False))
        return value


class MarkingSpec(_Model):
    """Initial markings ``M_H`` and ``M_U``: place id -> number of co-workers."""

    human: dict[NodeId, Count] = Field(default_factory=dict)
    uas: dict[NodeId, Count] = Field(default_factory=dict)

    @field_validator("human", "uas", mode="before")
    @classmethod
    def _keys(cls, value: object) -> object:
        if isinstance(value, dict):
            return {_to_id(k): v for k, v in value.items()}
        return value


class PetriSpec(_Model):
    """The Petri net ``(P, T, E_H, E_U, W_H, W_U, M_H, M_U)`` of Section II.

    The places ``P`` are the workstations.
    """

    transitions: tuple[NodeId, ...]
    human_arcs: tuple[ArcSpec, ...] = ()
    uas_arcs: tuple[ArcSpec, ...] = ()
    marking: MarkingSpec

    _tr = field_validator("transitions", mode="before")(
        lambda v: [_to_id(x) for x in v] if isinstance(v, list | tuple) else v
    )


class PaperMotion(_Model):
    """The paper's walker: the A* path to the destination with a bounded random offset
    inside the MNS (Section IV-A)."""

    model: Literal["paper"] = "paper"
    distraction: StrictFloat = Field(DEFAULTS["walker"]["distraction"], ge=0, le=1,
                                     description="probability of an offset per step")
    mns_degree: StrictInt = Field(
        DEFAULTS["walker"]["mns_degree"], ge=0, le=MAX_INT,
        description="MNS degree of the walker's offsets (Eq. 14), cells; the estimator's "
        "is perception.d")


class RecordedMotion(_Model):
    """Replay of one pedestrian from an ETH/UCY-format file, mapped onto the grid.

    ``file`` has its environment variables expanded; a relative path is relative to the
    scenario file's folder, as ``grid.map`` (an old scenario's file found only in the
    current folder is read from there, with a :class:`ScenarioFormatWarning`). The
    placed track must start in the start workstation's cell (``offset`` moves it within
    that cell), and a ``destination`` must be the workstation nearest to where the
    recording ends (:mod:`uascollab.scenario.checks`; ``docs/humans.md``).
    """

    model: Literal["recorded"] = "recorded"
    file: PathText
    pedestrian: Annotated[StrictInt, Field(ge=-MAX_INT, le=MAX_INT)]
    offset: tuple[StrictFloat, StrictFloat] = Field(
        (0.0, 0.0), description="metres from the start workstation's centre to the first "
        "recorded position, within that cell")
    fps: StrictFloat | StrictInt = Field(
        ETH_UCY_FPS, ge=FPS_RANGE[0], le=FPS_RANGE[1],
        description="frame rate of the file's frame numbers, frames/s (ETH/UCY: 25, "
        "frames stepping by 10, 0.4 s)")

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # the default rate is left out: a scenario written before ``fps`` existed keeps
        # its document, and so its ``scenario_sha256``
        out: dict[str, Any] = handler(self)
        if out.get("fps") == ETH_UCY_FPS:
            out.pop("fps")
        return out

    @field_validator("file")
    @classmethod
    def _beside_the_scenario(cls, value: str, info: ValidationInfo) -> str:
        # Relative to the scenario file's folder, as grid.map (it was the current folder).
        from pydantic_core import PydanticCustomError

        from uascollab.humans.recordings import scenario_recording_path

        try:
            return scenario_recording_path(value, (info.context or {}).get("base_dir"))
        except PydanticCustomError:
            raise
        except (OSError, ValueError) as exc:  # a NUL, a name too long for the system
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise PydanticCustomError("recording_file", "{message}", {
                "message": f"not usable as a file name: {reason}"}) from None


class SocialForceMotion(_Model):
    """Social-force walkers (pysocialforce, the ``social`` extra) along the A* path."""

    model: Literal["social_force"] = "social_force"
    speed: StrictFloat | None = Field(
        None, gt=0, le=MAX_HUMAN_SPEED_M_S,
        description="desired speed, m/s (<= 10); default cell_size / dt (one cell a step)"
    )
    speed_std: StrictFloat = Field(0.0, ge=0, le=MAX_HUMAN_SPEED_M_S,
                                   description="per-leg speed spread, m/s (<= 10)")


#: The motion blocks the schema knows field by field; any other ``model`` names a motion
#: model registered with :func:`uascollab.humans.register_human_motion`.
BUILTIN_MOTIONS = ("paper", "recorded", "social_force")


class RegisteredMotion(_Model):
    """A motion model registered from outside the package
    (:func:`uascollab.humans.register_human_motion` or the entry-point group
    ``uascollab.human_motions``), with the options its factory reads.

    In a scenario: ``motion: {model: my-walker, options: {speed: 1.2}}``. The factory
    gets these blocks as its ``specs`` (``spec.model``, ``spec.options``).
    """

    model: Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS)]
    options: dict[str, Any] = Field(
        default_factory=dict, description="the registered model's own options")

    _plain = field_validator("options")(plain_options)

    @field_validator("model", mode="before")
    @classmethod
    def _no_spaces(cls, value: object) -> object:
        if isinstance(value, str) and value != value.strip():
            # " paper" read as "paper" would be reported as an unknown built-in name
            raise ValueError(f"a motion model's name has no spaces around it, got {value!r}")
        return value

    @field_validator("model")
    @classmethod
    def _registered(cls, value: str) -> str:
        from uascollab.humans.registry import human_motion_names
        from uascollab.registry import check_registered, unknown_name_message

        names = human_motion_names()
        if value in BUILTIN_MOTIONS:  # a built-in model has a block of its own, not this one
            raise ValueError(unknown_name_message("human motion model", value, names))
        return check_registered(value, "human motion model", names)


def _motion_tag(value: object) -> str | None:
    """The union member of a motion block: its built-in model, else ``"registered"``
    (``None``, an error, for a block that is not a mapping)."""
    if isinstance(value, dict):
        model = value.get("model", "paper")
    elif isinstance(value, BaseModel):
        model = getattr(value, "model", None)
    else:
        return None
    return model if model in BUILTIN_MOTIONS else "registered"


MotionSpec = Annotated[
    Annotated[PaperMotion, Tag("paper")]
    | Annotated[RecordedMotion, Tag("recorded")]
    | Annotated[SocialForceMotion, Tag("social_force")]
    | Annotated[RegisteredMotion, Tag("registered")],
    Discriminator(_motion_tag, custom_error_type="motion_type",
                  custom_error_message="a motion block is a mapping, e.g. {model: paper}"),
]


class Human(_Model):
    """A human co-worker: start workstation, true destination and motion model."""

    name: NodeId
    start: NodeId
    destination: NodeId | None = Field(
        None, description="true next workstation; None: drawn from R_H(start) with the seed"
    )
    departure_step: Count = Field(0, description="discrete step at which the human departs")
    dwell_steps: Count = Field(
        20, description="steps spent at a workstation before moving on"
    )
    motion: MotionSpec = Field(default_factory=lambda: PaperMotion())

    _ids = field_validator("start", "destination", "name", mode="before")(_to_id)

    @field_validator("motion", mode="before")
    @classmethod
    def _default_model(cls, value: object) -> object:
        """A motion block without ``model`` is the paper's walker."""
        if isinstance(value, dict) and "model" not in value:
            if "options" in value:  # it was reported as "motion.options: unknown key"
                raise ValueError("motion.options are a registered model's: name the model "
                                 "(motion: {model: NAME, options: {...}})")
            return {"model": "paper", **value}
        return value


#: The vehicle block is :class:`uascollab.vehicle.config.VehicleConfig` (model, params,
#: aero, wind; the old ``{mass, inertia}`` still loads); the controller block is
#: :class:`uascollab.control.config.ControllerConfig`.
VehicleSpec = VehicleConfig


class UASSpec(_Model):
    """The UAS: start and goal workstation, flight altitude and vehicle."""

    start: NodeId
    goal: NodeId
    z0: StrictFloat = Field(1.0, gt=0, le=1000.0, description="flight altitude, metres")
    vehicle: VehicleConfig = Field(default_factory=lambda: VehicleConfig())
    controller: ControllerConfig = Field(default_factory=lambda: ControllerConfig())
    control_rate_hz: StrictFloat = Field(
        100.0, gt=0, le=MAX_CONTROL_RATE_HZ,
        description="tracking controller rate, Hz (<= 10000; at least 10 ticks per step: "
        "control_rate_hz * clock.dt >= 10)")

    _ids = field_validator("start", "goal", mode="before")(_to_id)


class FleetVehicleSpec(UASSpec):
    """One UAS of a fleet (``uas:`` written as a list): a name, the single UAS's fields,
    an optional priority and a departure step."""

    name: NodeId
    priority: Annotated[StrictInt, Field(ge=-MAX_INT, le=MAX_INT)] | None = Field(
        None, description="explicit priority (smaller is higher), used by the 'fixed' rule"
    )
    departure_step: StrictInt = Field(0, ge=0, le=MAX_INT,
                                      description="first step at which the UAS may take off")

    _name = field_validator("name", mode="before")(_to_id)

    def single(self) -> UASSpec:
        """The vehicle's fields as a single-UAS block (name, priority, departure dropped)."""
        keep = set(UASSpec.model_fields)
        return UASSpec.model_validate({k: v for k, v in self.model_dump().items() if k in keep})


#: Fields of a fleet vehicle that a single-UAS block does not have.
FLEET_ONLY_KEYS = ("name", "priority", "departure_step")


def split_fleet_document(doc: dict[str, Any]) -> dict[str, Any]:
    """A document whose ``uas`` is a list: the list goes to ``fleet`` and ``uas`` becomes
    the first vehicle without its fleet-only keys (the single-UAS code reads it)."""
    uas = doc.get("uas")
    if not isinstance(uas, list | tuple):
        return doc
    new = dict(doc)
    if "fleet" in doc:
        raise ValueError("write the vehicles as a list under 'uas', not also under 'fleet'")
    if not uas:  # refused by Scenario's uas validator, which names the field and its line
        return doc
    new["fleet"] = list(uas)
    first = uas[0]
    new["uas"] = ({k: v for k, v in first.items() if k not in FLEET_ONLY_KEYS}
                  if isinstance(first, dict) else first)
    return new


def upgrade_document(doc: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """Rewrite an old-format document (one ``planner:`` block of four stages) into the
    stage blocks; returns the new document and the keys moved (``"planner.dt ->
    clock.dt"``), empty when the document is already new.

    The old ``planner.d`` drove both the estimator and the simulated walkers: it becomes
    ``perception.d`` and the ``mns_degree`` of every paper walker. An old key wins over
    the same setting in the new block (so ``apply_overrides(s, {"planner.dt": 2.0})``
    still sets ``clock.dt``, with the warning).
    """
    planner = doc.get("planner")
    if not isinstance(planner, dict):
        return doc, []
    old = [k for k in planner if k in MOVED_PLANNER_KEYS]
    if not old:
        return doc, []
    new = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    rest = {k: v for k, v in planner.items() if k not in MOVED_PLANNER_KEYS}
    moved = []
    for key in old:
        block, field = MOVED_PLANNER_KEYS[key].split(".")
        target = new.setdefault(block, {})
        if not isinstance(target, dict):
            continue
        target[field] = planner[key]
        moved.append(f"planner.{key} -> {block}.{field}")
    new["planner"] = rest
    if "d" in planner and isinstance(doc.get("humans"), list | tuple):
        humans = []
        for h in doc["humans"]:
            if isinstance(h, dict):
                h = dict(h)
                m = h.get("motion", {})
                if isinstance(m, dict) and m.get("model", "paper") == "paper":
                    h["motion"] = {**m, "mns_degree": planner["d"]}
            humans.append(h)
        new["humans"] = humans
    return new, moved


class ScenarioFormatWarning(FutureWarning):
    """A scenario document uses a deprecated layout (it still loads)."""


class Scenario(_Model):
    """A complete scenario: grid, obstacles, workstations, Petri net, humans, UAS, and
    the stage blocks ``clock``, ``perception``, ``planner``, ``safety``."""

    name: Annotated[str, AfterValidator(_printable_name)] = Field(
        "unnamed", max_length=MAX_NAME_CHARS)
    description: str = Field("", max_length=MAX_TEXT_CHARS)
    seed: StrictInt = Field(0, ge=0, le=MAX_RUN_SEED,
                           description="seed of every random draw (an int64)")
    grid: GridSpec
    obstacles: ObstacleSpec = Field(default_factory=lambda: ObstacleSpec())
    workstations: tuple[Workstation, ...] = Field(min_length=1)
    petri: PetriSpec
    humans: tuple[Human, ...] = ()
    uas: UASSpec
    fleet: tuple[FleetVehicleSpec, ...] = Field(
        (), description="the vehicles when 'uas' is written as a list (uas is then the first)")
    fidelity: Fidelity = Field(
        "corrected", description="'corrected' (default): the library's departures from the "
        "printed equations; 'paper': the printed equations (docs/simulation.md)")
    clock: ClockConfig = Field(default_factory=lambda: ClockConfig())
    perception: PerceptionConfig = Field(default_factory=lambda: PerceptionConfig())
    planner: PlannerConfig = Field(default_factory=lambda: PlannerConfig())
    safety: SafetyConfig = Field(default_factory=lambda: SafetyConfig())

    @model_validator(mode="before")
    @classmethod
    def _upgrade(cls, value: object) -> object:
        """Old-format documents (one ``planner:`` block) load, with one warning; a
        ``uas`` list is a fleet (:func:`split_fleet_document`)."""
        if not isinstance(value, dict):
            return value
        value = split_fleet_document(value)
        new, moved = upgrade_document(value)
        if moved:
            warnings.warn(
                "deprecated scenario layout: the planner block's stage keys moved ("
                + "; ".join(moved) + "); rewrite the file with 'uascollab scenario "
                "upgrade FILE'", ScenarioFormatWarning, stacklevel=2,
            )
        return new

    @field_validator("uas", mode="before")
    @classmethod
    def _not_an_empty_fleet(cls, value: object) -> object:
        if isinstance(value, list | tuple) and not value:
            raise ValueError("an empty list: a fleet needs at least one vehicle")
        return value

    @property
    def vehicles(self) -> tuple[FleetVehicleSpec, ...]:
        """Every UAS: the fleet, or the single ``uas`` as a fleet of one named ``uas``."""
        if self.fleet:
            return self.fleet
        # the validated blocks as they are (dict(model), not a dump): a dump drops the
        # vehicle's internal legacy_block flag, and a revalidated old {mass, inertia}
        # block then failed the rotor-lift rule it is exempt from
        return (FleetVehicleSpec.model_validate({**dict(self.uas), "name": "uas"}),)

    @property
    def is_fleet(self) -> bool:
        """``uas`` was written as a list."""
        return bool(self.fleet)

    @property
    def switches(self) -> dict[str, Any]:
        """Every fidelity switch's value (the preset's unless a block sets it)."""
        return resolve_fidelity(self.fidelity, self.perception, self.safety)

    # Convenience constructors of the library objects (see uascollab.scenario.build).
    def build_grid(self) -> Grid:
        """The workplace grid with its obstacle map."""
        from uascollab.scenario.build import build_grid

        return build_grid(self)

    def petri_net(self) -> PetriNet:
        """The scenario's Petri net (places = workstation ids)."""
        from uascollab.scenario.build import build_petri_net

        return build_petri_net(self)

    def cell(self, workstation: str | int) -> tuple[int, int]:
        """0-based cell of a workstation."""
        from uascollab.errors import ScenarioError

        for w in self.workstations:
            if w.id == str(workstation):
                return (w.cell[0] - 1, w.cell[1] - 1)
        raise ScenarioError([f"no workstation with id {workstation!r}"])
