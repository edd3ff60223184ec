"""The project's exception hierarchy.

Every failure a user can cause (bad input, impossible request) raises a subclass of
:class:`UascollabError`; the command line turns these into a message and exit code 2.
Anything else escaping is a bug: the command line writes its traceback to a log file and
exits with code 3 (see :mod:`uascollab.cli`).

Each error also inherits the matching builtin (as python-control's do), so code that
knows nothing of this project can catch it as such: bad values are ``ValueError``, an
unusable folder is ``OSError``, a missing extra is ``ImportError``, a part of the wrong
type is ``TypeError``.

>>> issubclass(ScenarioError, ValueError), issubclass(OutputDirError, OSError)
(True, True)
"""

from __future__ import annotations

import reprlib

#: Longest value quoted in an error message, characters (ids, names and file content
#: can be megabytes long; a YAML alias bomb is a few lines that expand without bound).
MAX_QUOTED_CHARS = 80


def short_repr(value: object, limit: int = MAX_QUOTED_CHARS) -> str:
    """A bounded ``repr`` of ``value`` for an error message, the one rule for all of them.

    Nested containers are abbreviated before they are formatted (:mod:`reprlib`), so a
    huge or alias-expanded structure is never built as text; the result is cut to
    ``limit`` characters, ending with ``…`` when cut.

    >>> short_repr("x" * 200, 12)
    "'xxx...xxxx'"
    >>> short_repr([[1, 2, 3, 4, 5, 6]] * 9, 40)
    '[[1, 2, 3, 4, ...], [1, 2, 3, 4, ...], …'
    """
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset = 2, 4, 4, 4, 4
    r.maxstring = r.maxother = r.maxlong = limit
    try:
        text = r.repr(value)
    except ValueError:  # an int past Python's digit limit for str()
        text = f"<{type(value).__name__} too long to show>"
    return text if len(text) <= limit else text[: limit - 1] + "…"


def short_text(text: str, limit: int = MAX_QUOTED_CHARS) -> str:
    """``text`` cut to ``limit`` characters, ending with ``…`` when cut (no quotes)."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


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


class WorkplaceError(UascollabError, ValueError):
    """A grid, a cell or a map operation is given a value it cannot use (a grid size
    that is not a positive integer, a cell that is not two integers, an MNS degree that
    is not a non-negative integer)."""


class PlanningError(UascollabError, ValueError):
    """The planner cannot produce an action (for example, the goal is unreachable)."""


class SimulationError(UascollabError, ValueError):
    """A simulation or environment is asked for something it cannot do: a seed that is
    not a non-negative integer, an action outside the action space, a render mode it
    does not have, a fleet scenario in the single-UAS loop."""


class LoopStateError(UascollabError, RuntimeError):
    """A closed loop is driven out of order: a step after the run ended, a step before
    its observation, a decision for another step."""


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


def missing_extra(exc: ModuleNotFoundError, package: str, extra: str,
                  needed_by: str) -> ImportError:
    """The error to raise when importing an extra's ``package`` failed with ``exc``.

    A :class:`MissingDependencyError` naming ``pip install 'uascollab[extra]'`` when
    ``package`` itself is missing; ``exc`` unchanged when something else is (a broken
    installation of it should show its own cause).

    Examples
    --------
    >>> try:
    ...     import no_pkg
    ... except ModuleNotFoundError as exc:
    ...     print(missing_extra(exc, "no_pkg", "gym", "m"))
    m needs no_pkg, which is not installed; install it with: pip install 'uascollab[gym]'
    """
    if (exc.name or "").split(".")[0] != package:
        return exc
    return MissingDependencyError(
        f"{needed_by} needs {package}, which is not installed; install it with: "
        f"pip install 'uascollab[{extra}]'")


class RegistryError(UascollabError, ValueError):
    """A pluggable part (planner, intention model, ...) is unknown or cannot be registered;
    the message lists the registered names."""


class PartTypeError(UascollabError, TypeError):
    """An object passed as a pluggable part does not have the interface of its kind."""


class InputFileError(UascollabError, OSError):
    """An input file cannot be read: missing, a device or other non-regular file, larger
    than the input size cap, or not UTF-8 text (see :mod:`uascollab.inputs`)."""


class ResourceError(UascollabError, ValueError):
    """A request would need more memory (or another resource) than the configured limit.

    The message gives the estimate, the limit and how to change the limit (see
    :mod:`uascollab.resources`).
    """
