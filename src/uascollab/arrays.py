"""Checks of arrays entering a stage from outside it (heat maps, observations, waypoints).

Each stage checks its inputs once, at its boundary, so that a NaN or an infinity never
travels silently into a computation (``np.argmin`` picks the first NaN, for example).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from uascollab.errors import UascollabError


def require_finite(
    array: ArrayLike, name: str, error: type[UascollabError] = UascollabError
) -> None:
    """Raise ``error`` if ``array`` holds a NaN or an infinity.

    Parameters
    ----------
    array : array_like
        Numeric array.
    name : str
        The array's name in messages (``"heat"``, ``"waypoints_m"``).
    error : type of UascollabError
        Exception class raised with one message naming the array, the first bad index,
        its value and how many entries are bad.

    Examples
    --------
    >>> require_finite([1.0, float("nan")], "heat")
    Traceback (most recent call last):
    ...
    uascollab.errors.UascollabError: heat[1] is NaN (1 of 2 entries not finite)
    """
    a = np.asarray(array)
    if a.dtype.kind not in "fc":
        return
    ok = np.isfinite(a)
    if bool(ok.all()):
        return
    bad = np.argwhere(~ok)
    idx = tuple(int(i) for i in bad[0])
    where = "[" + ", ".join(str(i) for i in idx) + "]" if idx else ""
    value = a[idx]
    text = "NaN" if np.isnan(value) else ("inf" if np.real(value) > 0 else "-inf")
    raise error(f"{name}{where} is {text} ({len(bad)} of {a.size} entries not finite)")
