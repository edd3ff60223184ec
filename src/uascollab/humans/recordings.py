"""Recorded pedestrian trajectories in the ETH/UCY text format, and their resampling.

The format (BIWI "ETH" and UCY "Crowds by Example" as redistributed by Trajectron++)
is one observation per line, four whitespace-separated numbers::

    frame  pedestrian_id  x  y

with ``x, y`` in metres in a world frame. A pedestrian's rows need not be contiguous;
they are grouped by id and sorted by frame. Blank lines and lines starting with ``#``
are skipped. Frames are converted to seconds with ``fps`` (25 frames/s for both shared
scenes, whose frames advance by 10, so a pedestrian is sampled every 0.4 s; the format
does not say its frame rate, so another recording's is given: ``intent-eval --fps``, a
recorded human's ``fps``).

Resampling to the planner's step ``Δt`` (:func:`resample_track`) interpolates ``x`` and
``y`` linearly in time at ``t_0, t_0 + Δt, t_0 + 2Δt, ... ≤ t_end`` (``t_0`` the first
observation); across a gap in the frames the motion is taken as straight and uniform.
A gap longer than :data:`MAX_GAP_S` (60 s) is taken as another walk under the same id
and refused (:func:`check_gaps`), by ``intent-eval`` and by a scenario's recorded human.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import DataError, short_repr
from uascollab.inputs import read_text_file
from uascollab.resources import check_memory

#: Environment variable naming the folder of the ETH/UCY files (``paper-recorded``).
PEDESTRIANS_ENV = "UASCOLLAB_PEDESTRIANS"



def expand_recording_path(path: str | os.PathLike[str]) -> Path:
    """A recording's path with its environment variables and a leading ``~`` expanded
    (as ``grid.map``'s ``~`` is), unless a file of that very name exists (a name holding
    a ``$``): the one rule of :func:`load_eth_ucy`, of a scenario's
    ``humans[i].motion.file`` and of its input files."""
    p = Path(path)
    return p if p.exists() else Path(os.path.expandvars(str(path))).expanduser()


def scenario_recording_path(text: str, base_dir: str | os.PathLike[str] | None) -> str:
    """Where a scenario's ``humans[i].motion.file`` is read from.

    Environment variables are expanded (:func:`expand_recording_path`). A path that is
    then absolute is kept as written (``$UASCOLLAB_PEDESTRIANS/crowds_zara01.txt`` stays
    so). A relative path is the ``grid.map`` rule, relative to the scenario file's folder
    (:func:`uascollab.inputs.scenario_path`), and is returned absolute; a file found only
    relative to the current folder (how recordings were read before) is read from there,
    absolute, with a :class:`~uascollab.scenario.schema.ScenarioFormatWarning`.

    Parameters
    ----------
    text : str
        The path as written in the scenario.
    base_dir : str or os.PathLike or None
        The scenario file's folder; ``None`` (a scenario built in Python or given as an
        embedded name) keeps a relative path relative to the current folder.

    Returns
    -------
    str
        The path to read.

    Raises
    ------
    pydantic_core.PydanticCustomError
        A relative path names no file, beside the scenario or in the current folder; the
        message names both folders (the schema reports it at the field).
    """
    p = expand_recording_path(text)
    if base_dir is None or p.expanduser().is_absolute() or "$" in str(p):
        return text  # absolute, no scenario folder, or an unset variable (the loader says)
    from uascollab.inputs import beside_or_current, scenario_path

    found = beside_or_current(str(p), base_dir)
    if found != str(p):
        return found
    beside = scenario_path(p, base_dir)
    here = Path.cwd()
    try:
        in_current = p.expanduser().is_file()
    except (OSError, ValueError):
        in_current = False
    if in_current:
        import warnings

        from uascollab.scenario.schema import ScenarioFormatWarning

        warnings.warn(
            f"recording {text}: not beside the scenario ({beside}) but in the current folder "
            f"{here}, read from there as before; a relative recording path is relative to "
            f"the scenario file's folder (as grid.map): move the file or write its path "
            f"from there", ScenarioFormatWarning, stacklevel=2)
        return str((here / p.expanduser()).resolve())
    from pydantic_core import PydanticCustomError

    folder = scenario_path(".", base_dir)
    raise PydanticCustomError("recording_file", "{message}", {"message": (
        f"no such file: {text!r} is relative to the scenario file's folder {folder} "
        f"({beside} does not exist; nor is it in the current folder, {here})")})


#: Frame rate of the shared ETH/UCY scenes, frames per second.
ETH_UCY_FPS: float = 25.0

#: Frame rates a recording may be read at, frames per second (``fps``, ``--fps``).
FPS_RANGE: tuple[float, float] = (1e-6, 1e6)


@dataclass(frozen=True, eq=False)
class Track:
    """One pedestrian's recorded trajectory, sorted by frame.

    Parameters
    ----------
    pid : int
        Pedestrian id from the file.
    frames : ndarray of int64, shape (T,)
        Frame numbers, strictly increasing.
    t : ndarray of float64, shape (T,)
        Times, seconds, from the recording's first frame: ``(frames - f0) / fps``, ``f0``
        the smallest frame of the file (0 in the shared files, where it is
        ``frames / fps``), so that frame numbers near ``2**53`` keep their steps.
    xy : ndarray of float64, shape (T, 2)
        Positions, metres, world frame.
    """

    pid: int
    frames: NDArray[np.int64]
    t: NDArray[np.float64]
    xy: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]``, seconds."""
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True, eq=False)
class Recording(Mapping[int, Track]):
    """All tracks of one recorded scene, a read-only mapping ``pid -> Track``.

    Parameters
    ----------
    source : str
        Where the data came from (the file path).
    fps : float
        Frames per second used to convert frames to seconds.
    tracks : dict of int to Track
        By pedestrian id, in increasing id order.
    """

    source: str
    fps: float
    tracks: dict[int, Track] = field(default_factory=dict)

    def __getitem__(self, pid: int) -> Track:
        return self.tracks[pid]

    def __iter__(self) -> Iterator[int]:
        return iter(self.tracks)

    def __len__(self) -> int:
        return len(self.tracks)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounding box of every observation: ``(xy_min, xy_max)``, each shape (2,), metres."""
        allxy = np.concatenate([tr.xy for tr in self.tracks.values()], axis=0)
        return allxy.min(axis=0), allxy.max(axis=0)


#: Largest absolute frame number or pedestrian id accepted (fits int64 arithmetic).
MAX_RECORDED_INT = 2**53


#: A number as the recordings write it: ASCII digits, optional sign, point and exponent
#: (Python's ``float`` would also take ``1_000`` or non-ASCII digits like ``３``).
_NUMBER = re.compile(
    r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:e[+-]?[0-9]+)?|nan|inf|infinity)",
    re.IGNORECASE | re.ASCII,
)  # nan and inf are numbers, refused as "not finite"


def _number(token: str, what: str, where: str) -> float:
    if not _NUMBER.fullmatch(token):
        raise DataError(f"{where}: field {what} is not a number")
    return float(token)


def _parse_int(token: str, what: str, where: str) -> int:
    # Messages name the line and field only: nothing of a file that failed to parse is
    # quoted (it may not be a recording at all, say /etc/shadow given by mistake).
    value = _number(token, what, where)
    if not math.isfinite(value) or value != math.floor(value):
        raise DataError(f"{where}: field {what} is not an integer")
    digits = token.strip().lstrip("+-")
    exact = int(token) if digits.isdigit() and digits.isascii() else int(value)
    if abs(exact) > MAX_RECORDED_INT:  # exactly: 2**53 + 1 is not 2**53 as a float
        raise DataError(f"{where}: field {what} is larger than {MAX_RECORDED_INT} in magnitude")
    return exact


def _parse_float(token: str, what: str, where: str) -> float:
    value = _number(token, what, where)
    if not math.isfinite(value):
        raise DataError(f"{where}: field {what} is not finite (got {value})")
    return value


def check_fps(fps: object, name: str = "fps") -> float:
    """``fps`` as a float if it is a frame rate in :data:`FPS_RANGE` (a real number, not a
    bool or a string), else :class:`~uascollab.errors.DataError` naming ``name``."""
    ok = isinstance(fps, int | float | np.integer | np.floating) and not isinstance(fps, bool)
    try:
        value = float(fps) if ok else math.nan  # type: ignore[arg-type]
    except OverflowError:  # an int past the floats (10**400 was an OverflowError)
        value = math.inf
    if not FPS_RANGE[0] <= value <= FPS_RANGE[1]:
        raise DataError(f"{name} must be a frame rate in {FPS_RANGE[0]:g}..{FPS_RANGE[1]:g} "
                        f"frames/s, got {short_repr(fps)}")
    return value


def load_eth_ucy(path: str | Path, *, fps: float = ETH_UCY_FPS) -> Recording:
    """Read an ETH/UCY trajectory file.

    Parameters
    ----------
    path : str or Path
        The text file (``frame id x y`` per line, tabs or spaces). Unless a file of that
        very name exists, environment variables in it are expanded
        (``$UASCOLLAB_PEDESTRIANS/crowds_zara01.txt``, as the embedded
        ``paper-recorded`` scenario writes it).
    fps : float, default 25
        Frames per second, to turn frame numbers into seconds.

    Returns
    -------
    Recording
        The tracks by pedestrian id, each sorted by frame.

    Raises
    ------
    DataError
        If the file is missing, unreadable, not a regular file, larger than the input
        size cap (:mod:`uascollab.inputs`), has no observation, or a row is malformed:
        not four fields, a field that is not a finite number, a frame or id that is not
        an integer (or beyond ``2**53``), or the same pedestrian twice in one frame. The
        message names the file, the line (1-based) and the field, and quotes nothing of
        the file.
    """
    # A file whose name holds a "$" is read as named; otherwise variables are expanded.
    p = expand_recording_path(path)
    fps = check_fps(fps)
    if "$" in str(p) and not p.exists():
        # A $VAR left in the path: the variable is not set. Name it (the message named
        # UASCOLLAB_PEDESTRIANS whatever the variable was).
        unset = sorted({a or b for a, b in re.findall(r"\$(\w+)|\$\{(\w+)\}", str(p))})
        names = ", ".join(unset) or "?"
        hint = (f": point {PEDESTRIANS_ENV} at the folder of the ETH/UCY files"
                if PEDESTRIANS_ENV in unset else "")
        what = "variable" if len(unset) < 2 else "variables"
        verb = "is" if len(unset) < 2 else "are"
        raise DataError(f"{p}: no such file (the environment {what} {names} in the path "
                        f"{verb} not set{hint})")
    text = read_text_file(p, what="recording", error=DataError)
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark (Windows editors)
    fast = _fast_rows(text)
    frames, pids, xy = fast if fast is not None else _checked_rows(text, p)
    starts = np.flatnonzero(np.r_[True, np.diff(pids) != 0])
    ends = np.r_[starts[1:], len(pids)]
    # Times from the first frame: frames / fps rounded the times of frames near 2**52 to
    # multiples of 1/32 s at 25 frames/s (a 0.4 s step read as 0.375 or 0.40625 s), and
    # the scores changed with the frames' origin. A difference of two frames is exact.
    first = int(frames.min())
    tracks: dict[int, Track] = {}
    for a, b in zip(starts, ends, strict=True):
        fr = frames[a:b].copy()
        t = (fr - first).astype(np.float64) / fps
        tracks[int(pids[a])] = Track(pid=int(pids[a]), frames=fr, t=t, xy=xy[a:b].copy())
    return Recording(source=str(p), fps=float(fps), tracks=tracks)


def _checked_rows(
    text: str, p: Path
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Frames, ids and positions of ``text``, sorted by (id, frame); every line checked
    with a message naming the line and field of the first problem (``load_eth_ucy``)."""
    rows: list[tuple[int, int, float, float, int]] = []
    for lineno, line in enumerate(_LINE_BREAK.split(text), start=1):
        stripped = line.strip(" \t")
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{p}:{lineno}"
        tokens = _FIELD_SEPARATOR.split(stripped)
        if len(tokens) != 4:
            raise DataError(f"{where}: expected 4 fields 'frame id x y', got {len(tokens)}")
        rows.append(
            (
                _parse_int(tokens[0], "1 (frame)", where),
                _parse_int(tokens[1], "2 (pedestrian id)", where),
                _parse_float(tokens[2], "3 (x)", where),
                _parse_float(tokens[3], "4 (y)", where),
                lineno,
            )
        )
    if not rows:
        raise DataError(f"{p}: no observations (the file is empty or holds only comments "
                        f"and blank lines)")
    frames = np.array([r[0] for r in rows], dtype=np.int64)
    pids = np.array([r[1] for r in rows], dtype=np.int64)
    xy = np.array([(r[2], r[3]) for r in rows], dtype=np.float64)
    order = np.lexsort((frames, pids))
    frames, pids, xy = frames[order], pids[order], xy[order]
    lines = np.array([r[4] for r in rows], dtype=np.int64)[order]
    dup = np.flatnonzero((np.diff(pids) == 0) & (np.diff(frames) == 0))
    if len(dup):
        i = int(dup[0])
        raise DataError(
            f"{p}:{int(lines[i + 1])}: pedestrian {int(pids[i])} appears twice in frame "
            f"{int(frames[i])} (first on line {int(lines[i])})"
        )
    return frames, pids, xy


