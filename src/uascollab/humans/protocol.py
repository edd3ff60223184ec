"""The :class:`HumanMotion` protocol: how the simulation moves a human co-worker.

A motion model is told where a leg starts and ends (:meth:`HumanMotion.start_leg`),
then asked once per discrete step ``k`` for the human's next cell
(:meth:`HumanMotion.step`) until :attr:`HumanMotion.arrived` is true. Every model is
seeded and deterministic: the same seed and the same calls give the same cells.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray


@runtime_checkable
class HumanMotion(Protocol):
    """A human co-worker's motion over the grid, one cell per discrete step.

    Cells are 0-based ``(ix, iy)`` int64 pairs (``docs/CONVENTIONS.md``). Register a
    model with :func:`~uascollab.humans.register_human_motion`.

    Examples
    --------
    A walker that jumps straight to its destination:

    >>> import numpy as np
    >>> class Teleport:
    ...     def start_leg(self, origin, destination, k):
    ...         self.goal = np.asarray(destination, dtype=np.int64)
    ...     def step(self):
    ...         return self.goal
    ...     @property
    ...     def arrived(self):
    ...         return True
    >>> w = Teleport()
    >>> w.start_leg((0, 0), (3, 4), 0)
    >>> w.step().tolist(), isinstance(w, HumanMotion)
    ([3, 4], True)
    """

    def start_leg(self, origin: ArrayLike, destination: ArrayLike, k: int) -> None:
        """Begin a leg from ``origin`` (shape (2,), cell) to ``destination`` at step ``k``."""
        ...

    def step(self) -> NDArray[np.int64]:
        """Advance one discrete step; return the human's cell, shape (2,), int64."""
        ...

    @property
    def arrived(self) -> bool:
        """Whether the human is at the destination of the current leg."""
        ...
