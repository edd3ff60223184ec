"""uascollab: safe collaboration between multicopter UAS and human co-workers.

The pipeline follows Rastgoftar, *Safe Human-UAS Collaboration From High-Level Planning
to Low-Level Tracking* (IEEE T-ASE, 2025): a Petri net models the task flow, perception
learns each human's distraction and intention, a non-stationary MDP plans the UAS's
next cell, and a minimum-snap trajectory is tracked by feedback linearization.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("uascollab")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
