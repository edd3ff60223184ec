"""Social-force walkers: humans who avoid each other, simulated jointly (optional extra).

:class:`SocialForceWalkers` moves a group of humans with the extended social force
model of `PySocialForce <https://github.com/yuxiang-gao/PySocialForce>`_ (Helbing and
Molnár 1998; Moussaïd et al. 2010): a desired force towards a goal, a repulsive
*social* force between pedestrians and a repulsive force from obstacles. The model is
joint (every pedestrian's force depends on the others), so the group holds one
continuous state and each human is served by a small view, :class:`SocialForceWalker`,
which implements :class:`uascollab.humans.HumanMotion`.

Readings taken (the package gives none for a grid)
--------------------------------------------------
* **Metres.** Positions live in the grid's metres (:meth:`Grid.to_metres`: cell
  ``(ix, iy)`` is centred at ``((ix+1)s, (iy+1)s)``); the cell of a position is
  :meth:`Grid.to_cell`.
* **Route.** A social-force pedestrian heads straight for its goal and gets stuck
  behind walls, so a leg follows the A* path (:func:`uascollab.workplace.astar`) with
  a *carrot*: the goal handed to PySocialForce is the path cell ``ahead`` cells past
  the path cell nearest to the pedestrian (searched forward only), ``ahead =
  max(2, ceil(lookahead / s))``; the last carrot is the destination.
* **Obstacles.** The borders between an obstacle cell and a free cell, and the outer
  border of the grid, sampled as points every ``min(0.1 m, s/4)``, are PySocialForce's
  obstacles. PySocialForce sums a repulsion over every point within 3 m + 0.35 m,
  which holds a pedestrian over a metre from a wall, so a workstation next to a
  machine could never be reached; here each point repels only within
  ``obstacle_range`` (default 0.5 m) of the pedestrian's centre (agent radius 0 for
  obstacles), and the wall rule below keeps it out of obstacle cells.
* **Time.** The planner's step ``dt`` is split into ``m = ceil(dt / h_max)`` equal
  sub-steps of ``h = dt/m`` seconds (PySocialForce's ``step_width``), with
  ``h_max = min(max_substep, 0.5 s / speed_max)`` (``speed_max`` the largest speed a
  leg of any walker of the group can draw), so no sub-step moves a pedestrian more than
  half a cell.
* **Never on an obstacle, never off the grid.** After each sub-step, a pedestrian
  whose new position falls in an obstacle or off-grid cell slides instead: it keeps
  the x move alone if that lands in a free cell, else the y move alone, else stays;
  the blocked velocity components are zeroed. Its continuous position is therefore
  always in a free cell, and the cell returned is ``Grid.to_cell`` of it.
* **Arrival.** PySocialForce stops a pedestrian within 0.5 m of its goal, so a walker
  arrives when, heading for the destination, it is in the destination cell or within
  0.5 m of its centre; it is then put exactly on the destination's centre, leaves the
  joint simulation and reports the destination cell (like :class:`PaperWalker`).
* **Who interacts.** Only humans walking a leg are simulated; a human before its
  first leg or after arriving (dwelling at a workstation) is not an obstacle to the
  others, so several humans may share a workstation cell.
* **Speed.** Each walker has its own mean ``speed`` and spread ``speed_std`` (one value
  for the group, or one per walker). Each leg draws a desired speed from
  ``N(speed, speed_std²)`` clipped to ``[0.5 speed, 1.5 speed]`` with the walker's own
  generator (spawned from the group's), so one walker's draws do not depend on the order
  of the others' calls. PySocialForce's desired force pulls each pedestrian towards its
  own ``max_speeds`` entry, which it resets to 1.3 × the pedestrian's "initial speed"
  after every sub-step; the initial speeds are set to the drawn speeds / 1.3, so each
  walker walks at, and never exceeds, its own drawn speed.
* **Never at one point.** Two people never stand at exactly one point, and
  PySocialForce cannot simulate them: two pedestrians with equal positions and equal
  velocities (two walkers leaving one workstation at one step) make its social force
  0/0, NaN. A walker starting a leg at the position of another walking human is
  therefore placed on the circle of radius ``SEPARATION_RADIUS`` × cell size around the
  cell's centre (inside the start cell), at an angle drawn from a second generator of
  its own (so the speed draws are unchanged; redrawn while the point is occupied).
  Should PySocialForce nevertheless return a non-finite state,
  :class:`~uascollab.errors.HumanMotionError` names the humans (their walk is not
  silently frozen); its numpy warnings are not printed.
* **Joint time.** The group keeps the step ``T`` of the positions it holds. The first
  :meth:`SocialForceWalker.step` of a step advances every walking human from ``T`` to
  ``T + 1``; the other walkers' calls of the same step read the result. Every walking
  walker must therefore be stepped once per discrete step, and legs started at step
  ``k`` must be started before any walker is stepped to ``k + 1``; otherwise
  :class:`~uascollab.errors.HumanMotionError` is raised.

PySocialForce is deterministic; the only randomness is the speed draw (and the start
offset of a walker leaving from where another stands). It is imported lazily (first
use), with its import-time side effects undone: it sets the root logger to DEBUG with a
console handler (which floods stderr with numba's compiler log) and opens ``file.log``
in the working directory. PySocialForce internals are used
(``Simulator.peds``, ``.env``), so the extra pins ``pysocialforce==1.1.2``; if it is
missing, :class:`~uascollab.errors.MissingDependencyError` is raised.
"""

