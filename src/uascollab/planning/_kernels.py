"""Optional numba kernel for the backward induction (same maths as ``solve.py``).

numba is optional: :data:`HAVE_NUMBA` says whether it imported, and
:func:`backward_induction` in :mod:`uascollab.planning.solve` falls back to numpy
otherwise. The kernel fuses the nine moves, the discount and the cost of one layer in a
single pass over the cells, so each value is read and written once per layer.

Move masks are packed into one ``uint16`` per cell: bit ``a`` (0..7) set when action
``a`` lands on its target, bit 8 (:data:`STATE_BIT`) set on cells of the state set.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError

STATE_BIT = 256

numba: Any
_bi_kernel: Any
try:  # pragma: no cover - exercised only where numba is installed
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False


def pack_flags(allowed: NDArray[np.bool_]) -> NDArray[np.uint16]:
    """Pack ``allowed`` of shape (9, n_x, n_y) into ``uint16`` flags of shape (n_x, n_y)."""
    weights = (1 << np.arange(9, dtype=np.uint16)).astype(np.uint16)
    return np.tensordot(weights, allowed.astype(np.uint16), axes=(0, 0)).astype(np.uint16)


def _bi_kernel_py(cost: Any, flags: Any, g: Any, inv: Any, out: Any) -> None:  # pragma: no cover
    n_tau, nx, ny = cost.shape
    inf = np.inf
    last = n_tau - 1
    for x in range(nx):
        for y in range(ny):
            if flags[x, y] & 256:
                out[last, x, y] = cost[last, x, y] * inv
            else:
                out[last, x, y] = inf
    for t in range(n_tau - 2, -1, -1):
        for x in range(nx):
            for y in range(ny):
                f = flags[x, y]
                if (f & 256) == 0:
                    out[t, x, y] = inf
                    continue
                m = out[t + 1, x, y]
                if f & 1:
                    m = min(m, out[t + 1, x + 1, y])
                if f & 2:
                    m = min(m, out[t + 1, x + 1, y + 1])
                if f & 4:
                    m = min(m, out[t + 1, x, y + 1])
                if f & 8:
                    m = min(m, out[t + 1, x - 1, y + 1])
                if f & 16:
                    m = min(m, out[t + 1, x - 1, y])
                if f & 32:
                    m = min(m, out[t + 1, x - 1, y - 1])
                if f & 64:
                    m = min(m, out[t + 1, x, y - 1])
                if f & 128:
                    m = min(m, out[t + 1, x + 1, y - 1])
                out[t, x, y] = cost[t, x, y] + g * m


if HAVE_NUMBA:  # pragma: no cover - depends on the environment
    _bi_kernel = numba.njit(cache=True, nogil=True)(_bi_kernel_py)
else:  # pragma: no cover
    _bi_kernel = None


def backward_induction_numba(
    cost: NDArray[np.floating],
    flags: NDArray[np.uint16],
    gamma: float,
    out: NDArray[np.floating],
) -> NDArray[np.floating]:
    """Run the fused kernel; ``cost`` and ``out`` C-contiguous, same dtype, (n_tau, n_x, n_y).

    Raises
    ------
    PlanningError
        If numba is not installed (callers check :data:`HAVE_NUMBA` first).
    """
    if _bi_kernel is None:  # pragma: no cover
        raise PlanningError("backend 'numba' requested but numba is not installed")
    kind = cost.dtype.type
    _bi_kernel(cost, flags, kind(gamma), kind(1.0 / (1.0 - gamma)), out)
    return out
