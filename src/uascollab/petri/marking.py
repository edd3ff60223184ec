"""Co-worker kinds and markings of the human-UAS Petri net (Section II).

A marking is the pair ``(M_H, M_U)`` of the paper's tuple
``PN = (P, T, E_H, E_U, W_H, W_U, M_H, M_U)``: how many human and how many UAS
co-workers stand at each place (workstation). Rule 1 requires both to be
non-negative; :class:`Marking` enforces that on construction.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import broadcastable
from uascollab.errors import PetriNetError, RuleViolation

__all__ = ["KINDS", "Kind", "Marking", "rule5_mask"]


class Kind(enum.StrEnum):
    """The kind of a co-worker, and so of a token, an arc and a firing."""

    HUMAN = "human"
    UAS = "uas"


#: Both kinds in the order used for stacked state vectors ``[M_H, M_U]``.
KINDS: tuple[Kind, Kind] = (Kind.HUMAN, Kind.UAS)


def _as_counts(values: ArrayLike, name: str) -> NDArray[np.int64]:
    arr = np.array(values, dtype=np.int64, copy=True).reshape(-1)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Marking:
    """An immutable marking ``(M_H, M_U)`` over the places of one net.

    Parameters
    ----------
    human : array_like of int, shape (n_places,)
        ``M_H(p)``, the number of human co-workers at each place, in the order of
        ``PetriNet.places``.
    uas : array_like of int, shape (n_places,)
        ``M_U(p)``, the number of UAS co-workers at each place.

    Raises
    ------
    RuleViolation
        If a count is negative (Rule 1) or the two arrays differ in length.

    Notes
    -----
    Markings compare equal and hash alike when both count vectors are equal, so they
    can be used as dictionary keys and set members.
    """

    human: NDArray[np.int64]
    uas: NDArray[np.int64]
    _key: bytes = field(init=False, repr=False, compare=False)

    def __init__(self, human: ArrayLike, uas: ArrayLike) -> None:
        h = _as_counts(human, "human")
        u = _as_counts(uas, "uas")
        if h.shape != u.shape:
            raise RuleViolation(
                f"marking: human counts have {h.size} places but UAS counts have {u.size}"
            )
        for name, arr in (("M_H", h), ("M_U", u)):
            if arr.size and int(arr.min()) < 0:
                i = int(np.argmin(arr))
                raise RuleViolation(
                    f"Rule 1: {name} at place index {i} is {int(arr[i])}; markings are "
                    "never negative"
                )
        object.__setattr__(self, "human", h)
        object.__setattr__(self, "uas", u)
        object.__setattr__(self, "_key", h.tobytes() + u.tobytes())

    @classmethod
    def from_mappings(
        cls,
        places: Sequence[str],
        human: Mapping[str, int] | None = None,
        uas: Mapping[str, int] | None = None,
    ) -> Marking:
        """Build a marking from ``{place: count}`` mappings (absent places hold 0).

        Raises
        ------
        RuleViolation
            If a mapping names a place not in ``places`` or a count is negative.
        """
        index = {p: i for i, p in enumerate(places)}
        arrays = []
        for name, mapping in (("human", human or {}), ("uas", uas or {})):
            arr = np.zeros(len(places), dtype=np.int64)
            for place, count in mapping.items():
                if place not in index:
                    raise RuleViolation(f"marking: {name} count given for unknown place {place!r}")
                arr[index[place]] = int(count)
            arrays.append(arr)
        return cls(arrays[0], arrays[1])

    def of(self, kind: Kind) -> NDArray[np.int64]:
        """The counts of one kind, shape (n_places,)."""
        return self.human if Kind(kind) is Kind.HUMAN else self.uas

    def stacked(self) -> NDArray[np.int64]:
        """The state vector ``[M_H, M_U]``, shape (2 n_places,)."""
        return np.concatenate([self.human, self.uas])

    def as_dict(self, places: Sequence[str]) -> dict[str, dict[str, int]]:
        """Non-zero counts as ``{"human": {place: n}, "uas": {place: n}}``."""
        return {
            kind.value: {p: int(c) for p, c in zip(places, self.of(kind), strict=True) if c}
            for kind in KINDS
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Marking):
            return NotImplemented
        return self._key == other._key

    def __hash__(self) -> int:
        return hash(self._key)

    def __repr__(self) -> str:
        return f"Marking(human={self.human.tolist()}, uas={self.uas.tolist()})"


def rule5_mask(human: NDArray[np.integer], uas: NDArray[np.integer]) -> NDArray[np.bool_]:
    """Places where Rule 5 (Eq. 10) is broken.

    Eq. 10 allows any number of humans where no UAS is, and requires
    ``M_U(p) + M_H(p) <= 2`` wherever ``M_U(p) > 0`` (Regulations 1-3; Regulation 3,
    at most two UAS where no human is, is the same inequality with ``M_H(p) = 0``).

    Parameters
    ----------
    human, uas : ndarray of int, shape (..., n_places)
        Human and UAS counts; leading axes broadcast (for example a batch of markings).

    Returns
    -------
    ndarray of bool, shape (..., n_places)
        True where the place violates Rule 5.

    Raises
    ------
    PetriNetError
        If ``human`` or ``uas`` is not integers (booleans are not counts) or their shapes
        do not broadcast (checks of dtype and shape only, O(1)).
    """
    hh, uu = np.asarray(human), np.asarray(uas)
    for name, a in (("human", hh), ("uas", uu)):
        if a.dtype.kind not in "iu":
            raise PetriNetError(f"{name} must be integer token counts, got {a.dtype} of "
                                f"shape {a.shape}")
    broadcastable(hh, uu, "human", "uas", PetriNetError, over="places")
    return _rule5_mask(hh, uu)


def _rule5_mask(human: NDArray[np.integer], uas: NDArray[np.integer]) -> NDArray[np.bool_]:
    """:func:`rule5_mask` unchecked, for the net's own markings (every firing and every
    step of a simulation, every batch of a reachability search)."""
    return (uas > 0) & (uas + human > 2)
