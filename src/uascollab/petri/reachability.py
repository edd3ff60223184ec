"""Breadth-first reachability and Rule-5 safety verification (Section II, Eq. 10).

The exploration is vectorised over the frontier: each breadth-first level is one
integer array of stacked markings ``[M_H, M_U]`` (shape (n, 2 n_places), dtype
int16), every firing mode is applied to the whole level at once
(:func:`uascollab.petri.firing.apply_mode`), and new markings are recognised by the
raw bytes of their rows in a set, which is exact (no hash collisions can merge two
markings). Parent pointers give a shortest firing sequence to any marking.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PetriNetError
from uascollab.petri.firing import apply_mode
from uascollab.petri.marking import Kind, Marking, _rule5_mask
from uascollab.petri.memory import (
    bytes_per_marking,
    check_max_bytes,
    default_max_bytes,
    memory_error,
)
from uascollab.petri.net import PetriNet

__all__ = [
    "ReachabilityGraph",
    "SafetyReport",
    "bytes_per_marking",
    "check_safety",
    "default_max_bytes",
    "explore",
    "stop_cause",
]

_DTYPE = np.int16
_MAX_TOKENS = int(np.iinfo(_DTYPE).max)

StoppedBy = Literal["limit", "token_bound", "memory"]


def _stopped_by(truncated: bool, overflow: str, memory: str) -> StoppedBy | None:
    """What ended a partial exploration (None when it was complete)."""
    if not truncated:
        return None
    return "token_bound" if overflow else "memory" if memory else "limit"


def stop_cause(stopped_by: StoppedBy, *, limit: int, detail: str = "", between: str = "") -> str:
    """Why a partial exploration stopped, as a clause of verdict messages.

    Parameters
    ----------
    stopped_by : {"limit", "token_bound", "memory"}
        What stopped it (``ReachabilityGraph.stopped_by``).
    limit : int
        The ``--limit`` of the exploration.
    detail : str, optional
        The token-bound or memory message, given in parentheses at the end.
    between : str, optional
        Text put between the cause and the parenthesis (the verdict).

    Returns
    -------
    str
        For example ``"limit of 1000 markings reached before the exploration finished
        (raise --limit)"``; the limit is named only when it was what stopped it.
    """
    if stopped_by == "limit":
        cause = f"limit of {limit} markings reached before the exploration finished"
        return f"{cause}{between} (raise --limit)"
    what = "int16 token" if stopped_by == "token_bound" else "memory"
    return f"the exploration stopped at the {what} bound{between} ({detail})"


#: Short form of each cause, for verdict lines such as ``UNKNOWN (limit reached)``.
STOP_TEXT: dict[StoppedBy, str] = {
    "limit": "limit reached",
    "token_bound": "stopped at the int16 token bound",
    "memory": "stopped at the memory bound",
}


@dataclass(frozen=True, eq=False)
class ReachabilityGraph:
    """The reachable markings of a net, as a breadth-first spanning tree.

    Attributes
    ----------
    net : PetriNet
        The net explored.
    states : ndarray of int16, shape (n_markings, 2 n_places)
        Stacked markings ``[M_H, M_U]`` in breadth-first order; row 0 is the initial
        marking.
    parent : ndarray of int64, shape (n_markings,)
        Row of the marking each one was first reached from (-1 for row 0).
    via : ndarray of int64, shape (n_markings,)
        Index into ``net.modes`` of the firing that reached it (-1 for row 0).
    depth : ndarray of int64, shape (n_markings,)
        Length of a shortest firing sequence from the initial marking.
    truncated : bool
        True when the net has more than ``limit`` reachable markings; only the first
        ``limit`` (in breadth-first order) are kept.
    supervised : bool
        Whether the Rule-5 supervisor was applied.
    limit : int
        The limit used.
    overflow : str
        Empty, or why the exploration stopped short of the limit: a firing would have put
        more than 32767 tokens on a place (``explore(..., on_overflow="stop")``; then
        ``truncated`` is True too).
    memory : str
        Empty, or the memory-bound refusal that stopped the exploration short of the
        limit (``explore(..., on_memory="stop")``; then ``truncated`` is True too).
    """

    net: PetriNet
    states: NDArray[np.int16]
    parent: NDArray[np.int64]
    via: NDArray[np.int64]
    depth: NDArray[np.int64]
    truncated: bool
    supervised: bool
    limit: int
    overflow: str = ""
    memory: str = ""

    @property
    def n_markings(self) -> int:
        """Number of markings found."""
        return int(self.states.shape[0])

    @property
    def stopped_by(self) -> StoppedBy | None:
        """What stopped a partial exploration: ``"limit"``, ``"token_bound"`` or
        ``"memory"``; None when it was complete."""
        return _stopped_by(self.truncated, self.overflow, self.memory)

    def stop_cause(self) -> str:
        """Why the exploration stopped, as a sentence (:func:`stop_cause`); empty when
        it was complete."""
        by = self.stopped_by
        if by is None:
            return ""
        return stop_cause(by, limit=self.limit, detail=self.overflow or self.memory)

    @property
    def nbytes(self) -> int:
        """Bytes held by the graph's arrays."""
        return int(sum(a.nbytes for a in (self.states, self.parent, self.via, self.depth)))

    def marking(self, i: int) -> Marking:
        """Row ``i`` as a :class:`Marking`."""
        n = self.net.n_places
        return Marking(self.states[i, :n], self.states[i, n:])

    def path_to(self, i: int) -> list[tuple[str, Kind]]:
        """A shortest firing sequence ``[(transition, kind), ...]`` to row ``i``."""
        seq = []
        modes = self.net.modes
        while self.parent[i] >= 0:
            m = modes[int(self.via[i])]
            seq.append((self.net.transitions[m.transition], m.kind))
            i = int(self.parent[i])
        return seq[::-1]

    def rule5_violating(self) -> NDArray[np.bool_]:
        """Which markings break Rule 5, shape (n_markings,)."""
        n = self.net.n_places
        return np.any(_rule5_mask(self.states[:, :n], self.states[:, n:]), axis=1)


