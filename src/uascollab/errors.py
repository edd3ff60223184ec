"""The project's exception hierarchy.

Every failure a user can cause (bad input, impossible request) raises a subclass of
:class:`UascollabError`; the command line turns these into a message and exit code 2.
Anything else escaping is a bug and keeps its traceback.

Each error also inherits the matching builtin (as python-control's do), so code that
knows nothing of this project can catch it as such: bad values are ``ValueError``, an
unusable folder is ``OSError``, a missing extra is ``ImportError``, a part of the wrong
type is ``TypeError``.

>>> issubclass(ScenarioError, ValueError), issubclass(OutputDirError, OSError)
(True, True)
"""

from __future__ import annotations


class UascollabError(Exception):
    """Base class of every error the project raises on purpose."""


class ScenarioError(UascollabError, ValueError):
    """A scenario file or document is malformed or inconsistent.

    Parameters
    ----------
    messages : list of str
        One line per problem found, each naming the file, the field path and, where
        known, the line.
    """

    def __init__(self, messages: list[str] | str) -> None:
        if isinstance(messages, str):
            messages = [messages]
        self.messages: list[str] = list(messages)
        super().__init__("\n".join(self.messages))


class NoPathError(UascollabError, ValueError):
    """No collision-free grid path joins two cells."""

    def __init__(self, start: tuple[int, int], goal: tuple[int, int], detail: str = "") -> None:
        self.start = start
        self.goal = goal
        msg = f"no path from cell {start} to cell {goal}"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


class RuleViolation(UascollabError, ValueError):
    """A Petri-net firing would break one of the paper's firing rules 1-5."""


class PetriNetError(UascollabError, ValueError):
    """A Petri net (or PNML file) is malformed."""


class ObservationError(UascollabError, ValueError):
    """An observation handed to perception is invalid (NaN, off the grid, wrong shape)."""


class PlanningError(UascollabError, ValueError):
    """The planner cannot produce an action (for example, the goal is unreachable)."""


class ControlError(UascollabError, RuntimeError):
    """The tracking controller cannot continue (for example, near-singular decoupling)."""


class OutputDirError(UascollabError, OSError):
    """An output folder cannot be used (exists and is non-empty without --force)."""


class SweepError(UascollabError, RuntimeError):
    """A Monte Carlo sweep cannot start or continue (for example, the folder is locked)."""


class ReportError(UascollabError, ValueError):
    """Figures, animation or the HTML report cannot be made from the data given
    (for example, arrays of inconsistent shapes or a missing figure file)."""


class DataError(UascollabError, ValueError):
    """A recorded-data file (for example ETH/UCY pedestrian trajectories) is malformed.

    The message names the file, the line and the offending value where known.
    """


class HumanMotionError(UascollabError, ValueError):
    """A human motion model is misconfigured or misused (for example, a distraction
    outside [0, 1], stepping before a leg is started, or a leg that does not match a
    recorded trajectory)."""


class PerceptionError(UascollabError, ValueError):
    """Perception is misconfigured or misused (bad parameter, unknown human or model)."""


class TrajectoryError(UascollabError, ValueError):
    """A desired trajectory cannot be built or evaluated (bad waypoints, Δt, or time)."""


class MissingDependencyError(UascollabError, ImportError):
    """An optional dependency (an extra such as ``uascollab[rotorpy]``) is not installed."""


class RegistryError(UascollabError, ValueError):
    """A pluggable part (planner, intention model, ...) is unknown or cannot be registered;
    the message lists the registered names."""


class PartTypeError(UascollabError, TypeError):
    """An object passed as a pluggable part does not have the interface of its kind."""
