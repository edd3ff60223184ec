"""Skips for optional extras that must not be imported plainly in a test.

``pytest.importorskip("pysocialforce")`` imports PySocialForce as it is: its import sets
the root logger to DEBUG with a console handler and opens ``file.log`` in the current
folder (``docs/humans.md``). Once that had happened, every later test ran with DEBUG
logging (a Dask test then saw distributed's records, as under ``-v``, and failed in
some orders of a long run) and the repository got a ``file.log``. The project imports
it through :func:`uascollab.humans.social_force.require_pysocialforce`, which keeps
those side effects out; tests skip through the same function.
"""

from __future__ import annotations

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
