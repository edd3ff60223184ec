"""The scenario document: a pydantic v2 schema of a whole problem.

Cells in a scenario file are the paper's **1-based** ``[x, y]`` (``X = {1..n_x}``);
:meth:`Scenario.cell` converts a workstation to the library's 0-based cell. Unknown keys
are errors everywhere (``extra="forbid"``). Cross-field checks (workstations on the grid
and off obstacles, arcs naming known nodes, reachability, ...) live in
:mod:`uascollab.scenario.checks`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

if TYPE_CHECKING:
    from uascollab.petri import PetriNet
    from uascollab.workplace import Grid

PosInt = Annotated[int, Field(ge=1)]
Cell = tuple[int, int]
NodeId = Annotated[str, Field(min_length=1)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, str_strip_whitespace=True)


def _to_id(value: object) -> object:
    """Workstation / transition ids may be written as integers; they are strings inside."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return str(value)
    return value


#: Largest grid side accepted, cells (a 10000 x 10000 grid's maps take ~100 MB each).
MAX_CELLS_PER_AXIS = 10_000


class GridSpec(_Model):
    """The workplace grid ``D = X × Y`` (Section III)."""

    n_x: int = Field(ge=1, le=MAX_CELLS_PER_AXIS, description="cells along x")
    n_y: int = Field(ge=1, le=MAX_CELLS_PER_AXIS, description="cells along y")
    cell_size: float = Field(1.0, gt=0, description="cell edge length, metres")


class Rectangle(_Model):
    """An axis-aligned block of obstacle cells, bounds inclusive (1-based cells)."""

    x_min: int
    y_min: int
    x_max: int
    y_max: int


class Disc(_Model):
    """A disc of obstacle cells: every cell whose centre lies within ``radius`` of ``centre``."""

    centre: tuple[float, float] = Field(description="1-based cell coordinates")
    radius: float = Field(gt=0, description="cells")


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


class Arc(_Model):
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


class Marking(_Model):
    """Initial markings ``M_H`` and ``M_U``: place id -> number of co-workers."""

    human: dict[NodeId, Annotated[int, Field(ge=0)]] = Field(default_factory=dict)
    uas: dict[NodeId, Annotated[int, Field(ge=0)]] = Field(default_factory=dict)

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
    human_arcs: tuple[Arc, ...] = ()
    uas_arcs: tuple[Arc, ...] = ()
    marking: Marking

    _tr = field_validator("transitions", mode="before")(
        lambda v: [_to_id(x) for x in v] if isinstance(v, list | tuple) else v
    )


class PaperMotion(_Model):
    """The paper's walker: the A* path to the destination with a bounded random offset
    inside the MNS (Section IV-A)."""

    model: Literal["paper"] = "paper"
    distraction: float = Field(0.2, ge=0, le=1, description="probability of an offset per step")


class RecordedMotion(_Model):
    """Replay of one pedestrian from an ETH/UCY-format file, mapped onto the grid."""

    model: Literal["recorded"] = "recorded"
    file: str
    pedestrian: int
    offset: tuple[float, float] = Field((0.0, 0.0), description="metres added after loading")


class SocialForceMotion(_Model):
    """Social-force walkers (pysocialforce, the ``social`` extra) along the A* path."""

    model: Literal["social_force"] = "social_force"
    speed: float | None = Field(
        None, gt=0, description="desired speed, m/s; default cell_size / dt (one cell a step)"
    )
    speed_std: float = Field(0.0, ge=0, description="per-leg speed spread, m/s")


class Human(_Model):
    """A human co-worker: start workstation, true destination and motion model."""

    name: NodeId
    start: NodeId
    destination: NodeId | None = Field(
        None, description="true next workstation; None: drawn from R_H(start) with the seed"
    )
    departure_step: int = Field(0, ge=0, description="discrete step at which the human departs")
    dwell_steps: int = Field(
        20, ge=0, description="steps spent at a workstation before moving on"
    )
    motion: PaperMotion | RecordedMotion | SocialForceMotion = Field(
        default_factory=lambda: PaperMotion(), discriminator="model"
    )

    _ids = field_validator("start", "destination", "name", mode="before")(_to_id)

    @field_validator("motion", mode="before")
    @classmethod
    def _default_model(cls, value: object) -> object:
        """A motion block without ``model`` is the paper's walker."""
        if isinstance(value, dict) and "model" not in value:
            return {"model": "paper", **value}
        return value