#: Line ends: ``\n``, ``\r\n`` or ``\r`` (``str.splitlines`` also breaks at form feeds,
#: U+0085 or U+2028, which a comment may hold: the rest became a bad data line).
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
#: Fields are separated by spaces and tabs only (the files are ASCII).
_FIELD_SEPARATOR = re.compile(r"[ \t]+")

#: The characters of a text :func:`_fast_rows` reads: printable ASCII, tab and line
#: ends (``str.splitlines`` also breaks lines at other control characters).
_PLAIN = re.compile(r"[\x20-\x7e\t\r\n]*")
#: A finite decimal number as the recordings write it (no nan, inf or hex).
#: The digits before and after the point are matched one way only, so that a long
#: malformed line fails in time linear in its length.
_DECIMAL = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
#: A line that is blank, a comment, or four such numbers.
_LINE = re.compile(
    rf"[ \t]*(?:#.*|{_DECIMAL}[ \t]+{_DECIMAL}[ \t]+{_DECIMAL}[ \t]+{_DECIMAL}[ \t]*)?"
)


def _fast_rows(
    text: str,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None:
    """What :func:`_checked_rows` returns, parsed in bulk, or ``None`` if anything might
    be wrong with ``text`` (then the line-by-line check finds it and says where).

    Only a text whose every line is blank, a comment or four finite decimal numbers (a
    regular expression per line), whose frames and ids are integers below
    ``2**53`` in magnitude and where no pedestrian appears twice in a frame is read
    here: on it both paths give the same arrays (a test checks it on generated texts).
    Twice as fast as the checked path (45 against 85 ms on a 21,813-line recording).
    """
    if not _PLAIN.fullmatch(text):
        return None
    lines = _LINE_BREAK.split(text)
    if not all(map(_LINE.fullmatch, lines)):
        return None
    body = [line for line in lines if line.lstrip(" \t")[:1] not in ("", "#")]
    if not body:
        return None
    values = np.array(" ".join(body).split(), dtype=np.float64).reshape(-1, 4)
    ids = values[:, :2]
    if (not np.all(np.isfinite(values)) or np.any(np.abs(ids) >= MAX_RECORDED_INT)
            or np.any(ids != np.floor(ids))):  # fmt: skip
        return None
    frames, pids = ids[:, 0].astype(np.int64), ids[:, 1].astype(np.int64)
    order = np.lexsort((frames, pids))
    frames, pids, xy = frames[order], pids[order], values[order, 2:]
    if np.any((np.diff(pids) == 0) & (np.diff(frames) == 0)):
        return None
    return frames, pids, np.ascontiguousarray(xy)


#: Longest time between two observations of one pedestrian, seconds: a longer gap is
#: taken as another walk under the same id, which resampling would bridge by a straight
#: line. One rule for every reader: ``intent-eval`` and a scenario's recorded human.
MAX_GAP_S = 60.0


class RecordingWarning(UserWarning):
    """A recording that reads, but probably not as its author meant (its frame step)."""


#: The observation interval of the ETH/UCY files, seconds (frames step 10 at 25 fps).
ETH_UCY_STEP_S = 0.4


def frame_step_note(recording: Recording) -> str | None:
    """A note when the recording's observations are not 0.2-1.0 s apart, else ``None``.

    Frames are read at ``recording.fps`` (:data:`ETH_UCY_FPS` unless given) and the
    shared files step 10 frames (0.4 s) between a pedestrian's observations. A file
    numbered frame by frame (step 1) at another frame rate reads as walkers ten times
    faster, silently (an audit kept 28 of 148 walkers of such a copy of zara01); one
    numbered at step 2 kept no walker at all, and the message did not say why. The
    median interval over all pedestrians outside 0.2-1.0 s gets a note naming the frame
    rate used and how to give the right one.
    """
    steps = [np.diff(t.t) for t in recording.values() if len(t.t) > 1]
    if not steps:
        return None
    dt = float(np.median(np.concatenate(steps)))
    if 0.2 <= dt <= 1.0:
        return None
    frames = dt * recording.fps
    return (f"a pedestrian is observed every {dt:.3g} s (a median frame step of {frames:.3g} "
            f"at {recording.fps:g} frames/s); ETH/UCY files step 10 frames at 25 frames/s, "
            f"0.4 s: if this file's frames are numbered at another rate, give it (--fps, "
            f"or a recorded human's fps:), else the walkers are read at the wrong speed")


def check_gaps(track: Track, source: str | Path,
               error: type[Exception] = DataError) -> None:
    """Refuse a track with a gap longer than :data:`MAX_GAP_S` between two observations.

    Parameters
    ----------
    track : Track
        The recorded trajectory.
    source : str or Path
        The recording, for the message.
    error : type of Exception, default DataError
        The error raised.

    Raises
    ------
    error
        Naming the pedestrian, the gap in seconds and the two frames around it.
    """
    if len(track.t) < 2:
        return
    gaps = np.diff(track.t)
    i = int(np.argmax(gaps))
    if gaps[i] > MAX_GAP_S:
        a, b = int(track.frames[i]), int(track.frames[i + 1])
        raise error(
            f"{source}: pedestrian {track.pid} is not seen for {gaps[i]:.6g} s, between "
            f"frames {a} and {b} (at most {MAX_GAP_S:g} s; {b - a} frames read at "
            f"{(b - a) / gaps[i]:.6g} frames/s): an id used again for a later walk? Give "
            "each walk its own id (or, if the frame rate is wrong, give the recording's "
            "own: fps, --fps)"
        )


def resample_track(track: Track, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Resample a track to the planner's step by linear interpolation in time.

    Parameters
    ----------
    track : Track
        The recorded trajectory.
    dt : float
        The planner's step ``Δt``, seconds.

    Returns
    -------
    t : ndarray of float64, shape (n,)
        ``t_0 + j Δt`` for ``j = 0 .. floor((t_end - t_0) / Δt)``, seconds.
    xy : ndarray of float64, shape (n, 2)
        Interpolated positions, metres.

    Raises
    ------
    DataError
        If ``dt`` is not a positive finite number.
    ResourceError
        If the resampled track would exceed the memory limit (:mod:`uascollab.resources`).
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise DataError(f"dt must be a positive finite number, got {dt!r}")
    n_f = track.duration / dt + 1e-9
    check_memory(n_f * 48.0, f"resampling pedestrian {track.pid} ({track.duration:.6g} s "
                 f"at dt={dt:g} s)")
    n = math.floor(n_f) + 1
    t = track.t[0] + dt * np.arange(n, dtype=np.float64)
    x = np.interp(t, track.t, track.xy[:, 0])
    y = np.interp(t, track.t, track.xy[:, 1])
    return t, np.stack([x, y], axis=1)