def _row_keys(rows: NDArray[np.integer], row_dtype: np.dtype[np.void]) -> list[bytes]:
    """The raw bytes of each row of a C-contiguous 2-D array (exact hashing keys)."""
    return cast(list[bytes], np.ascontiguousarray(rows).view(row_dtype).ravel().tolist())


def explore(
    net: PetriNet,
    *,
    limit: int = 1_000_000,
    supervised: bool = False,
    max_bytes: int | None = None,
    reserve_per_marking: int = 0,
    reserve_per_edge: int = 0,
    on_overflow: Literal["raise", "stop"] = "raise",
    on_memory: Literal["raise", "stop"] = "raise",
) -> ReachabilityGraph:
    """Explore the reachable markings breadth-first.

    Parameters
    ----------
    net : PetriNet
        The net.
    limit : int, optional
        Keep at most this many markings (the exploration stops once more exist).
    supervised : bool, optional
        Apply the Rule-5 supervisor (:meth:`PetriNet.would_violate_rule5`): a firing
        whose result breaks Rule 5 at a place it adds co-workers to is disabled.
    max_bytes : int, optional
        Memory bound of the exploration, in bytes (default :func:`default_max_bytes`).
        The estimate (:func:`bytes_per_marking` per stored marking, plus the
        successors of one firing mode from one breadth-first level) is checked before
        each level and after each firing mode. When the estimate passes the bound,
        the message advises a ``--limit`` that fits the same estimate, edges of the
        markings not yet expanded included (assuming none of them enables more
        firings than the most any explored marking enables).
    reserve_per_marking, reserve_per_edge : int, optional
        Bytes to reserve, per marking and per firing edge found, for a later analysis
        of the graph (``petri check`` reserves what
        :func:`~uascollab.petri.synthesize_uas_supervisor` will need), so that a net too
        large for the whole analysis is refused early. The edges of markings found but
        not expanded yet are reserved too, each marking counted with the most firings
        an explored marking enables.
    on_overflow : {"raise", "stop"}, optional
        What to do when a firing from an explored marking would put more than 32767
        tokens on a place (markings are int16): raise :class:`PetriNetError`, or stop
        there as at the limit (``truncated`` and ``overflow`` set; the markings found
        so far are kept). Only firings that really pass the bound count: a place
        holding 32767 tokens that no firing adds to is fine.
    on_memory : {"raise", "stop"}, optional
        What to do when the memory estimate passes ``max_bytes``: raise
        :class:`PetriNetError`, or stop there as at the limit (``truncated`` set and
        ``memory`` holding the refusal; the markings found so far, those of the firing
        mode that passed the bound included, are kept).

    Returns
    -------
    ReachabilityGraph

    Raises
    ------
    PetriNetError
        If ``limit < 1``, if a token count would pass 32767 and ``on_overflow`` is
        ``"raise"`` (the net is then almost surely unbounded: lower ``limit``), or if
        the estimated memory passes ``max_bytes`` (the message gives the estimate, the
        limit and how many markings fit).
    """
    if isinstance(limit, bool) or not isinstance(limit, int | np.integer) or limit < 1:
        raise PetriNetError(f"reachability limit must be an integer >= 1, got {limit!r}")
    budget = check_max_bytes(max_bytes)
    n = net.n_places
    init = net.initial_marking.stacked()
    if init.size and int(init.max()) > _MAX_TOKENS:
        raise PetriNetError(f"initial marking holds more than {_MAX_TOKENS} tokens at a place")
    modes = net.modes
    max_post = max((int(m.post_vals.max()) for m in modes if m.post_vals.size), default=0)
    # Columns some firing can change; the others keep their initial value, so the
    # hashing keys leave them out (exact all the same).
    touched = [m.pre_cols for m in modes] + [m.post_cols for m in modes]
    touched += [m.dep_places for m in modes] + [n + m.dep_places for m in modes]
    touched += [m.reset_cols for m in modes]
    active = np.unique(np.concatenate([np.zeros(0, np.intp), *touched]).astype(np.intp))
    every = active.size == 2 * n
    key_dtype = np.dtype((np.void, max(active.size, 1) * np.dtype(_DTYPE).itemsize))
    row_bytes = 2 * n * np.dtype(_DTYPE).itemsize
    per = bytes_per_marking(n, active.size) + int(reserve_per_marking)
    per_edge = int(reserve_per_edge)
    transient_per = 2 * row_bytes + 33 + 8 + 8 + 8  # successor row, its key, index entries

    def keys_of(rows: NDArray[np.integer]) -> list[bytes]:
        if every:
            return _row_keys(rows, key_dtype)
        if active.size == 0:
            return [b""] * rows.shape[0]
        return _row_keys(np.ascontiguousarray(rows[:, active]), key_dtype)

    # Per mode, the tokens each column must hold for it to fire (dependency modes: none
    # here, Rule 4 is checked by apply_mode), as sparse (mode, column, tokens) entries; a
    # mode with an entry above the frontier's column maximum fires nowhere in that level
    # and is skipped without a pass over it. O(entries) per level: a net of thousands
    # of transitions with few enabled (a ring) costs a few array operations per level,
    # not one apply_mode per mode.
    need_parts = [(m.read_cols, m.read_vals) if m.dependency else
                  (np.concatenate([m.pre_cols, m.read_cols]),
                   np.concatenate([m.pre_vals, m.read_vals])) for m in modes]  # fmt: skip
    need_mode = np.repeat(np.arange(len(modes), dtype=np.intp),
                          [c.size for c, _ in need_parts]).astype(np.intp)
    need_col = np.concatenate([np.zeros(0, np.intp), *(c for c, _ in need_parts)]).astype(np.intp)
    need_val = np.concatenate([np.zeros(0, np.int64), *(v for _, v in need_parts)])
    del need_parts

    frontier = init.astype(_DTYPE)[None, :]
    levels: list[NDArray[np.int16]] = [frontier]
    parents: list[NDArray[np.int64]] = [np.array([-1], dtype=np.int64)]
    vias: list[NDArray[np.int64]] = [np.array([-1], dtype=np.int64)]
    depths: list[NDArray[np.int64]] = [np.zeros(1, dtype=np.int64)]
    seen: set[bytes] = set(keys_of(frontier))
    count, offset, level, truncated, edges = 1, 0, 0, False, 0
    # Most firings one explored marking enables: the reserve for the edges of the
    # markings not yet expanded (a later analysis of the graph needs all of them), and
    # the per-marking cost behind the --limit advice.
    degree = 0

    def estimate(total: int, level_edges: int, frontier_n: int, transient: int) -> int:
        """Bytes of ``total`` markings, their edges (found or reserved) and temporaries."""
        later = total - offset - frontier_n  # found, not expanded yet
        pending = max(frontier_n * degree - level_edges, 0) + later * degree
        return total * per + (edges + pending) * per_edge + transient

    def refuse(total: int, need: int) -> PetriNetError:
        degree_bound = degree if degree else len(modes)  # nothing expanded: every mode
        return memory_error(
            net, total, need, budget, per + transient_per + degree_bound * per_edge
        )

    for name, value in (("on_overflow", on_overflow), ("on_memory", on_memory)):
        if value not in ("raise", "stop"):
            raise PetriNetError(f"{name} must be 'raise' or 'stop', got {value!r}")
    overflow = memory = ""

    def overflow_text(col: int, total: int) -> str:
        who = "human" if col < n else "UAS"
        return (
            f"a firing would put more than {_MAX_TOKENS} {who} tokens on place "
            f"{net.places[col % n]!r} (markings are int16) after {total} markings: the "
            "net is unbounded, or bounded above what is supported; if it is unbounded, "
            "a lower --limit ends the exploration first (UNDECIDED)"
        )

    while frontier.shape[0] and not truncated:
        colmax = frontier.max(axis=0)
        # Fast path: no firing of this level can pass the int16 bound. Otherwise the
        # modes that could are fired in int32 and their successors checked exactly.
        near_bound = bool(n) and int(colmax.max()) + max_post > _MAX_TOKENS
        frontier_n = frontier.shape[0]
        transient = frontier_n * transient_per
        need = estimate(count, 0, frontier_n, transient)
        if need > budget:
            if on_memory == "raise":
                raise refuse(count, need)
            memory, truncated = str(refuse(count, need)), True
            break
        new_parts, parent_parts, via_parts = [], [], []
        found, level_edges = 0, 0
        out_degree = np.zeros(frontier_n, dtype=np.int32)
        add = seen.add
        blocked = np.zeros(len(modes), dtype=bool)
        blocked[need_mode[colmax[need_col] < need_val]] = True
        candidates = np.flatnonzero(~blocked)
        for mode_id in candidates:
            mode = modes[mode_id]
            wide = near_bound and mode.post_cols.size and bool(np.any(
                colmax[mode.post_cols].astype(np.int64) + mode.post_vals > _MAX_TOKENS))
            succ: NDArray[np.integer]
            rows, succ = apply_mode(frontier.astype(np.int32) if wide else frontier, mode, n)
            if rows.size == 0:
                continue
            if supervised:  # firings the supervisor disables never count, even near the bound
                before = frontier[rows]
                bad = _rule5_mask(succ[:, :n], succ[:, n:])
                added = (succ[:, :n] > before[:, :n]) | (succ[:, n:] > before[:, n:])
                keep = ~np.any(bad & added, axis=1)
                rows, succ = rows[keep], succ[keep]
            if wide:
                if succ.size and int(succ.max()) > _MAX_TOKENS:
                    overflow = overflow_text(int(np.argmax(succ.max(axis=0))), count + found)
                    if on_overflow == "raise":
                        raise PetriNetError(overflow)
                    truncated = True
                    break
                succ = succ.astype(_DTYPE)
            level_edges += rows.size
            out_degree[rows] += 1
            # new markings of this mode, in order; the first occurrence wins, as when
            # the successors of every mode are concatenated first
            keys = keys_of(succ)
            fresh = [i for i, k in enumerate(keys) if not (k in seen or add(k))]
            del keys
            if count + found + len(fresh) > limit:
                fresh = fresh[: limit - count - found]
                truncated = True
            if fresh:
                idx = np.asarray(fresh, dtype=np.intp)
                new_parts.append(succ[idx])
                parent_parts.append(rows[idx].astype(np.int64) + offset)
                via_parts.append(np.full(idx.size, mode_id, dtype=np.int64))
                found += idx.size
            degree = max(degree, int(out_degree.max()))
            need = estimate(count + found, level_edges, frontier_n, transient)
            if need > budget:
                if on_memory == "raise":
                    raise refuse(count + found, need)
                memory, truncated = str(refuse(count + found, need)), True
            if truncated:
                break
        edges += level_edges
        if not found:
            break
        offset += frontier.shape[0]
        level += 1
        frontier = cast(
            NDArray[np.int16], np.concatenate(new_parts) if len(new_parts) > 1 else new_parts[0]
        )
        levels.append(frontier)
        parents.append(np.concatenate(parent_parts))
        vias.append(np.concatenate(via_parts))
        depths.append(np.full(found, level, dtype=np.int64))
        count += found
    del seen
    return ReachabilityGraph(
        net=net,
        states=np.concatenate(levels),
        parent=np.concatenate(parents),
        via=np.concatenate(vias),
        depth=np.concatenate(depths),
        truncated=truncated,
        supervised=supervised,
        limit=int(limit),
        overflow=overflow,
        memory=memory,
    )


