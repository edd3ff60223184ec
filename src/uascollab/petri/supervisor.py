"""The UAS-only Rule-5 supervisor: supervisory-control synthesis with uncontrollable humans.

Issue 3 asks for "the supervisor that disables exactly the transitions that would
violate Rule 5 (the UAS waits)". The humans of the paper are non-cooperative: nothing
stops them, so only the UAS's firings are *controllable* and every human firing is
*uncontrollable* (Ramadge-Wonham). The supervisor may disable a UAS firing; it can
neither disable a human firing nor force the UAS to fire (the humans may fire several
times in a row, before the UAS moves).

Synthesis runs on the reachable-marking graph of the unsupervised net
(:func:`uascollab.petri.reachability.explore`):

* ``bad_0`` = the markings that break Rule 5 (Eq. 10);
* ``bad_{i+1} = bad_i ∪ {m : a human firing leads from m into bad_i}``, to a fixpoint;
* the supervisor disables exactly the UAS firings that lead into ``bad``.

Without forcing, the fixpoint is backward reachability over the human edges, which
:func:`scipy.sparse.csgraph.breadth_first_order` computes in one pass from a virtual
source joined to every violating marking. ``safe`` (the complement of ``bad``) is the
largest set of reachable markings from which no sequence of human firings can break
Rule 5 once UAS firings into ``bad`` are disabled; a UAS-only supervisor exists iff
the initial marking is safe. Edges are found by applying each firing mode to all
markings at once (:func:`uascollab.petri.firing.apply_mode`, so Rules 2-4 are the
explorer's), and successors are matched to rows through sorted mixed-radix keys.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import breadth_first_order

from uascollab.errors import PetriNetError, RuleViolation
from uascollab.petri.markgraph import (
    SYNTHESIS_BYTES_PER_EDGE,
    Budget,
    Edges,
    RowIndex,
    backward_bfs,
    firing_edges,
    synthesis_bytes_per_marking,
)
from uascollab.petri.marking import Kind, Marking
from uascollab.petri.memory import check_max_bytes
from uascollab.petri.net import PetriNet
from uascollab.petri.reachability import ReachabilityGraph, explore

__all__ = [
    "SYNTHESIS_BYTES_PER_EDGE",
    "UasSupervisor",
    "synthesis_bytes_per_marking",
    "synthesize_uas_supervisor",
]

@dataclass(frozen=True, eq=False)
class UasSupervisor:
    """The maximally permissive UAS-only Rule-5 supervisor of a net.

    Attributes
    ----------
    net : PetriNet
        The net.
    graph : ReachabilityGraph
        Its unsupervised reachable markings; the supervisor is defined on them.
    violating : ndarray of bool, shape (n_markings,)
        Markings that break Rule 5.
    bad : ndarray of bool, shape (n_markings,)
        Markings from which human firings alone can break Rule 5 (``violating``
        included). With a truncated graph, a marking with a human successor outside
        the graph counts as bad too (conservative).
    closed_loop : ndarray of bool, shape (n_markings,)
        Markings reachable from the initial marking with the humans free and the UAS
        firings filtered by the supervisor.
    exists : bool or None
        True when the initial marking is safe (a UAS-only supervisor exists); False
        when a sequence of human firings alone breaks Rule 5 from it; None when the
        graph was truncated and that is undecided.
    uncontrollable_path : list of (str, Kind) or None
        When ``exists`` is False: a shortest human-only firing sequence from the
        initial marking to a Rule-5 violation.
    violation_places : list of str
        Where the marking that path reaches breaks Rule 5.
    """

    net: PetriNet
    graph: ReachabilityGraph
    violating: NDArray[np.bool_]
    bad: NDArray[np.bool_]
    closed_loop: NDArray[np.bool_]
    exists: bool | None
    uncontrollable_path: list[tuple[str, Kind]] | None
    violation_places: list[str]
    _index: RowIndex
    _human: Edges
    _uas: Edges
    _next: NDArray[np.int64]

    # ---------------------------------------------------------------- figures
    @property
    def complete(self) -> bool:
        """Whether the reachable-marking graph was explored in full."""
        return not self.graph.truncated

    @property
    def n_markings(self) -> int:
        """Reachable markings of the unsupervised net (the synthesis domain)."""
        return self.graph.n_markings

    @property
    def n_safe(self) -> int:
        """Markings from which no human firing sequence can break Rule 5."""
        return int(self.n_markings - np.count_nonzero(self.bad))

    @property
    def n_violating(self) -> int:
        """Reachable markings that break Rule 5."""
        return int(np.count_nonzero(self.violating))

    @property
    def n_closed_loop(self) -> int:
        """Markings the supervised closed loop reaches (humans free)."""
        return int(np.count_nonzero(self.closed_loop))

    def _disabled_mask(self) -> NDArray[np.bool_]:
        """Per UAS edge: disabled (leads into ``bad`` or out of the graph)."""
        dst = self._uas.dst
        return cast(NDArray[np.bool_], (dst < 0) | self.bad[np.maximum(dst, 0)])

    @property
    def n_disabled(self) -> int:
        """(marking, UAS transition) pairs disabled, over the safe markings."""
        mask = self._disabled_mask() & ~self.bad[self._uas.src]
        return int(np.count_nonzero(mask))

    @property
    def n_disabled_closed_loop(self) -> int:
        """(marking, UAS transition) pairs disabled, over the closed-loop markings."""
        mask = self._disabled_mask() & self.closed_loop[self._uas.src]
        return int(np.count_nonzero(mask))

    @property
    def verified(self) -> bool | None:
        """Whether the closed loop never reaches a Rule-5 violation; None when
        :attr:`exists` is None (a partial exploration decided nothing)."""
        if self.exists is None:
            return None
        return not bool(np.any(self.closed_loop & self.violating))

    # ---------------------------------------------------------------- queries
    def _uas_transitions(self) -> set[str]:
        return {self.net.transitions[m.transition] for m in self.net.modes if m.kind is Kind.UAS}

    def row_of(self, marking: Marking) -> int:
        """The row of ``marking`` in :attr:`graph` (-1 when it is not reachable)."""
        return int(self._index.lookup(marking.stacked()[None, :])[0])

    def allows(self, marking: Marking, transition: str, kind: Kind | str = Kind.UAS) -> bool:
        """Whether the supervised net lets ``transition`` fire at ``marking``.

        For the UAS: the firing is enabled (Rules 2-4) and leads to a safe marking.
        For a human (``kind="human"``): the firing is enabled; humans are
        uncontrollable and never disabled.

        Raises
        ------
        PetriNetError
            For an unknown transition, one without arcs of that kind, or a UAS firing
            whose result is not a reachable marking of a fully explored net (the
            supervisor is defined on the reachable markings).
        """
        kind = Kind(kind)
        if transition not in self.net.transitions:
            raise PetriNetError(f"unknown transition {transition!r}")
        if kind is Kind.HUMAN:
            return (transition, Kind.HUMAN) in self.net.enabled(marking)
        if transition not in self._uas_transitions():
            raise PetriNetError(
                f"transition {transition!r} has no UAS arcs; the UAS-only supervisor "
                "decides UAS firings only (human firings are uncontrollable)"
            )
        try:
            after = self.net.fire(marking, transition, Kind.UAS)
        except RuleViolation:
            return False
        j = self.row_of(after)
        if j < 0:
            if self.graph.truncated:
                return False  # unexplored: disabled, conservatively
            raise PetriNetError(
                f"firing {transition!r} for the UAS at marking "
                f"{marking.as_dict(self.net.places)} leads outside the reachable markings; "
                "the supervisor is defined on the markings reachable from the initial one"
            )
        return not bool(self.bad[j])

    def disabled(self, marking: Marking) -> list[str]:
        """The enabled UAS transitions the supervisor disables at ``marking``."""
        return [
            t for t, k in self.net.enabled(marking) if k is Kind.UAS and not self.allows(marking, t)
        ]

    def human_path(self, row: int) -> list[tuple[str, Kind]] | None:
        """A shortest human-only firing sequence from marking ``row`` to a violation.

        None when the marking is safe (or bad only because a truncated graph hides its
        successors).
        """
        walk = self._walk(int(row))
        return None if walk is None else walk[0]

    def _walk(self, i: int) -> tuple[list[tuple[str, Kind]], int] | None:
        """Follow the shortest human path from row ``i``; the firings and the end row."""
        if not self.bad[i]:
            return None
        seq: list[tuple[str, Kind]] = []
        modes, n, human = self.net.modes, self.n_markings, self._human
        while not self.violating[i]:
            j = int(self._next[i])
            if j < 0 or j >= n:
                return None
            k = int(np.flatnonzero((human.src == i) & (human.dst == j))[0])
            mode = modes[int(human.mode[k])]
            seq.append((self.net.transitions[mode.transition], mode.kind))
            i = j
        return seq, i

    def disabled_examples(self, limit: int = 1) -> list[tuple[int, str, int]]:
        """Disabled closed-loop pairs as ``(row, transition, successor row)``, BFS order."""
        mask = self._disabled_mask() & self.closed_loop[self._uas.src]
        ids = np.flatnonzero(mask)
        ids = ids[np.argsort(self._uas.src[ids], kind="stable")[:limit]]
        modes = self.net.modes
        return [
            (
                int(self._uas.src[k]),
                self.net.transitions[modes[int(self._uas.mode[k])].transition],
                int(self._uas.dst[k]),
            )
            for k in ids
        ]

    def per_uas(self) -> list[dict[str, object]]:
        """What the supervisor disables, per UAS position and UAS transition.

        UAS tokens are anonymous in the net, so a UAS is told apart by where it stands:
        one entry per place ``p`` holding a UAS in some reachable marking and per UAS
        transition leaving ``p`` (its UAS input place; ``None`` for a transition
        without one). Each entry counts the (marking, transition) pairs where the
        transition is enabled and where the supervisor disables it, over the safe
        markings and over the closed loop, and tells whether it is disabled at the
        initial marking, with the number of UAS at ``p`` there.
        """
        net, n = self.net, self.net.n_places
        modes = net.modes
        n_modes = len(modes)
        src, mode = self._uas.src, self._uas.mode
        disabled = self._disabled_mask()
        safe_src = ~self.bad[src]
        cl_src = self.closed_loop[src]

        def counts(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
            return np.bincount(mode[mask], minlength=n_modes).astype(np.int64)

        enabled_safe, enabled_cl = counts(safe_src), counts(cl_src)
        disabled_safe, disabled_cl = counts(disabled & safe_src), counts(disabled & cl_src)
        at_init = set(counts(disabled & (src == 0)).nonzero()[0].tolist())
        init_uas = net.initial_marking.uas
        out: list[dict[str, object]] = []
        for mode_id, m in enumerate(modes):
            if m.kind is not Kind.UAS:
                continue
            places: list[int | None] = [int(c) - n for c in m.pre_cols if c >= n]
            places = places or [int(p) for p in m.dep_places] or [None]
            for p in places:
                out.append(
                    {
                        "place": None if p is None else net.places[p],
                        "uas_at_initial": 0 if p is None else int(init_uas[p]),
                        "transition": net.transitions[m.transition],
                        "enabled_safe": int(enabled_safe[mode_id]),
                        "disabled_safe": int(disabled_safe[mode_id]),
                        "enabled_closed_loop": int(enabled_cl[mode_id]),
                        "disabled_closed_loop": int(disabled_cl[mode_id]),
                        "disabled_at_initial": mode_id in at_init,
                    }
                )
        out.sort(key=lambda e: (str(e["place"]), str(e["transition"])))
        return out

    # ---------------------------------------------------------------- reports
    @property
    def message(self) -> str:
        """A one-paragraph verdict for people."""
        head = (
            f"UAS-only supervisor (humans uncontrollable): {self.n_safe} of "
            f"{self.n_markings} reachable marking(s) safe"
        )
        if self.exists is False:
            steps = ", ".join(f"{t} ({k.value})" for t, k in self.uncontrollable_path or [])
            return (
                f"{head}; NONE EXISTS: from the initial marking, human firings alone break "
                f"Rule 5 at place(s) {self.violation_places}: [{steps}]"
            )
        if self.exists is None:
            return f"{head}; UNKNOWN: {self.graph.stop_cause()}"
        return (
            f"{head}; EXISTS: it disables {self.n_disabled} (marking, UAS transition) "
            f"pair(s); the closed loop reaches {self.n_closed_loop} marking(s), "
            f"{'none' if self.verified else 'SOME'} breaking Rule 5"
        )

    def as_dict(self) -> dict[str, object]:
        """A JSON-friendly view."""
        return {
            "exists": self.exists,
            "complete": self.complete,
            "stopped_by": self.graph.stopped_by,
            "n_markings": self.n_markings,
            "n_violating": self.n_violating,
            "n_safe": self.n_safe,
            "n_disabled": self.n_disabled,
            "n_closed_loop": self.n_closed_loop,
            "n_disabled_closed_loop": self.n_disabled_closed_loop,
            "verified": self.verified,  # None when exists is None (nothing decided)
            # None when a truncated exploration leaves it undecided (never True then)
            "initial_safe": None if self.exists is None else not bool(self.bad[0]),
            "uncontrollable_path": None
            if self.uncontrollable_path is None
            else [{"transition": t, "kind": k.value} for t, k in self.uncontrollable_path],
            "violation_places": list(self.violation_places),
            "n_uas": int(self.net.initial_marking.uas.sum()),
            "per_uas": self.per_uas(),
        }


def synthesize_uas_supervisor(
    net: PetriNet,
    *,
    limit: int = 1_000_000,
    graph: ReachabilityGraph | None = None,
    max_bytes: int | None = None,
) -> UasSupervisor:
    """Synthesise the maximally permissive UAS-only Rule-5 supervisor.

    Parameters
    ----------
    net : PetriNet
        The net, from its initial marking.
    limit : int, optional
        Maximum number of markings to explore (ignored when ``graph`` is given).
    graph : ReachabilityGraph, optional
        The net's unsupervised reachability graph, when already explored (for example
        ``check_safety(net).graph``).
    max_bytes : int, optional
        Memory bound of the exploration and of the synthesis, each, in bytes (default
        :func:`~uascollab.petri.reachability.default_max_bytes`); the synthesis
        estimates :func:`synthesis_bytes_per_marking` per marking and
        :data:`SYNTHESIS_BYTES_PER_EDGE` per firing edge.

    Returns
    -------
    UasSupervisor

    Raises
    ------
    PetriNetError
        If ``graph`` is supervised or belongs to another net, if the memory estimate
        passes ``max_bytes``, or from :func:`explore`.
    """
    budget_bytes = check_max_bytes(max_bytes)
    if graph is None:
        graph = explore(net, limit=limit, max_bytes=budget_bytes)
    if graph.net is not net:
        raise PetriNetError("the reachability graph belongs to another net")
    if graph.supervised:
        raise PetriNetError("synthesis needs the unsupervised reachability graph")
    n = graph.n_markings
    budget = Budget(net, n, budget_bytes)
    index = RowIndex(graph.states)
    human = firing_edges(graph, index, Kind.HUMAN, budget)
    uas = firing_edges(graph, index, Kind.UAS, budget)
    violating = graph.rule5_violating()

    bad_known, nxt = backward_bfs(n, human, violating)
    if graph.truncated:  # human successors outside the graph: unknown, so bad
        hidden = np.zeros(n, dtype=bool)
        hidden[human.src[human.dst < 0]] = True
        bad, _ = backward_bfs(n, human, violating | hidden)
        bad |= bad_known
    else:
        bad = bad_known

    # closed loop: human edges free, UAS edges only into safe markings of the graph
    h_ok = human.dst >= 0
    u_ok = uas.dst >= 0
    u_ok[u_ok] = ~bad[uas.dst[u_ok]]
    src = np.concatenate([human.src[h_ok], uas.src[u_ok]])
    dst = np.concatenate([human.dst[h_ok], uas.dst[u_ok]])
    adj = sp.csr_matrix((np.ones(src.size, dtype=np.int32), (src, dst)), shape=(n, n))
    reached = breadth_first_order(adj, 0, directed=True, return_predecessors=False)
    closed_loop = np.zeros(n, dtype=bool)
    closed_loop[reached] = True

    exists: bool | None
    if bad_known[0]:
        exists = False
    elif bad[0]:
        exists = None
    else:
        exists = True
    sup = UasSupervisor(
        net=net,
        graph=graph,
        violating=violating,
        bad=bad,
        closed_loop=closed_loop,
        exists=exists,
        uncontrollable_path=None,
        violation_places=[],
        _index=index,
        _human=human,
        _uas=uas,
        _next=nxt,
    )
    if exists is False:
        walk = sup._walk(0)
        assert walk is not None  # bad_known[0]: a human path to a violation exists
        object.__setattr__(sup, "uncontrollable_path", walk[0])
        object.__setattr__(sup, "violation_places", net.rule5_violations(graph.marking(walk[1])))
    return sup
