"""The UAS's guards in the closed loop: the Rule-5 supervisor (Eq. 10) and the MNS shield.

(The Petri net's own supervisor synthesis is :mod:`uascollab.petri.supervisor`; this
module turns it, or Rule 5 at entry, into a map of cells for the planner.)

Both return a boolean map of the cells the UAS may not enter at the current step; the
planner then takes its best allowed action (``O`` stays allowed unless the current cell
is itself unsafe and a safe move exists).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uascollab.petri import Kind, Marking, PetriNet, UasSupervisor
from uascollab.petri.marking import _rule5_mask
from uascollab.workplace import ACTION_DELTAS, Grid

#: Predicted occupancy above which the MNS shield keeps the UAS out of a cell.
SHIELD_EPS = 1e-9


def rule5_blocked_cells(
    net: PetriNet,
    marking: Marking,
    cells: dict[str, tuple[int, int]],
    shape: tuple[int, int],
    current_place: str,
    goal: str,
    uas_transition: str,
    synthesized: UasSupervisor | None = None,
) -> NDArray[np.bool_]:
    """The Rule-5 supervisor's map of workstation cells the UAS may not enter now.

    The goal is blocked when firing the UAS's transition would break Rule 5 (Eq. 10);
    any other workstation ``p`` the UAS would pass through is blocked when Rule 5
    would break with the UAS there (:func:`breaks_rule5_with_uas`).
    """
    blocked = np.zeros(shape, dtype=bool)
    index = {p: i for i, p in enumerate(net.places)}
    for p, c in cells.items():
        if p == current_place:
            continue
        if p == goal:
            if synthesized is not None:
                blocked[c] = not synthesized.allows(marking, uas_transition, Kind.UAS)
            else:
                blocked[c] = net.would_violate_rule5(marking, uas_transition, Kind.UAS)
        else:
            blocked[c] = breaks_rule5_with_uas(marking, index[p])
    return blocked


def breaks_rule5_with_uas(marking: Marking, i: int) -> bool:
    """Whether Rule 5 (Eq. 10, :func:`~uascollab.petri.rule5_mask`) breaks at place
    ``i`` once the UAS is counted there too."""
    return bool(_rule5_mask(marking.human[i], marking.uas[i] + 1))


def shield_cells(
    grid: Grid, uas: NDArray[np.int64], next_heat: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """The MNS shield: cells a human may occupy at the next step (predicted occupancy > 0).

    If every cell the UAS can reach in one move (staying included) may be occupied, the
    least-occupied of them are left open, so the UAS escapes to the safest cell instead
    of waiting for a human to walk into it.

    Parameters
    ----------
    grid : Grid
    uas : ndarray of int, shape (2,)
        The UAS's cell.
    next_heat : ndarray, shape (n_x, n_y)
        Predicted human occupancy at ``k + 1`` (MDP layer 2).
    """
    mask = np.asarray(next_heat > SHIELD_EPS)
    targets = uas[None, :] + ACTION_DELTAS
    legal = grid.move_allowed(uas[None, :], ACTION_DELTAS)
    t = targets[legal]
    if mask[t[:, 0], t[:, 1]].all():
        occ = next_heat[t[:, 0], t[:, 1]]
        best = t[occ <= occ.min() + SHIELD_EPS]
        mask = mask.copy()
        mask[best[:, 0], best[:, 1]] = False
    return mask


def rule5_broken(net: PetriNet, marking: Marking, place_at: str | None) -> bool:
    """Whether Rule 5 is broken now, counting the UAS as present at ``place_at``."""
    if not net.rule5_ok(marking):
        return True
    if place_at is None:
        return False
    return breaks_rule5_with_uas(marking, net.places.index(place_at))