@dataclass(frozen=True)
class SafetyReport:
    """The Rule-5 verdict of a reachability analysis.

    Attributes
    ----------
    n_markings : int
        Reachable markings found (at most ``limit``).
    safe : bool or None
        False when a reachable marking breaks Rule 5; True when none does and the
        exploration was complete; None when the limit was hit before a violation was
        found (safety unknown).
    counterexample : list of (str, Kind) or None
        A shortest firing sequence from the initial marking to a Rule-5 violation.
    violation_marking : Marking or None
        The marking the counterexample reaches.
    violation_places : list of str
        The places where that marking breaks Rule 5.
    truncated : bool
        Whether the limit was hit.
    supervised : bool
        Whether the Rule-5 supervisor was applied.
    limit : int
        The limit used.
    overflow : str
        Empty, or why the exploration stopped before the limit: a firing would have put
        more than 32767 tokens on a place (see :func:`explore`); ``truncated`` is then
        True, and the verdict is UNSAFE if a violation was found before, else UNKNOWN.
    memory : str
        Empty, or the memory-bound refusal that stopped the exploration before the limit
        (``check_safety(..., on_memory="stop")``, or a violation found before the
        bound); ``truncated`` is then True.
    """

    n_markings: int
    safe: bool | None
    counterexample: list[tuple[str, Kind]] | None
    violation_marking: Marking | None
    violation_places: list[str]
    truncated: bool
    supervised: bool
    limit: int
    graph: ReachabilityGraph | None = field(default=None, repr=False, compare=False)
    overflow: str = ""
    memory: str = ""

    @property
    def stopped_by(self) -> StoppedBy | None:
        """What stopped a partial exploration: ``"limit"``, ``"token_bound"`` or
        ``"memory"``; None when it was complete."""
        return _stopped_by(self.truncated, self.overflow, self.memory)

    @property
    def message(self) -> str:
        """A one-paragraph verdict for people."""
        who = "supervised" if self.supervised else "unsupervised"
        head = f"{who} net: {self.n_markings} reachable marking(s)"
        if self.safe is False:
            steps = ", ".join(f"{t} ({k.value})" for t, k in self.counterexample or [])
            return (
                f"{head}; UNSAFE: Rule 5 broken at place(s) {self.violation_places} after "
                f"{len(self.counterexample or [])} firing(s): [{steps}]"
            )
        by = self.stopped_by
        if self.safe is None and by is not None:
            cause = stop_cause(
                by,
                limit=self.limit,
                detail=self.overflow or self.memory,
                between=" and no Rule-5 violation among them: safety UNKNOWN",
            )
            return f"{head}; {cause}"
        return f"{head}; safe: no reachable marking breaks Rule 5"

    def as_dict(self) -> dict[str, object]:
        """A JSON-friendly view."""
        return {
            "supervised": self.supervised,
            "n_markings": self.n_markings,
            "truncated": self.truncated,
            "limit": self.limit,
            "stopped_by": self.stopped_by,
            "overflow": self.overflow or None,
            "memory": self.memory or None,
            "safe": self.safe,
            "counterexample": None
            if self.counterexample is None
            else [{"transition": t, "kind": k.value} for t, k in self.counterexample],
            "violation_places": list(self.violation_places),
        }


