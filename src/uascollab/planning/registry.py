"""The planner registry: a name in a scenario or on the command line -> a planner.

Built in: ``"mdp"`` (the paper's MDP, :class:`~uascollab.planning.MDPPlanner`),
``"astar"``, ``"tdastar"`` and ``"stochastic-mdp"`` (the baselines of
:mod:`uascollab.planning.baselines`). Register your own with :func:`register_planner`,
or from another package through the entry-point group ``uascollab.planners``::

    [project.entry-points."uascollab.planners"]
    greedy = "mypkg.planners:GreedyPlanner"

A factory is called as ``factory(grid, start, goal, params)`` and returns an object with
the :class:`~uascollab.planning.Planner` interface.

>>> from uascollab.workplace import Grid
>>> "mdp" in planner_names()
True
>>> p = make_planner("astar", Grid(4, 3), (0, 0), (3, 2))
>>> p.uses_mns_shield
False
"""

from __future__ import annotations

from uascollab.errors import PlanningError
from uascollab.planning.baselines import AStarPlanner, StochasticMDPPlanner, TDAStarPlanner
from uascollab.planning.planner import Cell, MDPPlanner, Planner, PlannerParams
from uascollab.registry import Factory, Registry
from uascollab.workplace.grid import Grid


def _is_planner(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "plan", None))


#: Every planner by name (entry-point group ``uascollab.planners``).
PLANNER_REGISTRY: Registry[Planner] = Registry(
    "planner", "uascollab.planners", is_instance=_is_planner, error=PlanningError
)
PLANNER_REGISTRY.builtin("mdp", MDPPlanner)
PLANNER_REGISTRY.builtin("astar", AStarPlanner)
PLANNER_REGISTRY.builtin("tdastar", TDAStarPlanner)
PLANNER_REGISTRY.builtin("stochastic-mdp", StochasticMDPPlanner)


def register_planner(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(grid, start, goal, params)`` available as planner ``name``.

    Parameters
    ----------
    name : str
        The name a scenario's ``--planner`` or ``simulate(planner=...)`` uses.
    factory : callable
        Usually a class with the :class:`~uascollab.planning.Planner` interface.
    replace : bool
        Allow replacing a name already registered (never a built-in one).

    Raises
    ------
    RegistryError
        If the name is taken (and ``replace`` is false) or the factory not callable.
    """
    PLANNER_REGISTRY.register(name, factory, replace=replace)


def planner_names() -> tuple[str, ...]:
    """The registered planner names, built-in first (CLI choices)."""
    return PLANNER_REGISTRY.names()


def make_planner(
    name: str | Factory | Planner,
    grid: Grid,
    start: Cell,
    goal: Cell,
    params: PlannerParams | None = None,
) -> Planner:
    """Build a planner from a name, a factory (class) or return a planner instance.

    Raises
    ------
    PlanningError
        For an unknown name (the message lists the choices), an invalid cell or an
        unreachable goal.
    PartTypeError
        If the object built has no ``plan`` method.
    """
    return PLANNER_REGISTRY.build(name, "plan", grid, start, goal, params)


def planner_name(planner: object) -> str:
    """The registered name of a planner (instance or factory), else its class name."""
    if isinstance(planner, str):
        return planner
    name = PLANNER_REGISTRY.name_of(planner)
    if name is not None:
        return name
    cls = planner if isinstance(planner, type) else type(planner)
    return str(getattr(cls, "__name__", repr(planner)))


def uses_mns_shield(planner: object) -> bool:
    """The planner's ``uses_mns_shield`` trait (default ``True``): whether the MNS shield
    filters its moves. The A* baseline ignores the humans, shield included."""
    return bool(getattr(planner, "uses_mns_shield", True))