from __future__ import annotations

import importlib
import logging
import math
import threading
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import HumanMotionError, MissingDependencyError
from uascollab.workplace import Grid, astar

FloatArray = NDArray[np.float64]

_INSTALL_HINT = "pysocialforce is not installed; install it with: pip install 'uascollab[social]'"
#: PySocialForce's hard-coded stopping distance (``PedState.step``), metres.
STOP_RADIUS = 0.5
_IMPORT_LOCK = threading.Lock()
#: Distance from the cell's centre, in cells, at which a walker starting where another
#: walking human stands is placed (see the module docstring); below 0.5, so it stays in
#: its cell.
SEPARATION_RADIUS = 0.25
#: Most PySocialForce sub-steps per planner step (each is a joint force evaluation; the
#: defaults, Δt = 5 s on 1-m cells at 1.34 m/s, give 21).
MAX_SUBSTEPS = 100_000


class _NoFileHandler(logging.NullHandler):
    """Stands in for ``logging.FileHandler`` while PySocialForce is imported."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__()


def require_pysocialforce() -> ModuleType:
    """Import ``pysocialforce`` without its logging side effects, or raise a clear error.

    Raises
    ------
    MissingDependencyError
        If PySocialForce cannot be imported; the message says how to install it.
    """
    with _IMPORT_LOCK:
        root = logging.getLogger()
        level, handlers = root.level, list(root.handlers)
        file_handler = logging.FileHandler
        disabled = logging.root.manager.disable
        setattr(logging, "FileHandler", _NoFileHandler)  # noqa: B010
        logging.disable(logging.CRITICAL)  # silence what is logged while it is imported
        try:
            return importlib.import_module("pysocialforce")
        except ImportError as exc:
            raise MissingDependencyError(
                f"{_INSTALL_HINT} (import of 'pysocialforce' failed: {exc})"
            ) from exc
        finally:
            setattr(logging, "FileHandler", file_handler)  # noqa: B010
            logging.disable(disabled)
            root.setLevel(level)
            for h in list(root.handlers):
                if h not in handlers:
                    root.removeHandler(h)


def obstacle_points(grid: Grid, spacing: float | None = None) -> FloatArray:
    """Points sampled on every border between a blocked and a free cell, metres.

    Off-grid cells count as blocked, so the grid's outer border is included.

    Parameters
    ----------
    grid : Grid
        The workplace.
    spacing : float, optional
        Largest distance between neighbouring points on a border, metres; default
        ``min(0.1, cell_size / 4)``.

    Returns
    -------
    ndarray, shape (n_points, 2)
        Points in the grid's metres (:meth:`Grid.to_metres`), each unit border sampled
        at its two ends and evenly in between (shared ends appear twice).
    """
    s = float(grid.cell_size)
    spacing = min(0.1, s / 4.0) if spacing is None else float(spacing)
    n = max(1, math.ceil(s / spacing))
    frac = np.linspace(0.0, 1.0, n + 1)
    blocked = np.pad(grid.obstacles, 1, constant_values=True)
    # Vertical borders at x = (i + 0.5) s between columns i-1 and i (i = 0..n_x), rows j.
    vi, vj = np.nonzero(blocked[:-1, 1:-1] != blocked[1:, 1:-1])
    # Horizontal borders at y = (j + 0.5) s between rows j-1 and j, columns i.
    hi, hj = np.nonzero(blocked[1:-1, :-1] != blocked[1:-1, 1:])
    vx = np.repeat((vi + 0.5) * s, n + 1)
    vy = ((vj[:, None] + 0.5 + frac[None, :]) * s).ravel()
    hx = ((hi[:, None] + 0.5 + frac[None, :]) * s).ravel()
    hy = np.repeat((hj + 0.5) * s, n + 1)
    return np.concatenate([np.stack([vx, vy], axis=1), np.stack([hx, hy], axis=1)], axis=0).astype(
        np.float64
    )


def _as_generator(rng: np.random.Generator | int) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise HumanMotionError(f"rng must be a numpy Generator or an int seed, got {rng!r}")


def desired_speed(speed: float | None, cell_size: float, dt: float) -> float:
    """The mean desired speed of a scenario's social-force human, m/s.

    The one reading shared by the scenario checks and the walkers they describe: the
    human's own ``speed``, or the paper's pace of one cell per step.

    Parameters
    ----------
    speed : float or None
        ``humans[i].motion.speed`` (``None``: not given).
    cell_size : float
        Cell edge, metres.
    dt : float
        Seconds per planner step.

    Returns
    -------
    float
        ``speed``, or ``cell_size / dt`` if it is ``None``.

    >>> desired_speed(None, 1.0, 5.0), desired_speed(1.3, 1.0, 5.0)
    (0.2, 1.3)
    """
    return float(cell_size) / float(dt) if speed is None else float(speed)


def _per_walker(name: str, value: float | ArrayLike, n: int) -> FloatArray:
    """``value`` (a number, or one per walker) as a float array of shape (n,)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise HumanMotionError(
            f"{name} must be a number or one number per walker ({n}), got shape {arr.shape}"
        )
    return arr.copy()


