"""The human-UAS Petri net of Section II: incidence matrices, derived sets, Rules 1-5.

The net is stored as data (DESIGN.md, example 1): pre- and post-incidence matrices
``Pre_k, Post_k`` of shape (n_places, n_transitions) for each co-worker kind
``k in {human, uas}``, with ``Pre_k[p, zeta] = W_k(p, zeta)`` and
``Post_k[p, zeta] = W_k(zeta, p)`` (0 where there is no arc). Enabling and firing are
array operations on them (:mod:`uascollab.petri.firing`).

Readings of the paper taken here (see ``docs/paper-readings.md``):

* ``N_U(p)`` (Def. 2, Eq. 4) mirrors Def. 1: the out-neighbour transitions of ``p``.
* ``E'`` (Def. 3, Eq. 5) holds the arcs of *cyclic* constructs, per kind: the pairs
  ``(p, zeta)`` with both ``(p, zeta)`` and ``(zeta, p)`` in ``E_k``.
* ``R_k(p)`` (Defs. 4-5, Eqs. 6-7) are the places ``p'`` reached through a transition
  of ``N_k(p)`` by an arc of ``E_k`` that is not cyclic.
* Rule 5 (Eq. 10): see :func:`uascollab.petri.marking.rule5_mask`. The supervisor
  (:meth:`PetriNet.would_violate_rule5`) disables a firing whose result breaks Rule 5
  at a place to which the firing adds co-workers; a violation elsewhere was there
  before the firing and is not the firing's doing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PetriNetError, RuleViolation
from uascollab.petri.firing import Mode, apply_mode
from uascollab.petri.marking import KINDS, Kind, Marking, _rule5_mask
from uascollab.petri.memory import default_max_bytes, format_bytes
from uascollab.petri.messages import describe, disabled_reason, rule5_reason
from uascollab.petri.messages import short as _short

if TYPE_CHECKING:
    from uascollab.petri.constructs import Construct

__all__ = ["ARC_TYPES", "MAX_COUNT", "Arc", "ExtendedArc", "PetriNet"]

#: An arc ``(source, target, weight)``; source and target are a place and a transition.
Arc = tuple[str, str, int]

#: The largest token count and arc weight the net accepts: the reachability analysis
#: stores markings as int16 (:mod:`uascollab.petri.reachability`).
MAX_COUNT = int(np.iinfo(np.int16).max)

#: The arc types beyond ordinary arcs, with their standard semantics
#: (:mod:`uascollab.petri.firing`).
ARC_TYPES = ("inhibitor", "read", "reset")


@dataclass(frozen=True)
class ExtendedArc:
    """An inhibitor, read (test) or reset arc from a place to a transition.

    Attributes
    ----------
    type : {"inhibitor", "read", "reset"}
        Inhibitor: the transition fires only while ``M_k(place) < weight``. Read: it
        needs ``M_k(place) >= weight`` and moves nothing. Reset: firing empties
        ``M_k(place)``.
    place, transition : str
        The arc's ends (always place -> transition).
    weight : int
        Its weight (1 for reset arcs, whose weight has no meaning).
    kind : Kind
        Whose tokens ``M_k`` the arc tests or empties. The arc applies to every firing
        mode of the transition, whoever fires it.
    """

    type: str
    place: str
    transition: str
    weight: int
    kind: Kind


def _check_ids(ids: Sequence[str], what: str) -> list[str]:
    out = []
    for i in ids:
        if not isinstance(i, str) or not i:
            raise PetriNetError(f"{what} id {_short(i)} must be a non-empty string")
        out.append(i)
    return out



def _columns(
    matrix: NDArray[np.int64], n_t: int
) -> list[tuple[NDArray[np.intp], NDArray[np.int64]]]:
    """Per transition ``t``, the places with a nonzero ``matrix[:, t]`` (ascending) and
    those entries, from one ``nonzero`` pass over the (n_p, n_t) matrix."""
    places, trans = np.nonzero(matrix)
    order = np.argsort(trans, kind="stable")  # places stay ascending within a column
    places, trans = places[order].astype(np.intp), trans[order]
    weights = matrix[places, trans]
    bounds = np.searchsorted(trans, np.arange(n_t + 1))
    return [(places[bounds[t]:bounds[t + 1]], weights[bounds[t]:bounds[t + 1]])
            for t in range(n_t)]

class PetriNet:
    """A Petri net with separate human and UAS arcs and markings (Section II).

    Parameters
    ----------
    places : sequence of str
        Place ids (workstations), unique.
    transitions : sequence of str
        Transition ids, unique and distinct from the place ids.
    human_arcs, uas_arcs : sequence of (str, str, int)
        Arcs ``(source, target, weight)`` of ``E_H`` and ``E_U`` with weights
        ``W_H``, ``W_U`` (Assumptions 1-2 take them equal to 1). One end is a place,
        the other a transition.
    marking_human, marking_uas : mapping of str to int
        Initial markings ``M_H`` and ``M_U``; absent places hold 0.
    name : str, optional
        A label, used by PNML export.
    extended_arcs : sequence of ExtendedArc, optional
        Inhibitor, read and reset arcs (TAPAAL, PIPE, SNAKES); ignored by the
        constructs of Fig. 1, applied by firing and reachability.
    final_markings : sequence of (mapping, mapping), optional
        Final markings ``(M_H, M_U)`` as ``{place: count}`` pairs (pm4py/ProM nets
        carry them); kept for reports and PNML export, unused by the firing rules.

    Raises
    ------
    PetriNetError
        For duplicate or empty ids, an arc to an unknown node, a place-place or
        transition-transition arc, a repeated arc of one kind, a weight below 1 or
        above :data:`MAX_COUNT`, a marking of an unknown place or a negative,
        non-integer or too large count.
    """

    def __init__(
        self,
        places: Sequence[str],
        transitions: Sequence[str],
        human_arcs: Sequence[Arc],
        uas_arcs: Sequence[Arc],
        marking_human: Mapping[str, int],
        marking_uas: Mapping[str, int],
        *,
        name: str = "net",
        extended_arcs: Sequence[ExtendedArc] = (),
        final_markings: Sequence[tuple[Mapping[str, int], Mapping[str, int]]] = (),
    ) -> None:
        self.name = str(name)
        self.places: tuple[str, ...] = tuple(_check_ids(places, "place"))
        self.transitions: tuple[str, ...] = tuple(_check_ids(transitions, "transition"))
        seen: set[str] = set()
        for node in self.places + self.transitions:
            if node in seen:
                raise PetriNetError(f"duplicate node id {_short(node)} (places and transitions)")
            seen.add(node)
        self._extended_seen: set[tuple[str, str, str, Kind]] = set()
        self._p = {p: i for i, p in enumerate(self.places)}
        self._t = {t: j for j, t in enumerate(self.transitions)}
        n_p, n_t = len(self.places), len(self.transitions)
        dense = 4 * n_p * n_t * np.dtype(np.int64).itemsize
        if dense > default_max_bytes():
            raise PetriNetError(
                f"net {_short(self.name)} has {n_p} places and {n_t} transitions: its dense "
                f"incidence matrices need {format_bytes(dense)}, over the memory limit of "
                f"{format_bytes(default_max_bytes())}"
            )
        self._pre = {k: np.zeros((n_p, n_t), dtype=np.int64) for k in KINDS}
        self._post = {k: np.zeros((n_p, n_t), dtype=np.int64) for k in KINDS}
        for kind, arcs in ((Kind.HUMAN, human_arcs), (Kind.UAS, uas_arcs)):
            for arc in arcs:
                self._add_arc(kind, arc)
        for arr in (*self._pre.values(), *self._post.values()):
            arr.setflags(write=False)
        self._extended = tuple(self._check_extended(a) for a in extended_arcs)
        self._initial = self._build_marking(marking_human, marking_uas, "")
        self._final = tuple(
            self._build_marking(h, u, f"final marking {i + 1}: ")
            for i, (h, u) in enumerate(final_markings)
        )
        self._modes = self._compile_modes()
        self._mode_index = {(m.transition, m.kind): i for i, m in enumerate(self._modes)}

    # ------------------------------------------------------------------ building
    def _build_marking(
        self, marking_human: Mapping[str, int], marking_uas: Mapping[str, int], what: str
    ) -> Marking:
        init = []
        for kind, mapping in ((Kind.HUMAN, marking_human), (Kind.UAS, marking_uas)):
            vec = np.zeros(len(self.places), dtype=np.int64)
            for place, count in mapping.items():
                if place not in self._p:
                    raise PetriNetError(
                        f"{what}{kind.value} marking names unknown place {_short(place)}"
                    )
                if isinstance(count, bool) or not isinstance(count, int | np.integer):
                    raise PetriNetError(
                        f"{what}{kind.value} marking of place {_short(place)} is {_short(count)}; "
                        "it must be an integer"
                    )
                if count < 0:
                    raise PetriNetError(
                        f"{what}{kind.value} marking of place {_short(place)} is {count}; "
                        "markings are never negative (Rule 1)"
                    )
                if count > MAX_COUNT:
                    raise PetriNetError(
                        f"{what}{kind.value} marking of place {_short(place)} is {count}; at most "
                        f"{MAX_COUNT} tokens per place are supported"
                    )
                vec[self._p[place]] = int(count)
            init.append(vec)
        return Marking(init[0], init[1])

    def _check_extended(self, arc: ExtendedArc) -> ExtendedArc:
        if not isinstance(arc, ExtendedArc):
            raise PetriNetError(f"extended arc {_short(arc)} must be an ExtendedArc")
        what = f"{arc.type} arc {_short(arc.place)}->{_short(arc.transition)}"
        if arc.type not in ARC_TYPES:
            raise PetriNetError(f"{what}: arc type must be one of {list(ARC_TYPES)}")
        if arc.place not in self._p or arc.transition not in self._t:
            raise PetriNetError(f"{what} must join a place of the net to a transition of it")
        w = arc.weight
        if isinstance(w, bool) or not isinstance(w, int | np.integer) or not 1 <= w <= MAX_COUNT:
            raise PetriNetError(
                f"{what} has weight {_short(w)}; weights are integers in 1..{MAX_COUNT}"
            )
        kind = Kind(arc.kind)
        key = (arc.type, arc.place, arc.transition, kind)
        if key in self._extended_seen:
            raise PetriNetError(f"{kind.value} {what} is given twice")
        self._extended_seen.add(key)
        return ExtendedArc(arc.type, arc.place, arc.transition, int(w), kind)

    def _add_arc(self, kind: Kind, arc: Arc) -> None:
        try:
            source, target, weight = arc
        except (TypeError, ValueError):
            raise PetriNetError(
                f"{kind.value} arc {_short(arc)} must be (source, target, weight)"
            ) from None
        if (
            isinstance(weight, bool)
            or not isinstance(weight, int | np.integer)
            or not 1 <= weight <= MAX_COUNT
        ):
            raise PetriNetError(
                f"{kind.value} arc {_short(source)}->{_short(target)} has weight {_short(weight)}; "
                f"weights are integers in 1..{MAX_COUNT}"
            )
        for node in (source, target):
            if node not in self._p and node not in self._t:
                raise PetriNetError(
                    f"{kind.value} arc {_short(source)}->{_short(target)}: unknown node "
                    f"{_short(node)}"
                )
        if source in self._p and target in self._p:
            raise PetriNetError(
                f"{kind.value} arc {_short(source)}->{_short(target)} joins two places"
            )
        if source in self._t and target in self._t:
            raise PetriNetError(
                f"{kind.value} arc {_short(source)}->{_short(target)} joins two transitions"
            )
        if source in self._p:
            matrix, p, t = self._pre[kind], self._p[source], self._t[target]
        else:
            matrix, p, t = self._post[kind], self._p[target], self._t[source]
        if matrix[p, t]:
            plain = " (a plain P/T net's arcs are human arcs)" if kind is Kind.HUMAN else ""
            raise PetriNetError(
                f"{kind.value} arc {_short(source)}->{_short(target)} is given twice{plain}; "
                "give one arc with the summed weight"
            )
        matrix[p, t] = int(weight)

    def _compile_modes(self) -> list[Mode]:
        n_p, n_t = len(self.places), len(self.transitions)
        # Each transition's column as sparse (places, weights), from one nonzero() pass
        # per matrix: a net of thousands of places and transitions compiles in a
        # fraction of a second (column slices of the dense matrices cost O(n_p) each).
        pre = {k: _columns(self._pre[k], n_t) for k in KINDS}
        post = {k: _columns(self._post[k], n_t) for k in KINDS}
        inputs = _columns(np.maximum(self._pre[Kind.HUMAN], self._pre[Kind.UAS]), n_t)
        ext: dict[int, list[ExtendedArc]] = {}
        for arc in self._extended:
            ext.setdefault(self._t[arc.transition], []).append(arc)
        empty_i, empty_v = np.zeros(0, np.intp), np.zeros(0, np.int64)
        modes = []
        for t in range(len(self.transitions)):
            dependency = inputs[t][0].size >= 2
            ordinary = [k for k in KINDS if pre[k][t][0].size or post[k][t][0].size]
            extra = ext.get(t, [])
            firing_kinds = ordinary or [k for k in KINDS if any(a.kind is k for a in extra)]
            cols: dict[str, tuple[NDArray[np.intp], NDArray[np.int64]]] = {}
            for typ in ARC_TYPES:
                chosen = [a for a in extra if a.type == typ]
                cols[typ] = (
                    np.array(
                        [self._p[a.place] + (0 if a.kind is Kind.HUMAN else n_p) for a in chosen],
                        dtype=np.intp,
                    )
                    if chosen
                    else empty_i,
                    np.array([a.weight for a in chosen], dtype=np.int64) if chosen else empty_v,
                )
            for kind in KINDS:
                if kind not in firing_kinds:
                    continue
                (pre_p, pre_w), (post_p, post_w) = pre[kind][t], post[kind][t]
                off = 0 if kind is Kind.HUMAN else n_p
                dep_p, dep_w = inputs[t] if dependency else (empty_i, empty_v)
                modes.append(
                    Mode(
                        transition=t,
                        kind=kind,
                        dependency=dependency,
                        pre_cols=(off + pre_p).astype(np.intp),
                        pre_vals=pre_w.astype(np.int64),
                        dep_places=dep_p.astype(np.intp),
                        dep_weights=dep_w.astype(np.int64),
                        post_cols=(off + post_p).astype(np.intp),
                        post_vals=post_w.astype(np.int64),
                        inhibit_cols=cols["inhibitor"][0],
                        inhibit_vals=cols["inhibitor"][1],
                        read_cols=cols["read"][0],
                        read_vals=cols["read"][1],
                        reset_cols=cols["reset"][0],
                    )
                )
        return modes

    # ------------------------------------------------------------------ data access
    @property
    def n_places(self) -> int:
        """Number of places."""
        return len(self.places)

    @property
    def initial_marking(self) -> Marking:
        """The initial marking ``(M_H, M_U)``."""
        return self._initial

    @property
    def extended_arcs(self) -> tuple[ExtendedArc, ...]:
        """The inhibitor, read and reset arcs, in the order given."""
        return self._extended

    @property
    def final_markings(self) -> tuple[Marking, ...]:
        """The final markings (pm4py/ProM nets), possibly none."""
        return self._final

    @property
    def modes(self) -> tuple[Mode, ...]:
        """The compiled firing modes, in transition order, human before UAS."""
        return tuple(self._modes)

    def pre(self, kind: Kind) -> NDArray[np.int64]:
        """Pre-incidence ``Pre_k[p, zeta] = W_k(p, zeta)``, shape (n_places, n_transitions)."""
        return self._pre[Kind(kind)]

    def post(self, kind: Kind) -> NDArray[np.int64]:
        """Post-incidence ``Post_k[p, zeta] = W_k(zeta, p)``, shape (n_places, n_transitions)."""
        return self._post[Kind(kind)]

    def incidence(self, kind: Kind) -> NDArray[np.int64]:
        """Incidence ``C_k = Post_k - Pre_k``, shape (n_places, n_transitions)."""
        return self._post[Kind(kind)] - self._pre[Kind(kind)]

    def arcs(self, kind: Kind) -> list[Arc]:
        """The arcs of ``E_k`` as ``(source, target, weight)``, in matrix order."""
        kind = Kind(kind)
        out: list[Arc] = []
        for p, t in zip(*np.nonzero(self._pre[kind]), strict=True):
            out.append((self.places[p], self.transitions[t], int(self._pre[kind][p, t])))
        for p, t in zip(*np.nonzero(self._post[kind]), strict=True):
            out.append((self.transitions[t], self.places[p], int(self._post[kind][p, t])))
        return out

    def marking(
        self, human: Mapping[str, int] | None = None, uas: Mapping[str, int] | None = None
    ) -> Marking:
        """A marking of this net from ``{place: count}`` mappings."""
        return Marking.from_mappings(self.places, human, uas)

    def is_dependency(self, transition: str) -> bool:
        """Whether Rule 4 applies to ``transition`` (two or more input places)."""
        t = self._tid(transition)
        inputs = (self._pre[Kind.HUMAN][:, t] > 0) | (self._pre[Kind.UAS][:, t] > 0)
        return int(inputs.sum()) >= 2

    def _pid(self, place: str) -> int:
        try:
            return self._p[place]
        except KeyError:
            raise PetriNetError(f"unknown place {place!r}") from None

    def _tid(self, transition: str) -> int:
        try:
            return self._t[transition]
        except KeyError:
            raise PetriNetError(f"unknown transition {transition!r}") from None

    # ------------------------------------------------------------------ derived sets
    def cyclic_arcs(self, kind: Kind) -> tuple[tuple[str, str], ...]:
        """``E' ∩ E_k`` (Def. 3, Eq. 5): pairs ``(p, zeta)`` with arcs both ways."""
        kind = Kind(kind)
        both = (self._pre[kind] > 0) & (self._post[kind] > 0)
        return tuple(
            (self.places[p], self.transitions[t]) for p, t in zip(*np.nonzero(both), strict=True)
        )

    def N(self, p: str, kind: Kind) -> tuple[str, ...]:
        """Out-neighbour transitions ``N_k(p)`` of place ``p`` (Defs. 1-2, Eqs. 3-4)."""
        row = self._pre[Kind(kind)][self._pid(p)]
        return tuple(self.transitions[t] for t in np.flatnonzero(row))

    def N_H(self, p: str) -> tuple[str, ...]:
        """``N_H(p)`` (Def. 1, Eq. 3)."""
        return self.N(p, Kind.HUMAN)

    def N_U(self, p: str) -> tuple[str, ...]:
        """``N_U(p)`` (Def. 2, Eq. 4, read as out-neighbours)."""
        return self.N(p, Kind.UAS)

    def R(self, p: str, kind: Kind) -> tuple[str, ...]:
        """Possible next workstations ``R_k(p)`` (Defs. 4-5, Eqs. 6-7), in place order."""
        kind = Kind(kind)
        pre, post = self._pre[kind], self._post[kind]
        out_t = pre[self._pid(p)] > 0
        non_cyclic_out = (post > 0) & ~(pre > 0)
        reach = np.any(non_cyclic_out[:, out_t], axis=1)
        return tuple(self.places[i] for i in np.flatnonzero(reach))

    def R_H(self, p: str) -> tuple[str, ...]:
        """``R_H(p)`` (Def. 4, Eq. 6)."""
        return self.R(p, Kind.HUMAN)

    def R_U(self, p: str) -> tuple[str, ...]:
        """``R_U(p)`` (Def. 5, Eq. 7)."""
        return self.R(p, Kind.UAS)

    def transition_to(self, p: str, p_next: str, kind: Kind) -> str:
        """The transition a co-worker of ``kind`` fires to go from ``p`` to ``p_next``.

        The first transition (in declaration order) of ``N_k(p)`` with a non-cyclic
        kind-``k`` arc to ``p_next``.

        Raises
        ------
        PetriNetError
            If ``p_next`` is not in ``R_k(p)``.
        """
        kind = Kind(kind)
        i, j = self._pid(p), self._pid(p_next)
        pre, post = self._pre[kind], self._post[kind]
        ok = (pre[i] > 0) & (post[j] > 0) & ~(pre[j] > 0)
        hits = np.flatnonzero(ok)
        if hits.size == 0:
            raise PetriNetError(
                f"no {kind.value} transition leads from place {p!r} to place {p_next!r}; "
                f"R_{kind.value}({p}) = {list(self.R(p, kind))}"
            )
        return self.transitions[int(hits[0])]

    # ------------------------------------------------------------------ firing
    def _check_marking(self, marking: Marking) -> None:
        if not isinstance(marking, Marking) or marking.human.size != self.n_places:
            raise PetriNetError(
                f"marking {marking!r} does not fit net {self.name!r} with {self.n_places} places"
            )

    def enabled(self, marking: Marking, *, supervised: bool = False) -> list[tuple[str, Kind]]:
        """The firings ``(transition, kind)`` allowed at ``marking`` (Rules 2-4).

        With ``supervised=True`` the Rule-5 supervisor's disabled firings are left out.
        """
        self._check_marking(marking)
        state = marking.stacked()[None, :]
        out = []
        for mode in self._modes:
            rows, succ = apply_mode(state, mode, self.n_places)
            if rows.size and not (supervised and self._breaks_rule5(state[0], succ[0])):
                out.append((self.transitions[mode.transition], mode.kind))
        return out

    def _breaks_rule5(self, before: NDArray[np.integer], after: NDArray[np.integer]) -> bool:
        n = self.n_places
        bad = _rule5_mask(after[:n], after[n:])
        added = (after[:n] > before[:n]) | (after[n:] > before[n:])
        return bool(np.any(bad & added))

    def _fire_state(
        self, marking: Marking, transition: str, kind: Kind
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        self._check_marking(marking)
        kind = Kind(kind)
        t = self._tid(transition)
        rule = "Rule 2" if kind is Kind.HUMAN else "Rule 3"
        mode_id = self._mode_index.get((t, kind))
        if mode_id is None:
            raise RuleViolation(
                f"{rule}: transition {transition!r} has no {kind.value} arcs, so no "
                f"{kind.value} co-worker can fire it; marking {describe(self.places, marking)}"
            )
        mode = self._modes[mode_id]
        state = marking.stacked()
        rows, succ = apply_mode(state[None, :], mode, self.n_places)
        if rows.size == 0:
            raise RuleViolation(disabled_reason(self.places, marking, mode, transition, rule))
        return state, succ[0]

    def fire(
        self, marking: Marking, transition: str, kind: Kind, *, supervised: bool = False
    ) -> Marking:
        """Fire ``transition`` for a co-worker of ``kind`` and return the new marking.

        Parameters
        ----------
        marking : Marking
            The current marking.
        transition : str
            Transition id.
        kind : Kind or {"human", "uas"}
            Which co-worker fires it.
        supervised : bool, optional
            Apply the Rule-5 supervisor: refuse a firing whose result would break Rule 5.

        Raises
        ------
        RuleViolation
            Naming the rule (2, 3, 4 or 5), the transition, the place and the marking.
        PetriNetError
            For an unknown transition or a marking of another net.
        """
        before, after = self._fire_state(marking, transition, kind)
        if supervised and self._breaks_rule5(before, after):
            raise RuleViolation(rule5_reason(self.places, before, after, transition, Kind(kind)))
        n = self.n_places
        return Marking(after[:n], after[n:])

    def would_violate_rule5(self, marking: Marking, transition: str, kind: Kind) -> bool:
        """The supervisor's test: would this (enabled) firing break Rule 5?

        True when the resulting marking violates Eq. 10 at a place to which the firing
        adds co-workers of either kind.

        Raises
        ------
        RuleViolation
            If the firing is not enabled at all (Rules 2-4).
        """
        before, after = self._fire_state(marking, transition, kind)
        return self._breaks_rule5(before, after)

    def rule5_violations(self, marking: Marking) -> list[str]:
        """Places where ``marking`` breaks Rule 5 (Eq. 10)."""
        self._check_marking(marking)
        bad = _rule5_mask(marking.human, marking.uas)
        return [self.places[i] for i in np.flatnonzero(bad)]

    def rule5_ok(self, marking: Marking) -> bool:
        """Whether ``marking`` satisfies Rule 5 (Eq. 10) at every place."""
        return not self.rule5_violations(marking)

    def constructs(self) -> list[Construct]:
        """The net's constructs (Fig. 1).

        See :func:`uascollab.petri.constructs.classify_constructs`.
        """
        from uascollab.petri.constructs import classify_constructs

        return classify_constructs(self)

    def __repr__(self) -> str:
        return (
            f"PetriNet(name={self.name!r}, places={self.n_places}, "
            f"transitions={len(self.transitions)}, modes={len(self._modes)})"
        )
