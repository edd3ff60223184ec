"""Memory estimates and bounds of the reachability analysis and the synthesis.

The analysis keeps every reachable marking, so its memory grows with their number;
``--limit`` bounds the number, :func:`default_max_bytes` (``--max-memory``) the bytes.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from uascollab.errors import PetriNetError
from uascollab.petri.messages import short

if TYPE_CHECKING:
    from uascollab.petri.net import PetriNet

__all__ = [
    "bytes_per_marking",
    "check_max_bytes",
    "default_max_bytes",
    "format_bytes",
    "format_over",
    "memory_error",
]

_DTYPE = np.int16


def default_max_bytes() -> int:
    """The default memory bound of a reachability analysis, in bytes.

    A quarter of the machine's physical memory, at most 2 GiB (2 GiB when the
    physical memory cannot be read).
    """
    cap = 2 << 30
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return cap
    return int(min(cap, max(total // 4, 64 << 20)))


def bytes_per_marking(n_places: int, key_columns: int | None = None) -> int:
    """Estimated bytes one stored marking costs during and after exploration.

    The stacked int16 row (kept in its level and again in the final array), its
    bytes key in the set of seen markings (the ``key_columns`` columns a firing can
    change, default all, as a ``bytes`` object: 33 bytes of header, plus about 40
    bytes of hash-table slot), and the parent, firing and depth entries (8 bytes
    each, twice while the levels are joined).
    """
    item = np.dtype(_DTYPE).itemsize
    key = (2 * n_places if key_columns is None else key_columns) * item
    return 2 * 2 * n_places * item + key + 33 + 40 + 48


def format_bytes(n: float) -> str:
    """``n`` bytes for people (binary prefixes)."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")  # pragma: no cover


def check_max_bytes(max_bytes: int | None) -> int:
    """``max_bytes``, or the default when None; refuses values below 1 byte."""
    if max_bytes is None:
        return default_max_bytes()
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int | np.integer) or max_bytes < 1:
        raise PetriNetError(f"memory limit must be a number of bytes >= 1, got {max_bytes!r}")
    return int(max_bytes)


def format_over(need: int, limit: int) -> tuple[str, str]:
    """``need`` and ``limit`` for people, in exact bytes when the rounded forms agree."""
    a, b = format_bytes(need), format_bytes(limit)
    if a == b:
        return f"{need} bytes", f"{limit} bytes"
    return a, b


def memory_error(
    net: PetriNet, count: int, need: int, max_bytes: int, per_marking: int
) -> PetriNetError:
    """The refusal: the markings found, the estimate, the limit, and what to change.

    Parameters
    ----------
    net : PetriNet
        The net explored.
    count : int
        Markings found when the estimate passed the limit.
    need : int
        The estimate, in bytes.
    max_bytes : int
        The limit, in bytes.
    per_marking : int
        Bytes per marking of a whole check with ``--limit L``: ``L * per_marking``
        bounds the estimate (when no unexplored marking enables more firings than
        the explored ones). The advice is ``--limit max_bytes // per_marking``, or,
        when not one marking fits, a ``--max-memory`` of ``per_marking``.
    """
    per_marking = max(int(per_marking), 1)
    fit = min(max_bytes // per_marking, max(count - 1, 1))
    est, lim = format_over(need, max_bytes)
    head = (
        f"reachability of net {short(net.name)} ({net.n_places} places) stopped after "
        f"{count} markings: going on needs an estimated {est} (up to about "
        f"{format_bytes(per_marking)} per marking), over the memory limit of {lim}"
    )
    if max_bytes // per_marking < 1:
        return PetriNetError(
            f"{head}; not one marking fits: raise --max-memory to at least "
            f"{per_marking} bytes"
        )
    return PetriNetError(
        f"{head}; about {fit} markings fit: lower --limit to {fit} or raise --max-memory"
    )
