"""The workplace: grid cells ``D``, obstacles ``O``, cell <-> metre conversion and A*."""

from uascollab.workplace.astar import astar, path_length
from uascollab.workplace.grid import ACTION_DELTAS, ACTIONS, Grid, octile_distance

__all__ = ["ACTIONS", "ACTION_DELTAS", "Grid", "astar", "octile_distance", "path_length"]
