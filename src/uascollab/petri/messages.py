"""Messages of rule violations: the rule, the transition, the place and the marking."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import short_repr
from uascollab.petri.firing import Mode
from uascollab.petri.marking import Kind, Marking, _rule5_mask

__all__ = ["describe", "disabled_reason", "rule5_reason", "short"]

#: The longest quoted value in a message (ids and attributes can be megabytes long).
SHORT_MAX = 40


def short(value: object) -> str:
    """A bounded ``repr`` of ``value``, at most :data:`SHORT_MAX` characters
    (:func:`uascollab.errors.short_repr`)."""
    return short_repr(value, SHORT_MAX)


def describe(places: Sequence[str], marking: Marking) -> str:
    """The non-zero counts of a marking, for messages."""
    return str(marking.as_dict(places))


def disabled_reason(
    places: Sequence[str], marking: Marking, mode: Mode, transition: str, rule: str
) -> str:
    """Why ``mode`` cannot fire at ``marking``: the rule, transition, place and marking."""
    kind = mode.kind
    have = marking.of(kind)
    stacked = marking.stacked()
    n = len(places)
    for cols, vals, test, name in (
        (mode.inhibit_cols, mode.inhibit_vals, "<", "inhibitor"),
        (mode.read_cols, mode.read_vals, ">=", "read"),
    ):
        for col, w in zip(cols, vals, strict=True):
            ok = stacked[col] < w if test == "<" else stacked[col] >= w
            if not ok:
                who = "M_H" if col < n else "M_U"
                return (
                    f"{rule}: transition {transition!r} is not enabled for a {kind.value}: "
                    f"its {name} arc from place {places[int(col) % n]!r} needs "
                    f"{who} {test} {int(w)}, the place holds {who}={int(stacked[col])}; "
                    f"marking {describe(places, marking)}"
                )
    if mode.dependency:
        total = marking.human + marking.uas
        for p, w in zip(mode.dep_places, mode.dep_weights, strict=True):
            if total[p] < w:
                return (
                    f"Rule 4: dependency transition {transition!r} needs {int(w)} "
                    f"co-worker(s) of either kind at place {places[p]!r}, which holds "
                    f"M_H={int(marking.human[p])}, M_U={int(marking.uas[p])}; "
                    f"marking {describe(places, marking)}"
                )
        names = [places[p] for p in mode.dep_places]
        return (
            f"Rule 4: dependency transition {transition!r} fired for a {kind.value} needs a "
            f"{kind.value} co-worker at one of its input places {names}; "
            f"marking {describe(places, marking)}"
        )
    sym = "M_H" if kind is Kind.HUMAN else "M_U"
    wsym = "W_H" if kind is Kind.HUMAN else "W_U"
    off = 0 if kind is Kind.HUMAN else len(places)
    for col, w in zip(mode.pre_cols, mode.pre_vals, strict=True):
        p = int(col) - off
        if have[p] < w:
            return (
                f"{rule}: transition {transition!r} is not enabled for a {kind.value}: "
                f"place {places[p]!r} holds {sym}={int(have[p])} < "
                f"{wsym}={int(w)}; marking {describe(places, marking)}"
            )
    raise AssertionError("mode reported disabled but every input place suffices")


def rule5_reason(
    places: Sequence[str],
    before: NDArray[np.integer],
    after: NDArray[np.integer],
    transition: str,
    kind: Kind,
) -> str:
    """Why the supervisor refuses a firing: the place where Rule 5 would break."""
    n = len(places)
    bad = _rule5_mask(after[:n], after[n:])
    added = (after[:n] > before[:n]) | (after[n:] > before[n:])
    p = int(np.flatnonzero(bad & added)[0])
    return (
        f"Rule 5: firing {transition!r} for a {kind.value} would put M_H={int(after[p])}, "
        f"M_U={int(after[n + p])} at place {places[p]!r} (at most 2 co-workers where a "
        f"UAS is); marking {describe(places, Marking(before[:n], before[n:]))}"
    )
