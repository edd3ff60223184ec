"""Replay of a recorded pedestrian as a :class:`~uascollab.humans.HumanMotion`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import require_finite
from uascollab.errors import HumanMotionError
from uascollab.humans.recordings import Recording, check_gaps, resample_track
from uascollab.humans.scene import SceneMapping
from uascollab.workplace import Grid


class RecordedWalker:
    """Serves one recorded pedestrian's cells, one per discrete step.

    The leg of a recorded walker is the recording itself: :meth:`start_leg` accepts
    only the recording's first cell as ``origin`` and its last cell as ``destination``
    (read them from :attr:`origin` and :attr:`destination`), so a scenario cannot
    silently teleport a replayed person.

    Parameters
    ----------
    cells : array_like of int, shape (n, 2)
        The pedestrian's cell at each planner step from departure (``n >= 1``), for
        example ``SceneMapping.to_cells`` of a resampled track
        (:meth:`from_recording`).
    grid : Grid, optional
        If given, every cell must be on it and free of obstacles.

    Raises
    ------
    HumanMotionError
        If ``cells`` is empty or not of shape (n, 2), or a cell is off the grid or on
        an obstacle.
    """

    def __init__(self, cells: ArrayLike, grid: Grid | None = None) -> None:
        c = np.array(cells, dtype=np.int64, copy=True)
        if c.ndim != 2 or c.shape[1] != 2 or len(c) == 0:
            raise HumanMotionError(f"cells must have shape (n, 2) with n >= 1, got {c.shape}")
        if grid is not None:
            bad = first_blocked(c, grid)
            if bad is not None:
                i, why = bad
                raise HumanMotionError(
                    f"recorded cell {tuple(int(v) for v in c[i])} (0-based; "
                    f"[{c[i, 0] + 1}, {c[i, 1] + 1}] in a scenario file) at step {i} is {why}"
                )
        c.setflags(write=False)
        self.cells: NDArray[np.int64] = c
        self._j = 0
        self._k = 0
        self._steps = 0
        self._started = False

    @classmethod
    def from_recording(
        cls, recording: Recording, pid: int, mapping: SceneMapping, dt: float
    ) -> RecordedWalker:
        """The walker of pedestrian ``pid``, resampled to ``dt`` seconds, on ``mapping.grid``.

        Raises
        ------
        HumanMotionError
            If ``pid`` is not in the recording, or its track has a gap longer than
            :data:`~uascollab.humans.recordings.MAX_GAP_S` (another walk under the id).
        """
        if pid not in recording:
            raise HumanMotionError(f"pedestrian id {pid} is not in {recording.source}")
        check_gaps(recording[pid], recording.source, HumanMotionError)
        _, xy = resample_track(recording[pid], dt)
        return cls(mapping.to_cells(xy), grid=mapping.grid)

    @classmethod
    def placed_at(
        cls,
        recording: Recording,
        pid: int,
        grid: Grid,
        start: ArrayLike,
        dt: float,
        offset: ArrayLike = (0.0, 0.0),
    ) -> RecordedWalker:
        """Pedestrian ``pid`` replayed on a scenario's grid, starting at cell ``start``.

        Placement (used by the closed loop): the track is resampled to ``dt`` seconds,
        translated rigidly so that its first sample lies at the centre of ``start`` plus
        ``offset`` metres, and mapped to the nearest cells (``Grid.to_cell``); metres
        stay metres, so the grid's cell size sets the scale (:func:`placed_cells`). An
        ``offset`` that takes the first cell off ``start`` makes :attr:`origin` differ
        from ``start``, and :meth:`start_leg` from ``start`` then raises (a scenario
        refuses such an offset at validation).

        Raises
        ------
        HumanMotionError
            If ``pid`` is not in the recording, its track has a gap longer than
            :data:`~uascollab.humans.recordings.MAX_GAP_S`, ``offset`` is not finite, or a
            placed cell is off the grid or on an obstacle.
        """
        return cls(placed_cells(recording, pid, grid, start, dt, offset), grid=grid)

    def nearest_place(
        self, places: Sequence[str], cells: Mapping[str, tuple[int, int]]
    ) -> str:
        """The place of ``places`` whose cell is nearest (Euclidean, in cells) to where the
        recording ends, the first of equals: a recorded person's Petri destination.

        Parameters
        ----------
        places : sequence of str
            The candidates, for example ``R_H(p)``; at least one.
        cells : mapping of str to (int, int)
            0-based cell of every place.
        """
        if not places:
            raise HumanMotionError("no place to end the recording at (an empty R_H)")
        end = self.cells[-1]
        dist = [float(np.hypot(*(np.asarray(cells[p]) - end))) for p in places]
        return places[int(np.argmin(dist))]

    @property
    def origin(self) -> NDArray[np.int64]:
        """First recorded cell, shape (2,)."""
        return self.cells[0].copy()

    @property
    def destination(self) -> NDArray[np.int64]:
        """Last recorded cell, shape (2,)."""
        return self.cells[-1].copy()

    @property
    def k(self) -> int:
        """The discrete step of the cell last returned."""
        return self._k + self._steps

    def start_leg(self, origin: ArrayLike, destination: ArrayLike, k: int) -> None:
        """Start the replay at step ``k`` (the first :meth:`step` gives ``cells[1]``).

        Raises
        ------
        HumanMotionError
            If ``origin`` or ``destination`` differ from the recording's first or last cell.
        """
        o = np.asarray(origin, dtype=np.int64).reshape(2)
        g = np.asarray(destination, dtype=np.int64).reshape(2)
        for name, given, rec in (("origin", o, self.cells[0]), ("destination", g, self.cells[-1])):
            if not np.array_equal(given, rec):
                raise HumanMotionError(
                    f"{name} {tuple(int(v) for v in given)} does not match the recording's "
                    f"{name} cell {tuple(int(v) for v in rec)}"
                )
        self._j = 0
        self._steps = 0
        self._k = int(k)
        self._started = True

    @property
    def arrived(self) -> bool:
        """Whether the whole recording has been served (``True`` before :meth:`start_leg`)."""
        if not self._started:
            return True
        return self._j >= len(self.cells) - 1

    def step(self) -> NDArray[np.int64]:
        """The next recorded cell, shape (2,); the last one is held after the end."""
        self._require_leg()
        self._steps += 1
        self._j = min(self._j + 1, len(self.cells) - 1)
        return self.cells[self._j].copy()

    def _require_leg(self) -> None:
        if not self._started:
            raise HumanMotionError("start_leg() must be called before using the walker")


def placed_cells(
    recording: Recording,
    pid: int,
    grid: Grid,
    start: ArrayLike,
    dt: float,
    offset: ArrayLike = (0.0, 0.0),
) -> NDArray[np.int64]:
    """The 0-based cells of pedestrian ``pid`` placed at cell ``start``, shape (n, 2).

    The placement of :meth:`RecordedWalker.placed_at`, without its check that every cell
    is free (:func:`first_blocked` finds the first that is not). Cell ``j`` is where the
    person is ``j`` steps of ``dt`` after departure; cell 0 is ``start`` when ``offset``
    stays within half a cell of its centre.

    Raises
    ------
    HumanMotionError
        If ``pid`` is not in the recording, its track has a gap longer than
        :data:`~uascollab.humans.recordings.MAX_GAP_S`, ``offset`` is not finite, or the
        track reaches farther than 1e12 m.
    """
    if pid not in recording:
        raise HumanMotionError(f"pedestrian id {pid} is not in {recording.source}")
    require_finite(np.asarray(offset, dtype=np.float64), "offset", HumanMotionError)
    check_gaps(recording[pid], recording.source, HumanMotionError)
    _, xy = resample_track(recording[pid], dt)
    anchor = grid.to_metres(np.asarray(start, dtype=np.int64)) + np.asarray(offset, float)
    placed = xy - xy[0] + anchor
    require_finite(placed, "placed track (metres)", HumanMotionError)
    reach = float(np.abs(placed).max())
    if reach > 1e12:  # cells would not fit an int64: off any grid
        raise HumanMotionError(
            f"the placed track of pedestrian {pid} reaches {reach:.3g} m, off the grid"
        )
    return grid.to_cell(placed)


def first_blocked(cells: ArrayLike, grid: Grid) -> tuple[int, str] | None:
    """The first of ``cells`` (shape (n, 2), 0-based) that is not free, and why.

    Returns
    -------
    tuple of (int, str) or None
        Its index and ``"off the NXxNY grid"`` or ``"on an obstacle"``; ``None`` if
        every cell is free.
    """
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    bad = np.flatnonzero(~grid.is_free(c))
    if not len(bad):
        return None
    i = int(bad[0])
    inside = bool(grid.in_bounds(c[i]))
    return i, ("on an obstacle" if inside else f"off the {grid.n_x}x{grid.n_y} grid")
