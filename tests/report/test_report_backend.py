"""Importing the report selects Agg only when no backend was asked for."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# ``dict.__getitem__`` reads the backend setting without triggering matplotlib's automatic
# resolution, so an unresolved backend reads as matplotlib's sentinel, not as a name.
CODE = ("import matplotlib\n"
        "raw = lambda: dict.__getitem__(matplotlib.rcParams, 'backend')\n"
        "print(repr(raw().lower()) if isinstance(raw(), str) else 'unset')\n"
        "import uascollab.report\n"
        "print(repr(raw().lower()) if isinstance(raw(), str) else 'unset')\n")


@pytest.mark.parametrize(("env_backend", "before", "after"),
                         [(None, "unset", "'agg'"), ("svg", "'svg'", "'svg'")])
def test_backend_choice(env_backend: str | None, before: str, after: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if env_backend is not None:
        env["MPLBACKEND"] = env_backend
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip().splitlines() == [before, after]
