"""Receding-horizon planning (Algorithm 2 with the fix of docs/paper-readings.md, Eq. 26).

At every step ``k`` the caller hands in the perception's predicted occupancy ``heat``
(and, optionally, the cells a Rule-5 supervisor forbids to enter); the planner rebuilds
the cost (Eq. 23), solves the MDP once (Eq. 24, inside the loop: Algorithm 2's
misplaced ``end for`` fixed) and returns the first action ``a*(k) = π(r̄_U(k), 1)``. The
object holds no simulator state: a real UAS can drive it with its own observations.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from uascollab.config import DEFAULTS
from uascollab.errors import PlanningError
from uascollab.planning import _kernels
from uascollab.planning.cost import CostModel
from uascollab.planning.solve import _q_values, check_gamma, solve_values
from uascollab.planning.states import StateRegion, state_region
from uascollab.planning.transitions import STAY, allowed_moves
from uascollab.resources import check_memory, planner_bytes
from uascollab.workplace.grid import ACTION_DELTAS, ACTIONS, Grid

Cell = tuple[int, int]
HeatFn = Callable[[int, Cell], "NDArray[np.floating] | None"]
BlockedFn = Callable[[int, Cell], "NDArray[np.bool_] | None"]


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of the MDP planner and its baselines.

    The defaults are the scenario's (:data:`uascollab.config.DEFAULTS`).

    Attributes
    ----------
    n_tau : int
        Horizon layers ``n_τ = |K|`` (>= 2), steps.
    gamma : float
        Discount factor in [0, 1) (docs/paper-readings.md, Eq. 24).
    c0 : float
        Weight of the occupancy heat map (Eq. 22), cost per unit occupancy.
    c_g : float
        Cost at the goal cell (``c_g ≪ 0``, Eq. 23).
    c_obs : float
        Cost at obstacle cells (``c_obs ≫ 0``, Eq. 23).
    region : {"box", "full"}
        State set ``S_{i,g}``: the start-goal rectangle grown by ``region_margin`` cells
        (grown further if the goal is not reachable), or the whole of ``D \\ O``.
    region_margin : int
        Margin of the ``"box"`` region, cells.
    dtype : {"float64", "float32"}
        Floating type of the cost and values.
    backend : {"auto", "numpy", "numba"}
        Backward-induction implementation (``"auto"``: numba when installed).
    slip : float
        Slip probability of the ``"stochastic-mdp"`` baseline, in [0, 1].
    """

    n_tau: int = DEFAULTS["planner"]["n_tau"]
    gamma: float = DEFAULTS["planner"]["gamma"]
    c0: float = DEFAULTS["planner"]["c0"]
    c_g: float = DEFAULTS["planner"]["c_g"]
    c_obs: float = DEFAULTS["planner"]["c_obs"]
    region: Literal["box", "full"] = "full" if DEFAULTS["planner"]["full_state_set"] else "box"
    region_margin: int = DEFAULTS["planner"]["region_margin"]
    dtype: Literal["float64", "float32"] = "float64"
    backend: Literal["auto", "numpy", "numba"] = "auto"
    slip: float = DEFAULTS["planner"]["slip"]

    def __post_init__(self) -> None:
        for name in ("n_tau", "region_margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise PlanningError(f"{name} must be an integer, got {v!r}")
        for name in ("gamma", "c0", "c_g", "c_obs", "slip"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise PlanningError(f"{name} must be a number, got {v!r}")
        if int(self.n_tau) < 2:
            raise PlanningError(f"n_tau must be >= 2, got {self.n_tau}")
        check_gamma(self.gamma)
        if self.dtype not in ("float64", "float32"):
            raise PlanningError(f"dtype must be 'float64' or 'float32', got {self.dtype!r}")
        if self.region not in ("box", "full"):
            raise PlanningError(f"region must be 'box' or 'full', got {self.region!r}")
        if int(self.region_margin) < 0:
            raise PlanningError(f"region_margin must be >= 0, got {self.region_margin}")
        if self.backend not in ("auto", "numpy", "numba"):
            raise PlanningError(f"backend must be auto, numpy or numba, got {self.backend!r}")
        if not 0.0 <= float(self.slip) <= 1.0:
            raise PlanningError(f"slip must lie in [0, 1], got {self.slip}")
        for name in ("c0", "c_g", "c_obs"):
            if not np.isfinite(getattr(self, name)):
                raise PlanningError(f"{name} must be finite, got {getattr(self, name)}")
        # the cost weights' rules are the scenario schema's (uascollab.config.
        # PlannerConfig: signs and magnitudes), asked of it, not written again: a negative
        # c0 rewards standing where humans are, a positive c_g makes the goal a cost
        from pydantic import ValidationError

        from uascollab.config import PlannerConfig

        try:
            PlannerConfig(c0=float(self.c0), c_g=float(self.c_g), c_obs=float(self.c_obs))
        except ValidationError as exc:
            err = exc.errors(include_url=False)[0]
            name = str(err["loc"][0])
            raise PlanningError(f"{name} must be as in a scenario's planner.{name}: "
                                f"{err['msg']}, got {getattr(self, name)}") from None


@dataclass(frozen=True)
class PlanStep:
    """One receding-horizon decision.

    Attributes
    ----------
    k : int
        Discrete time step the decision is for.
    action : int
        Index into :data:`~uascollab.workplace.grid.ACTIONS` (0..8).
    action_name : str
        ``"E"`` ... ``"O"``.
    next_cell : tuple of int
        Cell reached by the action (grid coordinates, 0-based).
    cost_ms, solve_ms : float
        Wall time of the cost build and of the solve, milliseconds.
    value : float
        The planner's optimal cost at ``(uas_cell, τ = 1)`` (for A*: remaining length).
    held : bool
        ``True`` when ``blocked`` changed the choice.
    free_cell : tuple of int or None
        The cell the planner would have entered without ``blocked`` (tells which
        supervisor held the UAS); ``None`` if the planner does not say.
    """

    k: int
    action: int
    action_name: str
    next_cell: Cell
    cost_ms: float
    solve_ms: float
    value: float
    held: bool
    free_cell: Cell | None = None


# eq=False, as every result holding arrays: the generated == compared the arrays
# element-wise and raised numpy's 'truth value of an array is ambiguous'
@dataclass(frozen=True, eq=False)
class RunResult:
    """A planner-only run driven by :meth:`BasePlanner.run`.

    Attributes
    ----------
    status : {"reached_goal", "step_budget_exhausted"}
    cells : ndarray of int64, shape (n_steps + 1, 2)
        Visited cells, start first.
    steps : list of PlanStep
    """

    status: Literal["reached_goal", "step_budget_exhausted"]
    cells: NDArray[np.int64]
    steps: list[PlanStep] = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        """Number of decisions taken."""
        return len(self.steps)


@runtime_checkable
class Planner(Protocol):
    """What the closed loop needs from a planner (register one with
    :func:`~uascollab.planning.register_planner`).

    Attributes
    ----------
    goal : tuple of int
        The 0-based goal cell.
    uses_mns_shield : bool
        Whether the MNS shield filters this planner's moves (``False`` for a planner
        that ignores the humans, like the A* baseline).

    Examples
    --------
    A planner that always stays (a factory is called as ``(grid, start, goal, params)``):

    >>> from uascollab.workplace import ACTIONS
    >>> class Stay:
    ...     uses_mns_shield = True
    ...     def __init__(self, grid, start, goal, params=None):
    ...         self.goal = goal
    ...     def plan(self, k, uas_cell, heat, blocked=None):
    ...         c = (int(uas_cell[0]), int(uas_cell[1]))
    ...         return PlanStep(k, 8, ACTIONS[8], c, 0.0, 0.0, 0.0, False)
    >>> Stay(None, (0, 0), (3, 3)).plan(0, (1, 1), None).action_name
    'O'
    """

    goal: Cell
    uses_mns_shield: bool

    def plan(
        self,
        k: int,
        uas_cell: Cell,
        heat: NDArray[np.floating] | None,
        blocked: NDArray[np.bool_] | None = None,
    ) -> PlanStep:
        """The action at step ``k`` from ``uas_cell``.

        Parameters
        ----------
        k : int
            Discrete step.
        uas_cell : tuple of int
            The UAS's 0-based cell ``r̄_U(k)``.
        heat : ndarray, shape (n_tau, n_x, n_y), or None
            Predicted human occupancy, layer ``t`` for time ``k + t`` (Eq. 22).
        blocked : ndarray of bool, shape (n_x, n_y), optional
            Cells the supervisors forbid entering at this step.
        """
        ...


def _cell(c: Cell, what: str = "cell") -> Cell:
    """``c`` as a cell of two integers, or a :class:`PlanningError` naming ``what``.

    A float, a bool or a third coordinate is refused: ``int()`` quietly planned from
    cell ``(0, 0)`` for ``(0.5, 0)``.
    """
    try:
        values = tuple(c)
    except TypeError:
        values = ()
    if len(values) != 2 or any(isinstance(v, bool | np.bool_)
                               or not isinstance(v, int | np.integer) for v in values):
        raise PlanningError(f"{what} must be a cell of two integers (ix, iy), got {c!r}")
    return (int(values[0]), int(values[1]))


def choose(
    q: NDArray[np.float64], next_cells: list[Cell], blocked: NDArray[np.bool_] | None
) -> tuple[int, bool]:
    """Argmin of ``q`` (ties: first in ACTIONS order) avoiding ``blocked`` cells.

    Moves whose target is blocked are excluded. ``O`` (or a move that stays) remains,
    unless the current cell is blocked too and a move to an unblocked cell exists.

    A chosen action that stays where the UAS is (a move that is not allowed: into an
    obstacle, off the state set, cutting a corner; it maps to the current cell and ties
    with ``O``) is reported as ``O``: the action then always agrees with its next cell
    (an audit: ``NE`` named with ``next_cell`` the current cell, which a gym agent then
    flew as an illegal move).

    Returns
    -------
    action : int
    held : bool
        Whether the exclusion changed the action.
    """
    here = next_cells[STAY]

    def named(a: int) -> int:
        return STAY if next_cells[a] == here else a

    free_choice = named(int(np.argmin(q)))
    if blocked is None:
        return free_choice, False
    qq = q.copy()
    for a, c in enumerate(next_cells):
        if a != STAY and c != here and blocked[c]:
            qq[a] = np.inf
    leaving = [a for a, c in enumerate(next_cells) if c != here]  # real moves only: an
    # action that is not allowed maps back to the current cell and is no way out
    if blocked[here] and any(np.isfinite(qq[a]) for a in leaving):
        # Staying is itself unsafe and a safe move exists: leave.
        qq[[a for a, c in enumerate(next_cells) if c == here]] = np.inf
    a = named(int(np.argmin(qq)))  # every move excluded: hover (O is always allowed)
    return a, a != free_choice


class BasePlanner:
    """Shared driving loop (:meth:`run`) and argument checks."""

    #: The MNS shield filters this planner's moves (see :class:`Planner`).
    uses_mns_shield: bool = True
    grid: Grid
    start: Cell
    goal: Cell
    params: PlannerParams

    def plan(
        self,
        k: int,
        uas_cell: Cell,
        heat: NDArray[np.floating] | None,
        blocked: NDArray[np.bool_] | None = None,
    ) -> PlanStep:  # pragma: no cover - abstract
        raise NotImplementedError

    def _check_blocked(self, blocked: NDArray[np.bool_] | None) -> NDArray[np.bool_] | None:
        if blocked is None:
            return None
        b = np.asarray(blocked)
        if b.shape != self.grid.shape or b.dtype != np.bool_:
            raise PlanningError(
                f"blocked must be bool of shape {self.grid.shape}, got {b.dtype} {b.shape}"
            )
        return b

    def run(
        self,
        heat_fn: HeatFn | None = None,
        max_steps: int = 1000,
        blocked_fn: BlockedFn | None = None,
    ) -> RunResult:
        """Drive the planner from ``start`` until the goal or the step budget.

        The UAS is assumed to reach the planned ``next_cell`` each step (no vehicle).

        Parameters
        ----------
        heat_fn : callable ``(k, uas_cell) -> heat or None``, optional
            The perception; ``None`` means no humans.
        max_steps : int
            Step budget.
        blocked_fn : callable ``(k, uas_cell) -> bool (n_x, n_y) or None``, optional
            The Rule-5 supervisor.

        Returns
        -------
        RunResult
        """
        cell = self.start
        cells = [cell]
        steps: list[PlanStep] = []
        for k in range(int(max_steps)):
            if cell == self.goal:
                break
            heat = heat_fn(k, cell) if heat_fn is not None else None
            blocked = blocked_fn(k, cell) if blocked_fn is not None else None
            step = self.plan(k, cell, heat, blocked)
            steps.append(step)
            cell = step.next_cell
            cells.append(cell)
        status: Literal["reached_goal", "step_budget_exhausted"] = (
            "reached_goal" if cell == self.goal else "step_budget_exhausted"
        )
        return RunResult(status, np.array(cells, dtype=np.int64), steps)


class MDPPlanner(BasePlanner):
    """The paper's non-stationary MDP planner (Section IV-C, Algorithms 1-2).

    Parameters
    ----------
    grid : Grid
    start, goal : tuple of int
        0-based cells ``r̄_i`` and ``r̄_g``.
    params : PlannerParams, optional

    Raises
    ------
    PlanningError
        If a cell is invalid or the goal is unreachable (both cells named).
    ResourceError
        If the cost and value arrays would exceed the memory limit
        (:mod:`uascollab.resources`).

    Examples
    --------
    >>> from uascollab.workplace import Grid
    >>> p = MDPPlanner(Grid(6, 4), (0, 0), (5, 3), PlannerParams(n_tau=8))
    >>> p.run(max_steps=20).status
    'reached_goal'
    """

    def __init__(
        self, grid: Grid, start: Cell, goal: Cell, params: PlannerParams | None = None
    ) -> None:
        self.grid = grid
        self.start = _cell(start, "start")
        self.goal = _cell(goal, "goal")
        self.params = params if params is not None else PlannerParams()
        p = self.params
        self.region: StateRegion = state_region(
            grid, self.start, self.goal, p.region, p.region_margin
        )
        allowed = allowed_moves(self.region.mask, self.region.crop(grid.obstacles))
        allowed.setflags(write=False)
        self.allowed = allowed
        self.cost_model = CostModel(
            grid, self.region, self.goal, p.n_tau, p.c0, p.c_g, p.c_obs, p.dtype
        )
        shape = (p.n_tau, *self.region.shape)
        check_memory(
            planner_bytes(p.n_tau, self.region.shape[0] * self.region.shape[1],
                          np.dtype(p.dtype).itemsize),
            f"the MDP planner (n_tau={p.n_tau}, state box {self.region.shape[0]}x"
            f"{self.region.shape[1]}, {p.dtype})",
        )
        self._cost = np.empty(shape, dtype=p.dtype)
        self._cost_heat: NDArray[np.floating] | None = None
        self._cost_stale = False
        self.values = np.empty(shape, dtype=p.dtype)
        # The fused kernel (cost built inside the backward induction) serves the plain
        # MDP on the numba backend; subclasses that solve otherwise keep build + solve.
        self._fuse = (
            type(self)._solve_values is MDPPlanner._solve_values
            and (p.backend == "numba" or (p.backend == "auto" and _kernels.HAVE_NUMBA))
        )
        self._flags = _kernels.pack_flags(allowed) if self._fuse else None

    @property
    def cost(self) -> NDArray[np.floating]:
        """The cost array of Eq. 23 of the last solve, shape ``(n_tau, *region.shape)``.

        With the fused kernel the solve never writes it; it is built here on first access
        from the heat map of the last solve (so do not modify that array in between).
        """
        if self._cost_stale:
            self.cost_model.build(self._cost_heat, out=self._cost)
            self._cost_stale = False
        return self._cost

    @cost.setter
    def cost(self, value: NDArray[np.floating]) -> None:
        self._cost = value
        self._cost_stale = False

    def _fusable(self, heat: NDArray[np.floating]) -> bool:
        return bool(
            heat.dtype in (np.float32, np.float64) and heat.flags.c_contiguous
        )

    def solve(self, heat: NDArray[np.floating] | None) -> tuple[float, float]:
        """Rebuild the cost and solve; returns (cost_ms, solve_ms). Results in attributes.

        On the numba backend the cost is built inside the solve (one fused pass), so
        ``cost_ms`` only covers checking the heat map and ``solve_ms`` includes the cost.
        """
        t0 = time.perf_counter()
        if self._flags is not None and heat is not None:
            h = self.cost_model.check_heat(heat)
            if self._fusable(h):
                t1 = time.perf_counter()
                cm, reg = self.cost_model, self.region
                _kernels.fused_backward_induction(
                    h, (reg.x0, reg.y0), cm.base, cm.weight, self._flags, self.params.gamma,
                    self.values,
                )
                t2 = time.perf_counter()
                self._cost_heat = h
                self._cost_stale = True
                return (t1 - t0) * 1e3, (t2 - t1) * 1e3
        self.cost_model.build(heat, out=self._cost)
        self._cost_stale = False
        t1 = time.perf_counter()
        self._solve_values()
        t2 = time.perf_counter()
        return (t1 - t0) * 1e3, (t2 - t1) * 1e3

    def _check_uas_cell(self, uas_cell: Cell) -> Cell:
        """``uas_cell`` as a cell of two integers inside the state set.

        Parameters
        ----------
        uas_cell : tuple of int
            The UAS's 0-based cell ``r̄_U(k)``.

        Returns
        -------
        tuple of int

        Raises
        ------
        PlanningError
            If it is not a cell of two integers or not in :attr:`region`.
        """
        cell = _cell(uas_cell, "uas_cell")
        if not self.region.contains(cell):
            raise PlanningError(f"uas_cell {cell} is not in the planner's state set")
        return cell

    def _solve_values(self) -> None:
        solve_values(
            self.cost, self.allowed, self.params.gamma, out=self.values,
            backend=self.params.backend,
        )

    def _q(self, box: Cell) -> NDArray[np.float64]:
        if not self._cost_stale:
            return _q_values(self.cost, self.values, self.allowed, self.params.gamma, box, 0)
        # fused solve: the cost of the one state needed, not the whole array; the same
        # arithmetic as q_values (n_tau >= 2, so layer 0 is not the absorbing one)
        c = self.cost_model.cell_cost(self._cost_heat, 0, box)
        x, y = box
        ok = self.allowed[:, x, y]
        tx = np.where(ok, x + ACTION_DELTAS[:, 0], x)
        ty = np.where(ok, y + ACTION_DELTAS[:, 1], y)
        return c + float(self.params.gamma) * self.values[1, tx, ty].astype(np.float64)

    def plan(
        self,
        k: int,
        uas_cell: Cell,
        heat: NDArray[np.floating] | None,
        blocked: NDArray[np.bool_] | None = None,
    ) -> PlanStep:
        """Replan at step ``k`` and return ``a*(k) = π(r̄_U(k), 1)`` (Eq. 26).

        Parameters
        ----------
        k : int
            Discrete time step (recorded in the result).
        uas_cell : tuple of int
            Current cell ``r̄_U(k)``; must belong to the state set.
        heat : ndarray, shape (n_tau, n_x, n_y), or None
            Predicted occupancy (Eq. 22 without ``c0``), layer ``t`` for ``τ = t + 1``.
        blocked : ndarray of bool, shape (n_x, n_y), optional
            Cells the UAS must not enter at this step (Rule-5 supervisor); the best
            allowed action by its Q-value is taken, ``O`` always being allowed.
        """
        cell = self._check_uas_cell(uas_cell)
        b = self._check_blocked(blocked)
        cost_ms, solve_ms = self.solve(heat)
        box = self.region.to_box(cell)
        q = self._q(box)
        ok = self.allowed[:, box[0], box[1]]
        nxt = [
            (cell[0] + int(d[0]), cell[1] + int(d[1])) if ok[a] else cell
            for a, d in enumerate(ACTION_DELTAS)
        ]
        a, held = choose(q, nxt, b)
        return PlanStep(
            int(k), a, ACTIONS[a], nxt[a], cost_ms, solve_ms,
            float(self.values[0, box[0], box[1]]), held, nxt[int(np.argmin(q))],
        )