def substep_count(dt: float, cell_size: float, speed: float, max_substep: float = 0.4) -> int:
    """Sub-steps ``m = ceil(dt / h_max)`` of a planner step, ``h_max = min(max_substep,
    0.5 cell_size / (1.5 speed))`` (no sub-step moves a walker more than half a cell).

    Parameters
    ----------
    dt : float
        Seconds per planner step.
    cell_size : float
        Cell edge, metres.
    speed : float
        Mean desired speed, m/s (legs draw at most 1.5 times it).
    max_substep : float, default 0.4
        Largest sub-step, seconds.

    Returns
    -------
    int
        ``m >= 1``.

    Raises
    ------
    HumanMotionError
        If ``m`` would exceed :data:`MAX_SUBSTEPS` (or is not a finite number): the
        speed is too high for the cells and Δt.
    """
    h_max = min(float(max_substep), 0.5 * float(cell_size) / (1.5 * float(speed)))
    ratio = float(dt) / h_max if h_max > 0 else math.inf
    if not ratio <= MAX_SUBSTEPS:  # also NaN
        raise HumanMotionError(
            f"a social-force step of dt={dt!r} s would need {ratio:.3g} sub-steps (more than "
            f"{MAX_SUBSTEPS:,}) at speed {speed!r} m/s on {cell_size!r}-m cells: each sub-step "
            "moves a walker at most half a cell; lower the speed or dt, or use larger cells"
        )
    return max(1, math.ceil(ratio - 1e-9))


