"""numba kernels for the backward induction (same maths, same bits as ``solve.py``).

:data:`HAVE_NUMBA` says whether numba imported; :func:`backward_induction` in
:mod:`uascollab.planning.solve` falls back to numpy otherwise.

Two kernels, each in a serial and a multi-threaded variant:

* :func:`backward_induction_numba` runs Eq. 24 on a materialised cost array;
* :func:`fused_backward_induction` builds the cost of Eq. 23 on the fly,
  ``C = float(heat · w) + base`` rounded exactly as :meth:`CostModel.build` does, so the
  cost array is never written: one pass reads the heat map once and writes the values
  once.

Each layer is computed row by row, in two vectorisable passes over a row: the minimum
over the nine successors into a scratch row (branch-free: a move whose flag is clear
reads ``+inf`` through a select), then ``C + γ m`` (or ``+inf`` off the state set). Rows
``x = 0`` and ``x = n_x - 1`` read a valid neighbour row in place of the missing one
(discarded by the select, as the flags of off-grid moves are clear); only the first and
last column take the per-flag branches. Every operation, and its order, is the one of
the numpy backend, so the results are bit-identical (tested).

Threads (opt-in, :func:`default_threads`) split each layer into contiguous bands of rows
(``prange`` over bands). A cell's value depends only on the previous layer, so the
result does not depend on the number of threads or on the split (tested).

Move masks are packed into one ``uint16`` per cell: bit ``a`` (0..7) set when action
``a`` lands on its target, bit 8 (:data:`STATE_BIT`) set on cells of the state set.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError

STATE_BIT = 256
#: Cells per layer from which the multi-threaded kernels are used (when >1 thread).
PARALLEL_MIN_CELLS = 20_000

numba: Any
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


# --- kernel bodies (plain Python; compiled below when numba is present) ---------------


def _edge_min(nxt: Any, xm: int, x: int, xp: int, f: Any, y: int) -> Any:  # pragma: no cover
    """Minimum over the allowed successors of cell ``(x, y)``, branching on each flag."""
    m = nxt[x, y]
    if f & 1:
        v = nxt[xp, y]
        m = v if v < m else m
    if f & 2:
        v = nxt[xp, y + 1]
        m = v if v < m else m
    if f & 4:
        v = nxt[x, y + 1]
        m = v if v < m else m
    if f & 8:
        v = nxt[xm, y + 1]
        m = v if v < m else m
    if f & 16:
        v = nxt[xm, y]
        m = v if v < m else m
    if f & 32:
        v = nxt[xm, y - 1]
        m = v if v < m else m
    if f & 64:
        v = nxt[x, y - 1]
        m = v if v < m else m
    if f & 128:
        v = nxt[xp, y - 1]
        m = v if v < m else m
    return m


def _row_min(mrow: Any, nxt: Any, flags: Any, x: int, inf: Any) -> None:  # pragma: no cover
    """``mrow[y] = min_a V(F((x, y), a), τ + 1)`` over row ``x``; ``nxt`` is layer τ + 1.

    Arrays are indexed directly (no per-row views, hence no reference counting).
    """
    nx, ny = nxt.shape
    xm = x - 1 if x > 0 else x  # stand-ins are never selected (their flags are clear)
    xp = x + 1 if x < nx - 1 else x
    mrow[0] = _edge_min(nxt, xm, x, xp, flags[x, 0], 0)
    if ny > 1:
        mrow[ny - 1] = _edge_min(nxt, xm, x, xp, flags[x, ny - 1], ny - 1)
    for y in range(1, ny - 1):
        f = flags[x, y]
        m = nxt[x, y]
        v = nxt[xp, y] if f & 1 else inf
        m = v if v < m else m
        v = nxt[xp, y + 1] if f & 2 else inf
        m = v if v < m else m
        v = nxt[x, y + 1] if f & 4 else inf
        m = v if v < m else m
        v = nxt[xm, y + 1] if f & 8 else inf
        m = v if v < m else m
        v = nxt[xm, y] if f & 16 else inf
        m = v if v < m else m
        v = nxt[xm, y - 1] if f & 32 else inf
        m = v if v < m else m
        v = nxt[x, y - 1] if f & 64 else inf
        m = v if v < m else m
        v = nxt[xp, y - 1] if f & 128 else inf
        m = v if v < m else m
        mrow[y] = m


def _cost_rows(cost: Any, flags: Any, g: Any, inv: Any, inf: Any, out: Any, t: int,
               x_lo: int, x_hi: int, mrow: Any) -> None:  # pragma: no cover
    """Rows ``x_lo..x_hi-1`` of layer ``t`` from a materialised cost."""
    ny = out.shape[2]
    if t == out.shape[0] - 1:
        for x in range(x_lo, x_hi):
            for y in range(ny):
                out[t, x, y] = cost[t, x, y] * inv if flags[x, y] & 256 else inf
        return
    nxt = out[t + 1]
    for x in range(x_lo, x_hi):
        _row_min(mrow, nxt, flags, x, inf)
        for y in range(ny):
            out[t, x, y] = cost[t, x, y] + g * mrow[y] if flags[x, y] & 256 else inf


def _fused_rows(heat: Any, x0: int, y0: int, base: Any, weight: Any, flags: Any, g: Any,
                inv: Any, inf: Any, out: Any, t: int, x_lo: int, x_hi: int,
                mrow: Any) -> None:  # pragma: no cover
    """Rows of layer ``t`` with the cost of Eq. 23 built in place: ``f(heat·w) + base``.

    ``heat · w`` is computed in the promoted type of the two (as numpy's multiply) and
    rounded to the values' dtype before ``base`` is added (as ``CostModel.build``).
    """
    ny = out.shape[2]
    kind = out.dtype.type
    # unsigned offsets: numba then emits no negative-index wraparound, so the heat row
    # is read as contiguous vectors (not gathered)
    ux = np.uint64(x0)
    uy = np.uint64(y0)
    if t == out.shape[0] - 1:
        for x in range(x_lo, x_hi):
            for y in range(ny):
                c = kind(heat[t, ux + np.uint64(x), uy + np.uint64(y)] * weight[x, y]) + base[x, y]
                out[t, x, y] = c * inv if flags[x, y] & 256 else inf
        return
    nxt = out[t + 1]
    for x in range(x_lo, x_hi):
        _row_min(mrow, nxt, flags, x, inf)
        for y in range(ny):
            c = kind(heat[t, ux + np.uint64(x), uy + np.uint64(y)] * weight[x, y]) + base[x, y]
            out[t, x, y] = c + g * mrow[y] if flags[x, y] & 256 else inf


def _bands(nx: int, n_bands: int, i: int) -> tuple[int, int]:  # pragma: no cover
    return (i * nx) // n_bands, ((i + 1) * nx) // n_bands


def _cost_serial(cost: Any, flags: Any, g: Any, inv: Any, inf: Any,
                 out: Any) -> None:  # pragma: no cover
    mrow = np.empty(out.shape[2], out.dtype)
    for t in range(out.shape[0] - 1, -1, -1):
        _cost_rows_nb(cost, flags, g, inv, inf, out, t, 0, out.shape[1], mrow)


def _cost_parallel(cost: Any, flags: Any, g: Any, inv: Any, inf: Any, out: Any,
                   n_bands: int) -> None:  # pragma: no cover
    nx = out.shape[1]
    for t in range(out.shape[0] - 1, -1, -1):
        for i in numba.prange(n_bands):
            lo, hi = _bands_nb(nx, n_bands, i)
            mrow = np.empty(out.shape[2], out.dtype)
            _cost_rows_nb(cost, flags, g, inv, inf, out, t, lo, hi, mrow)


def _fused_serial(heat: Any, x0: int, y0: int, base: Any, weight: Any, flags: Any, g: Any,
                  inv: Any, inf: Any, out: Any) -> None:  # pragma: no cover
    mrow = np.empty(out.shape[2], out.dtype)
    for t in range(out.shape[0] - 1, -1, -1):
        _fused_rows_nb(heat, x0, y0, base, weight, flags, g, inv, inf, out, t, 0,
                       out.shape[1], mrow)


def _fused_parallel(heat: Any, x0: int, y0: int, base: Any, weight: Any, flags: Any, g: Any,
                    inv: Any, inf: Any, out: Any, n_bands: int) -> None:  # pragma: no cover
    nx = out.shape[1]
    for t in range(out.shape[0] - 1, -1, -1):
        for i in numba.prange(n_bands):
            lo, hi = _bands_nb(nx, n_bands, i)
            mrow = np.empty(out.shape[2], out.dtype)
            _fused_rows_nb(heat, x0, y0, base, weight, flags, g, inv, inf, out, t, lo, hi,
                           mrow)


_cost_rows_nb: Any = None
_fused_rows_nb: Any = None
_bands_nb: Any = None
_kernels: dict[str, Any] = {}
if HAVE_NUMBA:  # pragma: no cover - depends on the environment
    _jit = numba.njit(cache=True, nogil=True)
    _par = numba.njit(cache=True, nogil=True, parallel=True)
    # helpers inlined at numba-IR level: array views then need no reference counting
    _inl = numba.njit(inline="always")
    _edge_min = _inl(_edge_min)
    _row_min = _inl(_row_min)
    _bands_nb = _inl(_bands)
    _cost_rows_nb = _inl(_cost_rows)
    _fused_rows_nb = _inl(_fused_rows)
    _kernels = {
        "cost_serial": _jit(_cost_serial),
        "cost_parallel": _par(_cost_parallel),
        "fused_serial": _jit(_fused_serial),
        "fused_parallel": _par(_fused_parallel),
    }


def default_threads(cells_per_layer: int) -> int:
    """Bands of rows per layer when the caller does not say: serial unless asked for.

    Threads are used only when ``NUMBA_NUM_THREADS`` is set in the environment (then
    :func:`numba.get_num_threads`, which :func:`numba.set_num_threads` can lower) and the
    layer has at least :data:`PARALLEL_MIN_CELLS` cells. Serial by default because the
    kernel joins its threads once per layer: on a shared 2-core machine a descheduled
    thread stalls every layer (measured 20-30x slower with a busy co-tenant), and sweeps
    already run one process per core.
    """
    if not HAVE_NUMBA or "NUMBA_NUM_THREADS" not in os.environ:
        return 1
    if cells_per_layer < PARALLEL_MIN_CELLS:
        return 1
    return max(1, int(numba.get_num_threads()))


def _n_bands(out: NDArray[np.floating], threads: int | None) -> int:
    """Bands of rows per layer (1: the serial kernel)."""
    n = default_threads(out.shape[1] * out.shape[2]) if threads is None else int(threads)
    return max(1, min(n, out.shape[1]))


def _consts(out: NDArray[np.floating], gamma: float) -> tuple[Any, Any, Any]:
    kind = out.dtype.type
    return kind(gamma), kind(1.0 / (1.0 - gamma)), kind(np.inf)


def _need_numba() -> None:
    if not _kernels:  # pragma: no cover
        raise PlanningError("backend 'numba' requested but numba is not installed")


def backward_induction_numba(
    cost: NDArray[np.floating],
    flags: NDArray[np.uint16],
    gamma: float,
    out: NDArray[np.floating],
    threads: int | None = None,
) -> NDArray[np.floating]:
    """Run the kernel; ``cost`` and ``out`` C-contiguous, same dtype, (n_tau, n_x, n_y).

    Parameters
    ----------
    threads : int, optional
        Bands of rows per layer (``1``: the serial kernel). Default:
        :func:`default_threads`.

    Raises
    ------
    PlanningError
        If numba is not installed (callers check :data:`HAVE_NUMBA` first).
    """
    _need_numba()
    g, inv, inf = _consts(out, gamma)
    bands = _n_bands(out, threads)
    if bands == 1:
        _kernels["cost_serial"](cost, flags, g, inv, inf, out)
    else:
        _kernels["cost_parallel"](cost, flags, g, inv, inf, out, bands)
    return out


def fused_backward_induction(
    heat: NDArray[np.floating],
    offset: tuple[int, int],
    base: NDArray[np.floating],
    weight: NDArray[np.floating],
    flags: NDArray[np.uint16],
    gamma: float,
    out: NDArray[np.floating],
    threads: int | None = None,
) -> NDArray[np.floating]:
    """Backward induction with the cost of Eq. 23 built on the fly (never materialised).

    The values equal, bit for bit, ``backward_induction(C, ...)`` with
    ``C = CostModel.build(heat)``, i.e. ``C = (heat[:, x0 + x, y0 + y] · w).astype(dtype)
    + base``.

    Parameters
    ----------
    heat : ndarray, shape (n_tau, N_x, N_y), float32 or float64, C-contiguous
        The whole grid's heat map; the box starts at ``offset``.
    offset : tuple of int
        ``(x0, y0)``, the box's corner in ``heat``.
    base, weight : ndarray, shape (n_x, n_y), dtype of ``out``
        ``CostModel.base`` and ``CostModel.weight``.
    flags : ndarray of uint16, shape (n_x, n_y)
        :func:`pack_flags` of the move masks.
    gamma : float
        Discount in [0, 1) (checked by the caller).
    out : ndarray, shape (n_tau, n_x, n_y), C-contiguous
        Values, written in place and returned.
    threads : int, optional
        As in :func:`backward_induction_numba`.
    """
    _need_numba()
    g, inv, inf = _consts(out, gamma)
    bands = _n_bands(out, threads)
    x0, y0 = int(offset[0]), int(offset[1])
    if bands == 1:
        _kernels["fused_serial"](heat, x0, y0, base, weight, flags, g, inv, inf, out)
    else:
        _kernels["fused_parallel"](heat, x0, y0, base, weight, flags, g, inv, inf, out, bands)
    return out