class VehicleSpec(_Model):
    """Quadcopter mass and principal inertia; defaults: the Crazyflie 2.0 (RotorPy's values)."""

    mass: float = Field(0.03, gt=0, description="kg")
    inertia: tuple[float, float, float] = Field(
        (1.43e-5, 1.43e-5, 2.89e-5), description="principal moments Ixx, Iyy, Izz, kg m^2"
    )

    @field_validator("inertia")
    @classmethod
    def _positive(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if min(value) <= 0:
            raise ValueError(f"inertia moments must be positive, got {list(value)}")
        return value


class UASSpec(_Model):
    """The UAS: start and goal workstation, flight altitude and vehicle."""

    start: NodeId
    goal: NodeId
    z0: float = Field(1.0, gt=0, description="flight altitude, metres")
    vehicle: VehicleSpec = Field(default_factory=lambda: VehicleSpec())
    control_rate_hz: float = Field(100.0, gt=0, description="tracking controller rate, Hz")

    _ids = field_validator("start", "goal", mode="before")(_to_id)


class PlannerSpec(_Model):
    """Planner and perception parameters (Sections IV-A to IV-C)."""

    n_tau: int = Field(
        20, ge=2, description="horizon length n_τ = |K| (>= 2: the last layer is absorbing)"
    )
    gamma: float = Field(0.95, ge=0, lt=1, description="discount factor γ")
    c0: float = Field(50.0, gt=0, description="weight of the human occupancy heat map (Eq. 22)")
    c_g: float = Field(-100.0, lt=0, description="cost at the goal cell (Eq. 23), c_g << 0")
    c_obs: float = Field(1000.0, gt=0, description="cost at obstacle cells (Eq. 23), c_obs >> 0")
    d: int = Field(1, ge=0, description="MNS degree (Eq. 14)")
    n_p: PosInt = Field(10, description="distraction window n_p, steps (Eq. 15)")
    N_p: PosInt = Field(5, description="intention window N_p, steps (Eq. 17)")
    dt: float = Field(5.0, gt=0, description="Δt, seconds per discrete step")
    region_margin: int = Field(5, ge=0, description="cells added around the start-goal box")
    full_state_set: bool = Field(False, description="use S = (D \\ O) × K instead of S_{i,g}")
    max_steps: PosInt = Field(200, description="step budget of a run")
    intention_model: Literal["paper", "nearest", "boltzmann"] = "paper"
    rule5_supervisor: Literal["current", "synthesized", "off"] = Field(
        "current",
        description="'current': the UAS may not enter a workstation while that breaks Rule 5 "
        "now; 'synthesized': the UAS-only supervisor of the Petri net (humans "
        "uncontrollable), which also holds it while humans could still break Rule 5 later; "
        "'off': no Rule-5 supervisor (to measure what it prevents)",
    )
    mns_shield: bool = Field(
        True,
        description="never enter a cell a human may occupy at the next step (an addition to "
        "the paper; the astar baseline ignores it)",
    )
    slip: float = Field(0.1, ge=0, lt=1, description="slip probability (stochastic-mdp baseline)")


class SafetySpec(_Model):
    """The safety layer against humans who do not move as predicted (an addition to the
    paper; see :mod:`uascollab.sim.safety`)."""

    mode: Literal["paper", "reachable"] = Field(
        "paper",
        description="'paper': the paper's prediction (and the MNS shield if planner."
        "mns_shield); 'reachable': also the humans' short-horizon reachable sets in the "
        "cost and a shield on them that lets the UAS back away",
    )
    v_max: float = Field(2.5, gt=0, description="cap of a human's speed bound, m/s")
    v_floor: float | None = Field(
        None, gt=0, description="speed bound of a walking human before its motion is "
        "seen, m/s; default (1 + 2 planner.d) cells per step"
    )
    gain: float = Field(1.2, ge=1, description="factor on the largest observed speed")
    horizon: int = Field(3, ge=0, description="steps of reachable sets in the cost")
    window: int = Field(5, ge=1, description="steps of observed speeds remembered")
    margin_m: float = Field(
        0.3, ge=0, description="clearance kept beyond the 0.5-m collision distance, m"
    )
    trust_model: bool = Field(
        True, description="keep the paper's prediction for humans seen inside it (their "
        "reachable sets only once they leave it); false: reachable sets for every human"
    )


class Scenario(_Model):
    """A complete scenario: grid, obstacles, workstations, Petri net, humans, UAS, planner."""

    name: str = "unnamed"
    description: str = ""
    seed: int = Field(0, ge=0)
    grid: GridSpec
    obstacles: ObstacleSpec = Field(default_factory=lambda: ObstacleSpec())
    workstations: tuple[Workstation, ...] = Field(min_length=1)
    petri: PetriSpec
    humans: tuple[Human, ...] = ()
    uas: UASSpec
    planner: PlannerSpec = Field(default_factory=lambda: PlannerSpec())
    safety: SafetySpec = Field(default_factory=lambda: SafetySpec())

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
