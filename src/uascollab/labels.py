"""Names a user chose, shortened for figures (no dependencies: any stage may use it)."""

from __future__ import annotations

#: Longest name a figure shows whole (a recording, a human, a scenario); a longer one
#: keeps its start and its end.
FIGURE_LABEL_CHARS = 28


def figure_label(name: str, limit: int = FIGURE_LABEL_CHARS) -> str:
    """``name`` for a figure: whole when short, else its start and end around ``…``.

    A long name as a tick label, a legend entry or a panel title pushed the constrained
    layout out of the figure (titles over the panels, a name across its own row).

    Parameters
    ----------
    name : str
        The name as the user wrote it (files and tables keep it whole).
    limit : int
        Most characters shown, ``…`` included (at least 3).

    Examples
    --------
    >>> figure_label("biwi_hotel")
    'biwi_hotel'
    >>> figure_label("forklift_operator_north_wing_night_shift", 20)
    'forklift_o…ght_shift'
    """
    limit = max(3, int(limit))
    if len(name) <= limit:
        return name
    tail = (limit - 1) // 2
    return name[: limit - 1 - tail] + "…" + name[-tail:]
