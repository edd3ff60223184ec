"""Checks of arrays entering a stage from outside it (heat maps, observations, waypoints).

Each stage checks its inputs once, at its boundary, so that a NaN or an infinity never
travels silently into a computation (``np.argmin`` picks the first NaN, for example).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import UascollabError, short_repr


def require_finite(
    array: ArrayLike, name: str, error: type[UascollabError] = UascollabError,
    *, allow_posinf: bool = False, allow_neginf: bool = False,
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
    allow_posinf : bool, default False
        Whether ``+inf`` is allowed (a planner cost: a cell never to be entered).
    allow_neginf : bool, default False
        Whether ``-inf`` is allowed (a log-weight: probability 0).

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
    if allow_posinf or allow_neginf:
        if allow_posinf and allow_neginf:
            ok = ~np.isnan(a)
        else:
            ok |= np.isposinf(a) if allow_posinf else np.isneginf(a)
        if bool(ok.all()):
            return
    bad = np.argwhere(~ok)
    idx = tuple(int(i) for i in bad[0])
    where = "[" + ", ".join(str(i) for i in idx) + "]" if idx else ""
    value = a[idx]
    text = "NaN" if np.isnan(value) else ("inf" if np.real(value) > 0 else "-inf")
    raise error(f"{name}{where} is {text} ({len(bad)} of {a.size} entries not finite)")


def _shown(value: object) -> str:
    """``value`` for a message: an array by its dtype and shape (its repr spans lines)."""
    if isinstance(value, np.ndarray) and value.ndim > 0:
        return f"a {value.dtype} array of shape {value.shape}"
    return short_repr(value)


def _shape_text(shape: tuple[int | None, ...], leading: bool) -> str:
    dims = ", ".join("n" if d is None else str(d) for d in shape)
    if leading:
        return f"(..., {dims})" if dims else "(...)"
    return f"({dims},)" if len(shape) == 1 else f"({dims})"


def real_array(
    value: object,
    name: str,
    error: type[UascollabError] = UascollabError,
    *,
    shape: tuple[int | None, ...] | None = None,
    leading: bool = False,
    finite: bool = True,
    nonempty: bool = False,
) -> NDArray[np.float64]:
    """``value`` as a float64 array after the checks of a public function's argument.

    Refused, each with one ``error`` naming ``name``: ``None``, a string, booleans (a
    boolean is not a number), anything whose entries are not real numbers, a shape other
    than ``shape`` and, with ``finite``, a NaN or an infinity (:func:`require_finite`).

    Parameters
    ----------
    value : object
        The argument as given.
    name : str
        The argument's name in messages (``"angles"``).
    error : type of UascollabError
        Exception class raised.
    shape : tuple of int or None, optional
        Required shape, ``None`` for a free dimension; with ``leading`` these are the
        trailing dimensions and any leading ones broadcast (``(..., 3)``).
    leading : bool, default False
        Whether ``shape`` gives only the trailing dimensions.
    finite : bool, default True
        Whether NaN and ±inf are refused.
    nonempty : bool, default False
        Whether an array without entries is refused.

    Examples
    --------
    >>> real_array([0.0, 1.0], "angles", shape=(3,), leading=True)
    Traceback (most recent call last):
    ...
    uascollab.errors.UascollabError: angles must have shape (..., 3), got shape (2,)
    """
    if value is None or isinstance(value, str | bytes):
        raise error(f"{name} must be an array of numbers, got {short_repr(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise error(f"{name} must be an array of numbers, got {short_repr(value)}") from None
    if raw.dtype.kind not in "iuf":
        what = "booleans" if raw.dtype.kind == "b" else f"dtype {raw.dtype}"
        raise error(f"{name} must hold real numbers, got {what} (shape {raw.shape})")
    if shape is not None:
        tail = raw.shape[raw.ndim - len(shape):] if raw.ndim >= len(shape) else None
        ok = tail is not None and (leading or raw.ndim == len(shape)) and all(
            d is None or d == t for d, t in zip(shape, tail, strict=True))
        if not ok:
            raise error(f"{name} must have shape {_shape_text(shape, leading)}, "
                        f"got shape {raw.shape}")
    if nonempty and raw.size == 0:
        raise error(f"{name} must not be empty, got shape {raw.shape}")
    out = np.asarray(raw, dtype=np.float64)
    if finite:
        require_finite(out, name, error)
    return out


def broadcastable(a: NDArray[np.generic], b: NDArray[np.generic], name_a: str, name_b: str,
                  error: type[UascollabError] = UascollabError, *, over: str = ""
                  ) -> None:
    """Raise ``error`` naming both arguments if the shapes of ``a`` and ``b`` do not
    broadcast (``over``: what the dimensions run over, for the message).

    Examples
    --------
    >>> broadcastable(np.zeros((2, 3)), np.zeros((4, 3)), "angles", "rates")
    Traceback (most recent call last):
    ...
    uascollab.errors.UascollabError: angles and rates must broadcast, got shapes (2, 3) and (4, 3)
    """
    try:
        np.broadcast_shapes(a.shape, b.shape)
    except ValueError:
        where = f" over {over}" if over else ""
        raise error(f"{name_a} and {name_b} must broadcast{where}, got shapes {a.shape} "
                    f"and {b.shape}") from None


def real_number(
    value: object,
    name: str,
    error: type[UascollabError] = UascollabError,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a float if it is one finite real number within the bounds given.

    A Python or NumPy int or float (or a 0-d array of one) is accepted; a boolean, a
    string, ``None``, an array of several numbers, NaN or ±inf raise ``error`` naming
    ``name`` and the value. ``low`` and ``high`` are inclusive unless ``low_open`` or
    ``high_open``.

    Examples
    --------
    >>> real_number(0.5, "gamma", low=0.0, high=1.0, high_open=True)
    0.5
    >>> real_number(True, "gamma")
    Traceback (most recent call last):
    ...
    uascollab.errors.UascollabError: gamma must be a finite real number, got True
    """
    arr = None if isinstance(value, str | bytes | bool | np.bool_) or value is None \
        else np.asarray(value)
    if arr is None or arr.ndim != 0 or arr.dtype.kind not in "iuf" \
            or not np.isfinite(arr):
        raise error(f"{name} must be a finite real number, got {_shown(value)}")
    v = float(arr)
    below = low is not None and (v <= low if low_open else v < low)
    above = high is not None and (v >= high if high_open else v > high)
    if below or above:
        lo = "(-inf" if low is None else ("(" if low_open else "[") + f"{low:g}"
        hi = "inf)" if high is None else f"{high:g}" + (")" if high_open else "]")
        raise error(f"{name} must lie in {lo}, {hi}, got {_shown(value)}")
    return v


def integer(
    value: object,
    name: str,
    error: type[UascollabError] = UascollabError,
    *,
    low: int | None = None,
    high: int | None = None,
) -> int:
    """``value`` as an int if it is one integer in ``[low, high]`` (inclusive).

    A Python or NumPy integer (or a 0-d array of one) is accepted; a boolean, a float
    (even ``2.0``: an index or a count is not a measurement), a string or ``None`` raise
    ``error`` naming ``name`` and the value.

    Examples
    --------
    >>> integer(2.5, "n_bins", low=1)
    Traceback (most recent call last):
    ...
    uascollab.errors.UascollabError: n_bins must be an integer, got 2.5
    """
    arr = None if isinstance(value, str | bytes | bool | np.bool_) or value is None \
        else np.asarray(value)
    if arr is None or arr.ndim != 0 or arr.dtype.kind not in "iu":
        raise error(f"{name} must be an integer, got {_shown(value)}")
    v = int(arr)
    if (low is not None and v < low) or (high is not None and v > high):
        lo = "-inf" if low is None else str(low)
        hi = "inf" if high is None else str(high)
        raise error(f"{name} must lie in [{lo}, {hi}], got {v}")
    return v
