"""Numba's on-disk cache for kernels that call kernels of other files.

``numba.njit(cache=True)`` keys a cached kernel on the SHA-256 of *its own* source file
(numba 0.68; older versions on its modification time). A kernel that calls a jitted
function of another module keeps the callee it was compiled with: after an upgrade that
changed only the callee's file, ``control/_fast_track.py``'s flight loop kept flying the
previous control law (a fresh-clone CI run caught it, the yaw-error fix of
``control/_laws.py`` being ignored by the cached loop).

:func:`refresh_when_changed` stores, beside the kernel's cache, the digest of the files
it depends on, and empties the kernel's cache index when that digest changes, so the
kernel is compiled afresh once (and cached again).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["dependency_digest", "refresh_when_changed"]


def dependency_digest(*modules: ModuleType) -> str:
    """SHA-256 (hex) of the source files of ``modules``, in the order given."""
    h = hashlib.sha256()
    for module in modules:
        source = getattr(module, "__file__", None)
        if source is None:  # pragma: no cover - a module without a file (frozen)
            h.update(module.__name__.encode())
            continue
        h.update(Path(source).read_bytes())
    return h.hexdigest()


def refresh_when_changed(kernel: Any, *modules: ModuleType) -> bool:
    """Empty ``kernel``'s numba cache if the files of ``modules`` changed since it was
    cached (see the module docstring).

    Parameters
    ----------
    kernel : numba Dispatcher
        A ``numba.njit(cache=True)`` kernel whose code calls jitted functions of
        ``modules``.
    *modules : module
        The modules it calls into.

    Returns
    -------
    bool
        True if the cache was emptied (the next call compiles the kernel afresh).
        Nothing happens (False) for a kernel without an on-disk cache, or when the
        digest is unchanged. A cache folder that cannot be written is left to numba,
        which then compiles in memory as it does anyway.
    """
    cache = getattr(kernel, "_cache", None)
    folder = getattr(cache, "cache_path", None)
    flush = getattr(cache, "flush", None)
    func = getattr(kernel, "py_func", None)
    if not folder or flush is None or func is None:
        return False
    stamp = Path(folder) / f"{func.__module__}.{func.__qualname__}.deps"
    digest = dependency_digest(*modules)
    try:
        if stamp.read_text(encoding="ascii") == digest:
            return False
    except (OSError, UnicodeDecodeError):
        pass
    try:
        flush()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest, encoding="ascii")
    except OSError:
        pass
    return True