class SocialForceWalkers:
    """A group of humans moved jointly by the social force model (PySocialForce).

    Parameters
    ----------
    grid : Grid
        The workplace; no walker is ever off it or on an obstacle.
    n : int
        Number of humans; ``group[i]`` (or ``group.walkers[i]``) is human ``i``'s
        :class:`SocialForceWalker`.
    rng : numpy.random.Generator or int
        Source of the per-leg speed draws and of the start offsets (two child
        generators per walker are spawned from it), or a seed.
    dt : float
        The planner's step Δt, seconds per discrete step.
    speed : float or array_like of float, shape (n,), default 1.34
        Mean desired walking speed, m/s (Helbing and Molnár's pedestrians): one for
        every walker, or walker ``i``'s at ``speed[i]``.
    speed_std : float or array_like of float, shape (n,), default 0.26
        Standard deviation of the per-leg speed, m/s, one for all or one per walker;
        0 gives every leg the walker's ``speed``.
    max_substep : float, default 0.4
        Largest PySocialForce time step, seconds (its default ``step_width``).
    lookahead : float, default 1.0
        Distance of the carrot ahead along the A* path, metres (at least 2 cells).
    obstacle_range : float, default 0.5
        Distance from an obstacle border within which it repels, metres.
    names : sequence of str, optional
        The humans' names, used in error messages; default ``walker 0``, ``walker 1``...

    Attributes
    ----------
    speed, speed_std : ndarray, shape (n,)
        Each walker's mean desired speed and its spread, m/s.
    substeps : int
        Sub-steps per planner step, from the fastest walker's ``speed``.

    Raises
    ------
    HumanMotionError
        If a parameter is invalid (``speed`` not positive, a per-walker array of the
        wrong length, ...) or the fastest walker would need more than
        :data:`MAX_SUBSTEPS` sub-steps; later, from :meth:`SocialForceWalker.step`, if
        PySocialForce returns a non-finite state.

    Notes
    -----
    See the module docstring for the readings taken. Requires ``pysocialforce``
    (``pip install 'uascollab[social]'``); the constructor raises
    :class:`~uascollab.errors.MissingDependencyError` if it is missing.
    """

    def __init__(
        self,
        grid: Grid,
        n: int,
        rng: np.random.Generator | int,
        dt: float,
        *,
        speed: float | ArrayLike = 1.34,
        speed_std: float | ArrayLike = 0.26,
        max_substep: float = 0.4,
        lookahead: float = 1.0,
        obstacle_range: float = 0.5,
        names: Sequence[str] | None = None,
    ) -> None:
        if int(n) != n or n < 1:
            raise HumanMotionError(f"n (number of humans) must be a positive integer, got {n!r}")
        n = int(n)
        speeds = _per_walker("speed", speed, n)
        stds = _per_walker("speed_std", speed_std, n)
        for name, value in (("dt", dt), ("max_substep", max_substep)):
            if not (math.isfinite(float(value)) and float(value) > 0.0):
                raise HumanMotionError(f"{name} must be a positive number, got {value!r}")
        for i in range(n):
            if not (math.isfinite(speeds[i]) and speeds[i] > 0.0):
                raise HumanMotionError(f"speed must be a positive number, got {speed!r}")
            if not (math.isfinite(stds[i]) and stds[i] >= 0.0):
                raise HumanMotionError(f"speed_std must be non-negative, got {speed_std!r}")
        if not (math.isfinite(float(lookahead)) and float(lookahead) >= 0.0):
            raise HumanMotionError(f"lookahead must be non-negative, got {lookahead!r}")
        if names is not None and len(names) != n:
            raise HumanMotionError(f"names must name the {n} walkers, got {len(names)} names")
        require_pysocialforce()  # a clear error now if the extra is missing
        self.grid = grid
        self.n = n
        self.dt = float(dt)
        self.speed: FloatArray = speeds
        self.speed_std: FloatArray = stds
        self.names: tuple[str, ...] = (tuple(str(x) for x in names) if names is not None
                                       else tuple(f"walker {i}" for i in range(n)))
        s = float(grid.cell_size)
        #: Sub-steps per planner step and their length ``h = dt / m``, seconds.
        self.substeps = substep_count(self.dt, s, float(speeds.max()), float(max_substep))
        self.h = self.dt / self.substeps
        self.obstacle_range = float(obstacle_range)
        self.ahead = max(2, math.ceil(float(lookahead) / s - 1e-9))
        self._points = obstacle_points(grid)
        gen = _as_generator(rng)
        self._rngs = gen.spawn(self.n)  # speed draws (spawned first: unchanged streams)
        self._place_rngs = gen.spawn(self.n)  # start offsets of co-located walkers
        self._pos = np.zeros((self.n, 2))
        self._vel = np.zeros((self.n, 2))
        self._cell = np.zeros((self.n, 2), dtype=np.int64)
        self._speed = self.speed.copy()
        self._paths: list[FloatArray | None] = [None] * self.n
        self._dest = np.zeros((self.n, 2), dtype=np.int64)
        self._progress = np.zeros(self.n, dtype=np.int64)
        self._walking = np.zeros(self.n, dtype=bool)
        self._started = np.zeros(self.n, dtype=bool)
        self._clock = np.zeros(self.n, dtype=np.int64)  # step of each walker's last cell
        self._T: int | None = None  # step of the positions held
        self.walkers: tuple[SocialForceWalker, ...] = tuple(
            SocialForceWalker(self, i) for i in range(self.n)
        )

    @property
    def _psf(self) -> Any:
        """The ``pysocialforce`` module, looked up when used: a module held as an
        attribute made the walkers (and the Gymnasium environment holding them) fail to
        pickle or deep-copy."""
        return require_pysocialforce()

    def __getitem__(self, i: int) -> SocialForceWalker:
        return self.walkers[i]

    def __len__(self) -> int:
        return self.n

    @property
    def T(self) -> int | None:
        """The discrete step of the positions held (``None`` before any leg)."""
        return self._T

    @property
    def positions(self) -> FloatArray:
        """Every human's position, metres, shape (n, 2) (zeros before its first leg)."""
        return self._pos.copy()

    # -- legs and time ---------------------------------------------------------------

    def _start_leg(self, i: int, origin: ArrayLike, destination: ArrayLike, k: int) -> None:
        o = np.asarray(origin, dtype=np.int64).reshape(2)
        g = np.asarray(destination, dtype=np.int64).reshape(2)
        k = int(k)
        if self._T is not None and k < self._T:
            raise HumanMotionError(
                f"walker {i}: cannot start a leg at step {k}, the group has already "
                f"simulated step {self._T} (start legs before stepping the walkers)"
            )
        path = astar(self.grid, (int(o[0]), int(o[1])), (int(g[0]), int(g[1])))
        if self._T is None:
            self._T = k
        else:
            self._advance_to(k)
        self._paths[i] = self.grid.to_metres(path)
        self._dest[i] = g
        self._progress[i] = 0
        self._pos[i] = self.grid.to_metres(o)
        self._vel[i] = 0.0
        self._cell[i] = o
        mean, std = float(self.speed[i]), float(self.speed_std[i])
        draw = self._rngs[i].normal(mean, std)
        self._speed[i] = float(np.clip(draw, 0.5 * mean, 1.5 * mean))
        self._started[i] = True
        self._walking[i] = len(path) > 1
        self._clock[i] = k
        if self._walking[i]:
            self._separate(i)

    def _separate(self, i: int) -> None:
        """Move walker ``i`` off the position of any other walking human (seeded).

        Redraws (at most 100 times, each from walker ``i``'s own placement generator)
        while the offset point is still occupied, so the result is deterministic.
        """
        others = np.flatnonzero(self._walking)
        others = others[others != i]
        if len(others) == 0:
            return
        centre = self._pos[i].copy()
        r = SEPARATION_RADIUS * float(self.grid.cell_size)
        pos, tries = centre, 0
        while np.any(np.all(self._pos[others] == pos, axis=1)):
            if tries == 100:  # pragma: no cover - a hundred exact coincidences of draws
                raise HumanMotionError(
                    f"{self.names[i]}: no free start position found near {centre.tolist()} m"
                )
            tries += 1
            phi = 2.0 * math.pi * float(self._place_rngs[i].random())
            pos = centre + r * np.array([math.cos(phi), math.sin(phi)])
        self._pos[i] = pos

    def _step(self, i: int) -> NDArray[np.int64]:
        if not self._started[i]:
            raise HumanMotionError(f"walker {i}: start_leg() must be called before step()")
        assert self._T is not None
        target = int(self._clock[i]) + 1
        if self._walking[i] and target < self._T:
            raise HumanMotionError(
                f"walker {i} was not stepped at step {target}: the humans of a social-force "
                f"group are simulated jointly, so every walking walker must be stepped once "
                f"per discrete step (the group is at step {self._T})"
            )
        if target > self._T:
            self._advance_to(target)
        self._clock[i] = target
        return self._cell[i].copy()

    def _advance_to(self, k: int) -> None:
        assert self._T is not None
        while self._T < k:
            if self._walking.any():
                self._advance_one()
            self._T += 1

    def _advance_one(self) -> None:
        """Move every walking human through one planner step of ``dt`` seconds."""
        idx = np.flatnonzero(self._walking)
        state = np.zeros((len(idx), 6))
        state[:, 0:2] = self._pos[idx]
        state[:, 2:4] = self._vel[idx]
        state[:, 4:6] = self._carrots(idx)
        sim: Any = self._psf.Simulator(state, groups=None, obstacles=None)
        sim.env._obstacles = [self._points]  # points sampled by obstacle_points()
        for force in sim.forces:
            if type(force).__name__ == "ObstacleForce":
                force.config = self._psf.utils.Config(
                    {"sigma": 0.2, "threshold": self.obstacle_range}
                )
        peds = sim.peds
        peds.step_width = self.h
        peds.agent_radius = 0.0  # obstacle range measured from the centre (see Notes)
        peds.initial_speeds = self._speed[idx] / peds.max_speed_multiplier
        peds.max_speeds = self._speed[idx].copy()
        active = np.ones(len(idx), dtype=bool)
        for sub in range(self.substeps):
            before = peds.state[:, 0:2].copy()
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                sim.step(1)  # a non-finite result is caught below, not printed
            st = peds.state
            bad = ~np.isfinite(st[:, 0:4]).all(axis=1)
            if bad.any():
                self._raise_non_finite(idx[bad], sub)
            st[:, 0:2], st[:, 2:4] = self._slide(before, st[:, 0:2], st[:, 2:4])
            st[~active, 0:2] = before[~active]  # arrived humans stay put
            st[~active, 2:4] = 0.0
            self._pos[idx] = st[:, 0:2]
            self._vel[idx] = st[:, 2:4]
            for a, i in enumerate(idx):
                if active[a] and self._update_progress(int(i)):
                    active[a] = False
                    st[a, 0:2] = self._pos[i]
                    st[a, 2:4] = 0.0
            st[:, 4:6] = self._carrots(idx)
            del peds.ped_states[:-1], peds.group_states[:-1]
            if not active.any():
                break
        self._cell[idx] = self.grid.to_cell(self._pos[idx])
        self._cell[idx[~active]] = self._dest[idx[~active]]
        self._walking[idx[~active]] = False

    def _raise_non_finite(self, bad: NDArray[np.intp], sub: int) -> None:
        """Raise the error of PySocialForce returning NaN/inf for humans ``bad``."""
        assert self._T is not None
        who = ", ".join(self.names[int(i)] for i in bad)
        where = "; ".join(
            f"{self.names[int(i)]} at {np.round(self._pos[int(i)], 3).tolist()} m"
            for i in bad[:5]
        )
        raise HumanMotionError(
            f"the social force model (pysocialforce) returned a non-finite position or "
            f"velocity for {who} in step {self._T} -> {self._T + 1} (sub-step "
            f"{sub + 1}/{self.substeps}), from {where}: its social force is 0/0 for two "
            f"pedestrians at one point with one velocity; stopped rather than freeze them"
        )

    def _carrots(self, idx: NDArray[np.intp]) -> FloatArray:
        out = np.empty((len(idx), 2))
        for a, i in enumerate(idx):
            path = self._paths[i]
            assert path is not None
            out[a] = path[min(int(self._progress[i]) + self.ahead, len(path) - 1)]
        return out

    def _update_progress(self, i: int) -> bool:
        """Advance human ``i``'s nearest path index; return True (and snap) on arrival."""
        path = self._paths[i]
        assert path is not None
        w = int(self._progress[i])
        hi = min(len(path), w + 2 * self.ahead + 1)
        d = np.linalg.norm(path[w:hi] - self._pos[i], axis=1)
        self._progress[i] = w + int(np.argmin(d))
        if int(self._progress[i]) + self.ahead < len(path) - 1:
            return False
        goal = path[-1]
        at_cell = bool(np.all(self.grid.to_cell(self._pos[i]) == self._dest[i]))
        if at_cell or float(np.linalg.norm(self._pos[i] - goal)) < STOP_RADIUS:
            self._pos[i] = goal
            self._vel[i] = 0.0
            return True
        return False

    def _slide(
        self, before: FloatArray, after: FloatArray, vel: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Apply the wall rule: undo the part of a move that ends in a blocked cell."""
        pos = after.copy()
        v = vel.copy()
        ok = self.grid.is_free(self.grid.to_cell(pos))
        if ok.all():
            return pos, v
        bad = ~ok
        x_only = np.stack([after[:, 0], before[:, 1]], axis=1)
        y_only = np.stack([before[:, 0], after[:, 1]], axis=1)
        ok_x = bad & self.grid.is_free(self.grid.to_cell(x_only))
        ok_y = bad & ~ok_x & self.grid.is_free(self.grid.to_cell(y_only))
        stay = bad & ~ok_x & ~ok_y
        pos[ok_x] = x_only[ok_x]
        v[ok_x, 1] = 0.0
        pos[ok_y] = y_only[ok_y]
        v[ok_y, 0] = 0.0
        pos[stay] = before[stay]
        v[stay] = 0.0
        return pos, v


class SocialForceWalker:
    """Human ``index`` of a :class:`SocialForceWalkers` group; a :class:`HumanMotion`.

    Not built directly: use ``group[index]``.
    """

    def __init__(self, group: SocialForceWalkers, index: int) -> None:
        self.group = group
        self.index = index

    def start_leg(self, origin: ArrayLike, destination: ArrayLike, k: int) -> None:
        """Plan the A* route from ``origin`` to ``destination`` and depart at step ``k``.

        Parameters
        ----------
        origin, destination : array_like of int, shape (2,)
            Free cells.
        k : int
            The discrete step of departure; the first :meth:`step` returns the cell at
            ``k + 1``. Not earlier than the group's current step.

        Raises
        ------
        NoPathError
            If either cell is off the grid or an obstacle, or they are not connected.
        HumanMotionError
            If the group has already simulated a step after ``k``.
        """
        self.group._start_leg(self.index, origin, destination, k)

    def step(self) -> NDArray[np.int64]:
        """Advance one discrete step; the human's cell, shape (2,), int64, always free."""
        return self.group._step(self.index)

    @property
    def arrived(self) -> bool:
        """Whether the human stands on the destination (``True`` before the first leg)."""
        g = self.group
        return not bool(g._walking[self.index])

    @property
    def position(self) -> FloatArray:
        """The human's continuous position, metres, shape (2,)."""
        return self.group._pos[self.index].copy()

    @property
    def cell(self) -> NDArray[np.int64]:
        """The human's current cell, shape (2,)."""
        if not self.group._started[self.index]:
            raise HumanMotionError("start_leg() must be called before using the walker")
        return self.group._cell[self.index].copy()

    @property
    def path(self) -> NDArray[np.int64]:
        """The A* route of the current leg, cells, shape (L, 2)."""
        p = self.group._paths[self.index]
        if p is None:
            raise HumanMotionError("start_leg() must be called before using the walker")
        return self.group.grid.to_cell(p)
