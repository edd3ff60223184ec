"""A run's outcome: one status that says what happened, from the monitored figures.

Statuses, in priority order (the first that applies is the run's status):

``numerical_failure``
    The tracking controller stopped (non-finite state, a singular attitude, or a position
    error past its divergence bound); nothing measured on the flight can be trusted.
``collision``
    The UAS and a human shared a cell at a discrete step, or the continuous horizontal
    separation between the flown UAS position and a human fell below
    :data:`COLLISION_DISTANCE_M` at any control tick or step (see
    :func:`uascollab.sim.monitor.segment_separation_m` for the discrete loop).
``tracking_failure``
    The flight was simulated to its end, but the flown vehicle went below the floor
    (``z < 0``: it would have hit the ground) or left its planned path by more than one
    cell (:func:`flight_status`): the plan's cell-level safety no longer describes the
    flight.
``rule5_violation``
    Rule 5 (Eq. 10) was broken at some step with the UAS counted at its cell.
``obstacle``
    The UAS's cell was an obstacle at some step, or the flown position was over an
    obstacle cell at some control tick.
``deadlock``
    The run was ended by the stall rule (:class:`StallDetector`): no progress toward the
    goal for :data:`DEADLOCK_STEPS` steps while the Petri marking did not change (no
    human departed, the only event that can free a Rule-5 hold) and no human at or
    walking to the UAS's goal was still to leave it (with a next workstation to go
    to), or for :data:`LIVELOCK_STEPS` steps whatever the humans did.
``timeout``
    The step budget ran out before the goal was reached.
``reached_goal``
    The UAS reached its goal and none of the above happened.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable

from uascollab.errors import SimulationError

#: The statuses a run ends with, in priority order.
STATUSES = (
    "numerical_failure", "collision", "tracking_failure", "rule5_violation", "obstacle",
    "deadlock", "timeout", "reached_goal",
)

#: Tracking statuses of a flight that ran to its end but failed physically
#: (:func:`flight_status`); they make the run a ``tracking_failure``.
FLIGHT_FAILURES = ("ground_contact", "off_track")

#: The one status that counts as a success: the goal reached and nothing unsafe on the
#: way. A run that arrives after a collision has arrived (``reached_goal`` metric) but
#: has not succeeded; every success column and flag compares with this.
SUCCESS_STATUS = "reached_goal"

#: Statuses that mean the run was unsafe.
UNSAFE_STATUSES = ("collision", "rule5_violation", "obstacle")

#: A UAS-human horizontal distance below this is a collision, metres.
COLLISION_DISTANCE_M = 0.5

#: Steps without progress toward the goal, with an unchanged Petri marking, that end a
#: run as a deadlock.
DEADLOCK_STEPS = 30

#: Steps without progress toward the goal that end a run as a deadlock even while the
#: humans keep changing the marking (a livelock).
LIVELOCK_STEPS = 120


def flight_status(controller_status: str, min_altitude_m: float, max_error_m: float,
                  cell_size_m: float) -> str:
    """A flight's tracking status: the controller's, or a physical failure it missed.

    The controller stops a flight only when it diverges (2 m of position error by
    default) or goes singular; an audit flew a heavy vehicle 0.44 m below the floor and
    1.45 m off its path on 1 m cells, and the run said ``reached_goal``.

    Parameters
    ----------
    controller_status : str
        ``"ok"``, ``"diverged"``, ``"singular"`` (:class:`~uascollab.control.flight`).
    min_altitude_m : float
        Lowest flown altitude ``z``, metres (the floor is ``z = 0``).
    max_error_m : float
        Largest distance between the flown and the reference position, metres.
    cell_size_m : float
        The grid's cell size, metres.

    Returns
    -------
    str
        ``controller_status`` unless it is ``"ok"``; then ``"ground_contact"`` when the
        vehicle went below the floor, ``"off_track"`` when it was more than one cell
        from its reference position, else ``"ok"``.

    Examples
    --------
    >>> flight_status("ok", 0.8, 0.3, 1.0), flight_status("ok", -0.44, 1.45, 1.0)
    ('ok', 'ground_contact')
    >>> flight_status("ok", 0.9, 1.45, 1.0), flight_status("diverged", 0.9, 2.1, 1.0)
    ('off_track', 'diverged')
    """
    if controller_status != "ok":
        return controller_status
    if not min_altitude_m >= 0.0:
        return "ground_contact"
    if not max_error_m <= cell_size_m:
        return "off_track"
    return "ok"


def run_status(
    *,
    reached_goal: bool,
    min_separation_m: float | None,
    shared_cell: bool,
    rule5_violations: int,
    obstacle_entries: int,
    obstacle_ticks: int,
    deadlocked: bool,
    tracking_ok: bool = True,
    collision_distance_m: float = COLLISION_DISTANCE_M,
    flight_failed: bool = False,
) -> str:
    """The status of a run from its monitored figures (pure; see the module docstring).

    Parameters
    ----------
    reached_goal : bool
        The UAS reached its goal cell.
    min_separation_m : float or None
        Smallest continuous UAS-human horizontal distance over the run, metres
        (``None`` or ``inf`` with no humans; ``nan`` counts as a numerical failure).
    shared_cell : bool
        The UAS and a human were in the same cell at some step.
    rule5_violations : int
        Steps at which Rule 5 was broken.
    obstacle_entries, obstacle_ticks : int
        Steps with the UAS's cell an obstacle; control ticks over an obstacle cell.
    deadlocked : bool
        The stall rule ended the run.
    tracking_ok : bool
        The tracking controller finished (or did not run).
    collision_distance_m : float
        Collision distance, metres.
    flight_failed : bool
        The flight ran to its end but failed physically (a :data:`FLIGHT_FAILURES`
        tracking status).

    Returns
    -------
    str
        One of :data:`STATUSES`.

    Examples
    --------
    >>> run_status(reached_goal=True, min_separation_m=0.4, shared_cell=False,
    ...            rule5_violations=0, obstacle_entries=0, obstacle_ticks=0,
    ...            deadlocked=False)
    'collision'
    """
    sep = math.inf if min_separation_m is None else float(min_separation_m)
    if not tracking_ok or math.isnan(sep):
        return "numerical_failure"
    if shared_cell or sep < collision_distance_m:
        return "collision"
    if flight_failed:
        return "tracking_failure"
    if rule5_violations > 0:
        return "rule5_violation"
    if obstacle_entries > 0 or obstacle_ticks > 0:
        return "obstacle"
    if deadlocked:
        return "deadlock"
    if not reached_goal:
        return "timeout"
    return "reached_goal"


def is_success(status: str) -> bool:
    """Whether a run (or one UAS) with this status succeeded: ``status ==``
    :data:`SUCCESS_STATUS`.

    >>> is_success("reached_goal"), is_success("collision")
    (True, False)
    """
    return status == SUCCESS_STATUS


def worst_status(statuses: Iterable[str]) -> str:
    """The status of a run of several UAS: the worst of theirs, the first in
    :data:`STATUSES` (a fleet reaches its goal only when every UAS does; one UAS's
    collision makes the run a collision). ``"reached_goal"`` for none.

    >>> worst_status(["reached_goal", "deadlock", "reached_goal"])
    'deadlock'
    """
    return min(statuses, key=STATUSES.index, default="reached_goal")


class StallDetector:
    """Counts steps without progress toward the goal; says when a run is deadlocked.

    Progress is a new minimum of the octile distance from the UAS's cell to its goal. The
    ``quiet`` counter also restarts whenever the Petri marking changes, and at every
    step at which a change that can free the UAS is still to come (``pending``: a human
    at or walking to the UAS's goal will leave it, say after its dwell): a UAS held by
    Rule 5 until a human leaves its goal is waiting, not deadlocked.

    Parameters
    ----------
    deadlock_steps : int
        Steps without progress and without a marking change that make a deadlock.
    livelock_steps : int
        Steps without progress, whatever the marking, that make a deadlock.

    Examples
    --------
    >>> s = StallDetector(deadlock_steps=2, livelock_steps=5)
    >>> [s.update(3.0, "m0") for _ in range(4)]
    [False, False, True, True]
    """

    def __init__(
        self, deadlock_steps: int = DEADLOCK_STEPS, livelock_steps: int = LIVELOCK_STEPS
    ) -> None:
        if deadlock_steps < 1 or livelock_steps < 1:
            raise SimulationError("deadlock_steps and livelock_steps must be >= 1")
        self.deadlock_steps = int(deadlock_steps)
        self.livelock_steps = int(livelock_steps)
        self.best = math.inf
        self.stalled = 0
        self.quiet = 0
        self._marking: Hashable | None = None

    def update(self, distance: float, marking: Hashable, pending: bool = False) -> bool:
        """Record one step; returns whether the run is now deadlocked.

        Parameters
        ----------
        distance : float
            The UAS's distance to its goal at this step.
        marking : hashable
            A key of the current Petri marking.
        pending : bool
            A change that can free the UAS is still to come without it (a human at or
            walking to the UAS's goal has a next workstation to go to:
            :meth:`~uascollab.sim.task_flow.TaskFlow.marking_pending` with ``at`` the
            goal); the quiet counter restarts, only the livelock rule counts the step.
        """
        if distance < self.best - 1e-9:
            self.best = float(distance)
            self.stalled = 0
            self.quiet = 0
        else:
            self.stalled += 1
            self.quiet = 0 if pending or marking != self._marking else self.quiet + 1
        self._marking = marking
        return self.quiet >= self.deadlock_steps or self.stalled >= self.livelock_steps
