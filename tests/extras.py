"""Skips for optional extras that must not be imported plainly in a test.

``pytest.importorskip("pysocialforce")`` imports PySocialForce as it is: its import sets
the root logger to DEBUG with a console handler and opens ``file.log`` in the current
folder (``docs/humans.md``). Once that had happened, every later test ran with DEBUG
logging (a Dask test then saw distributed's records, as under ``-v``, and failed in
some orders of a long run) and the repository got a ``file.log``. The project imports
it through :func:`uascollab.humans.social_force.require_pysocialforce`, which keeps
those side effects out; tests skip through the same function.

pm4py (only the interoperability tests use it) adds a process-wide
``warnings.filterwarnings("ignore", category=scipy.optimize.OptimizeWarning)`` when it is
imported (``pm4py/util/lp/variants/scipy_solver.py``, pm4py 2.7): every later test would
have run with scipy's optimisation warnings hidden. :func:`needs_pm4py` imports it with
the warnings filters restored afterwards; it leaves the logging configuration, the
matplotlib backend and the rcParams as they were (checked in a fresh interpreter by
``tests/petri/test_pm4py_interop.py``).
"""

from __future__ import annotations

import importlib
import warnings
from types import ModuleType

import pytest


def needs_social_force() -> ModuleType:
    """PySocialForce imported without its logging side effects, or the test skipped."""
    from uascollab.errors import MissingDependencyError
    from uascollab.humans.social_force import require_pysocialforce

    try:
        return require_pysocialforce()
    except MissingDependencyError as exc:
        pytest.skip(str(exc))


def needs_pm4py() -> ModuleType:
    """pm4py imported without its change to the warnings filters, or the tests skipped.

    Usable at a module's top level (the whole module is then skipped) and in a test.
    """
    with warnings.catch_warnings():  # restores warnings.filters on leaving
        try:
            return importlib.import_module("pm4py")
        except ImportError as exc:
            pytest.skip(
                f"pm4py is not installed (pip install pm4py, or the dev extra): {exc}",
                allow_module_level=True,
            )