def check_safety(
    net: PetriNet,
    *,
    limit: int = 1_000_000,
    supervised: bool = False,
    max_bytes: int | None = None,
    reserve_per_marking: int = 0,
    reserve_per_edge: int = 0,
    on_memory: Literal["raise", "stop"] = "raise",
) -> SafetyReport:
    """Decide whether a reachable marking breaks Rule 5 (Eq. 10).

    Parameters
    ----------
    net : PetriNet
        The net, from its initial marking.
    limit : int, optional
        Maximum number of markings to explore.
    supervised : bool, optional
        Verify the net under the Rule-5 supervisor instead.
    max_bytes, reserve_per_marking, reserve_per_edge : int, optional
        Memory bound of the exploration and reserves (see :func:`explore`).
    on_memory : {"raise", "stop"}, optional
        When the memory bound stops the exploration before a violation was found:
        raise :class:`PetriNetError` (the refusal of :func:`explore`), or report
        safety UNKNOWN as at the limit (``memory`` says why). A violation found before
        the bound is a proof of UNSAFE either way.

    Returns
    -------
    SafetyReport
        With a shortest counterexample when the net is unsafe (breadth-first order
        reaches a violation first along a shortest sequence). A firing that would pass
        32767 tokens at a place stops the exploration as the limit does
        (``explore(..., on_overflow="stop")``; ``overflow`` says so): a violation found
        before it is still a proof of UNSAFE; so is one found before the memory bound.

    Raises
    ------
    PetriNetError
        From :func:`explore`; or the memory refusal, when the bound stopped the
        exploration before any violation and ``on_memory`` is ``"raise"``.
    """
    if on_memory not in ("raise", "stop"):
        raise PetriNetError(f"on_memory must be 'raise' or 'stop', got {on_memory!r}")
    graph = explore(
        net,
        limit=limit,
        supervised=supervised,
        max_bytes=max_bytes,
        reserve_per_marking=reserve_per_marking,
        reserve_per_edge=reserve_per_edge,
        on_overflow="stop",
        on_memory="stop",
    )
    bad = np.flatnonzero(graph.rule5_violating())
    if graph.memory and not bad.size and on_memory == "raise":
        raise PetriNetError(graph.memory)
    if bad.size:
        i = int(bad[0])
        marking = graph.marking(i)
        return SafetyReport(
            n_markings=graph.n_markings,
            safe=False,
            counterexample=graph.path_to(i),
            violation_marking=marking,
            violation_places=net.rule5_violations(marking),
            truncated=graph.truncated,
            supervised=supervised,
            limit=int(limit),
            graph=graph,
            overflow=graph.overflow,
            memory=graph.memory,
        )
    return SafetyReport(
        n_markings=graph.n_markings,
        safe=None if graph.truncated else True,
        counterexample=None,
        violation_marking=None,
        violation_places=[],
        truncated=graph.truncated,
        supervised=supervised,
        limit=int(limit),
        graph=graph,
        overflow=graph.overflow,
        memory=graph.memory,
    )
