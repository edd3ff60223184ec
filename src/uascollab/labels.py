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


def figure_labels(names: list[str], limit: int = FIGURE_LABEL_CHARS) -> list[str]:
    """:func:`figure_label` of each of ``names``, distinct where the names are.

    Two long names that share their start and their end would get the same label; those
    get their 1-based position in ``names`` appended (``" #2"``), within ``limit``.

    Parameters
    ----------
    names : list of str
        The names shown together (one legend, one set of ticks or panels).
    limit : int
        Most characters of each label.

    Examples
    --------
    >>> figure_labels(["north_wing_operator_A_night", "north_wing_operator_B_night"], 12)
    ['nort…ight #1', 'nort…ight #2']
    >>> figure_labels(["biwi_hotel", "crowds_zara01"])
    ['biwi_hotel', 'crowds_zara01']
    """
    labels = [figure_label(n, limit) for n in names]
    seen: dict[str, set[str]] = {}
    for n, lab in zip(names, labels, strict=True):
        seen.setdefault(lab, set()).add(n)
    out = []
    for i, (n, lab) in enumerate(zip(names, labels, strict=True)):
        if len(seen[lab]) > 1:
            tag = f" #{i + 1}"
            lab = figure_label(n, max(3, limit - len(tag))) + tag
        out.append(lab)
    return out
