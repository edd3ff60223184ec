"""Numba caches of kernels that call kernels of other files are refreshed when those
files change (a fresh-clone CI run flew an old control law from a cache otherwise)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numba

from uascollab._jitcache import dependency_digest, refresh_when_changed


def _module(path: Path, name: str, text: str):  # type: ignore[no-untyped-def]
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_a_cached_caller_sees_its_changed_callee(tmp_path: Path) -> None:
    """Two files as in the project: ``caller`` is cached by numba, ``callee`` changes.
    Without the refresh the cached caller kept returning the old callee's value."""
    callee_text = "import numba\n@numba.njit(cache=True)\ndef f(x):\n    return x + {k}\n"
    caller_text = (
        "import numba\nfrom callee_jc import f\nfrom uascollab._jitcache import "
        "refresh_when_changed\nimport callee_jc\n@numba.njit(cache=True)\ndef g(x):\n"
        "    return f(x) * 10\nrefresh_when_changed(g, callee_jc)\n")
    try:
        _module(tmp_path / "callee_jc.py", "callee_jc", callee_text.format(k=1))
        caller = _module(tmp_path / "caller_jc.py", "caller_jc", caller_text)
        assert caller.g(1) == 20
        # a new version of the callee only (same caller file): a new process imports both
        for name in ("callee_jc", "caller_jc"):
            del sys.modules[name]
        _module(tmp_path / "callee_jc.py", "callee_jc", callee_text.format(k=2))
        caller = _module(tmp_path / "caller_jc.py", "caller_jc", caller_text)
        assert caller.g(1) == 30  # 20 from the stale cache without the refresh
        assert refresh_when_changed(caller.g, sys.modules["callee_jc"]) is False  # recorded
    finally:
        for name in ("callee_jc", "caller_jc"):
            sys.modules.pop(name, None)


def test_digest_follows_the_bytes(tmp_path: Path) -> None:
    a = _module(tmp_path / "dig_a.py", "dig_a", "x = 1\n")
    first = dependency_digest(a)
    (tmp_path / "dig_a.py").write_text("x = 2\n")
    assert dependency_digest(a) != first
    sys.modules.pop("dig_a", None)


def test_a_kernel_without_a_disk_cache_is_left_alone() -> None:
    @numba.njit
    def h(x: float) -> float:
        return x

    assert refresh_when_changed(h, sys.modules[__name__]) is False
