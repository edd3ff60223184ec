"""The workplace: grid cells ``D``, obstacles ``O``, cell <-> metre conversion, the move
rule (no corner cutting), the MNS offsets (Eq. 14) and A*."""

from uascollab.workplace.astar import astar, path_length
from uascollab.workplace.grid import (
    ACTION_DELTAS,
    ACTIONS,
    Grid,
    legal_move,
    mns_offsets,
    octile_distance,
)

__all__ = [
    "ACTIONS",
    "ACTION_DELTAS",
    "Grid",
    "astar",
    "legal_move",
    "mns_offsets",
    "octile_distance",
    "path_length",
]
