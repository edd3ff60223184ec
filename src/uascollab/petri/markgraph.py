"""The reachable-marking graph as arrays: a row index and the firing edges.

Helpers of :mod:`uascollab.petri.supervisor`: successors are matched to rows through
sorted mixed-radix int64 keys (or a dict of row bytes when the keys would overflow),
edges are found by applying each firing mode to all markings at once, and the
synthesis fixpoint is one breadth-first search over the reversed human edges. The
synthesis' memory estimate (:class:`Budget`) is kept here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import breadth_first_order

from uascollab.errors import PetriNetError
from uascollab.petri.firing import Mode, apply_mode
from uascollab.petri.marking import Kind
from uascollab.petri.memory import format_over
from uascollab.petri.messages import short
from uascollab.petri.net import PetriNet
from uascollab.petri.reachability import ReachabilityGraph

__all__ = [
    "SYNTHESIS_BYTES_PER_EDGE",
    "Budget",
    "Edges",
    "RowIndex",
    "backward_bfs",
    "firing_edges",
    "synthesis_bytes_per_marking",
]

#: Estimated bytes per firing edge of the synthesis: source, target and mode (8 bytes
#: each, twice while the parts are joined) and the sparse matrices of the two
#: breadth-first searches.
SYNTHESIS_BYTES_PER_EDGE = 100


def synthesis_bytes_per_marking(n_places: int) -> int:
    """Estimated bytes per marking of the synthesis (row index and masks)."""
    return 2 * 2 * n_places + 160


class Budget:
    """Running memory estimate of a synthesis, checked against its limit."""

    def __init__(self, net: PetriNet, n_markings: int, max_bytes: int) -> None:
        self.net, self.n, self.max_bytes = net, n_markings, max_bytes
        self.used = n_markings * synthesis_bytes_per_marking(net.n_places)
        self.check()

    def add_edges(self, count: int) -> None:
        self.used += count * SYNTHESIS_BYTES_PER_EDGE
        self.check()

    def check(self) -> None:
        """Raise :class:`PetriNetError` once the estimate passes the limit."""
        if self.used > self.max_bytes:
            used, limit = format_over(self.used, self.max_bytes)
            raise PetriNetError(
                f"UAS-only supervisor synthesis of net {short(self.net.name)} over {self.n} "
                f"markings: the markings and the firing edges found so far need an "
                f"estimated {used}, over the memory limit of {limit} left for it; lower "
                "--limit or raise --max-memory"
            )

_CHUNK = 1 << 17  # markings per apply_mode call (bounds the temporary successor arrays)
_KEY_LIMIT = 1 << 62  # largest radix product for int64 keys; past it, hashed keys
_HASH_SEED = 0x5EED_0F_1E7


def _hash_multipliers(size: int) -> NDArray[np.int64]:
    """Fixed random odd int64 multipliers of the hashed keys (seeded: reproducible)."""
    rng = np.random.default_rng(_HASH_SEED)
    return rng.integers(1, 2**62, size=size, dtype=np.int64) | 1


class RowIndex:
    """Exact lookup of stacked markings among the rows of a state array.

    Each row gets a key, and sorted keys are searched with :func:`numpy.searchsorted`:

    * ``dense``: the mixed-radix key ``sum_c x_c prod_{c' < c} (max_c' + 1)`` over the
      columns that are not always 0, unique by construction, while the radix product
      stays below ``2**62``;
    * ``hashed`` (wider nets, for example 64 or more places that ever hold a token):
      ``sum_c x_c r_c`` with fixed random odd int64 ``r_c``, wrapping modulo
      ``2**64``. The keys of the states are checked to be distinct, and every match is
      confirmed by comparing the whole row, so a lookup stays exact;
    * otherwise (two states with the same hashed key, which is very unlikely), a dict
      of the rows' bytes.

    Both key kinds are linear in the row, so the key of a successor is the source's key
    plus the change on the columns a firing touches (:func:`firing_edges`).
    """

    def __init__(self, states: NDArray[np.int16]) -> None:
        self.states = states
        self.maxes = states.max(axis=0).astype(np.int64) if states.size else np.zeros(0, np.int64)
        self.cols = np.flatnonzero(self.maxes > 0)
        total = 1  # a Python int: the radix product is checked before it is stored
        mult = np.zeros(states.shape[1], dtype=np.int64)
        for c in self.cols:
            if total >= _KEY_LIMIT:
                break
            mult[c] = total
            total *= int(self.maxes[c]) + 1
        self.dense = total < _KEY_LIMIT
        self.hashed = False
        if not self.dense:
            mult = np.zeros(states.shape[1], dtype=np.int64)
            mult[self.cols] = _hash_multipliers(self.cols.size)
        self.mult = mult
        self.keys = self.row_keys(states)
        self.order = np.argsort(self.keys, kind="stable")
        self.sorted = self.keys[self.order]
        if not self.dense:
            self.hashed = not bool(np.any(self.sorted[1:] == self.sorted[:-1]))
            if not self.hashed:  # a collision among the states: exact bytes, dict lookup
                self.table = {k: i for i, k in enumerate(self._bytes(states))}

    @property
    def sorted_keys(self) -> bool:
        """Whether lookups go through the sorted keys (dense or hashed)."""
        return self.dense or self.hashed

    def row_keys(self, rows: NDArray[np.integer]) -> NDArray[np.int64]:
        """Keys of ``rows`` (int64 arithmetic, wrapping for hashed keys)."""
        keys = np.zeros(rows.shape[0], dtype=np.int64)
        with np.errstate(over="ignore"):
            for c in self.cols:
                keys += rows[:, c].astype(np.int64) * self.mult[c]
        return keys

    @staticmethod
    def _bytes(rows: NDArray[np.integer]) -> list[bytes]:
        rows = np.ascontiguousarray(rows, dtype=np.int16)
        row_dtype = np.dtype((np.void, rows.shape[1] * rows.dtype.itemsize))
        return cast(list[bytes], rows.view(row_dtype).ravel().tolist())

    def find_keys(
        self,
        keys: NDArray[np.int64],
        inside: NDArray[np.bool_],
        rows: NDArray[np.integer] | None = None,
    ) -> NDArray[np.int64]:
        """Rows holding ``keys`` (-1 where absent or where ``inside`` is False).

        With hashed keys, ``rows`` (the markings looked up) confirm each match.
        """
        out = np.full(keys.size, -1, dtype=np.int64)
        if self.sorted.size == 0:
            return out
        pos = np.minimum(np.searchsorted(self.sorted, keys), self.sorted.size - 1)
        hit = inside & (self.sorted[pos] == keys)
        out[hit] = self.order[pos[hit]]
        if self.hashed:
            if rows is None:
                raise ValueError("hashed keys need the rows to confirm a match")
            found = np.flatnonzero(out >= 0)
            same = np.all(self.states[out[found]] == rows[found], axis=1)
            out[found[~same]] = -1
        return out

    def lookup(self, rows: NDArray[np.integer]) -> NDArray[np.int64]:
        """Row index of each marking in ``rows`` (-1 where it is not among the states)."""
        if rows.shape[0] == 0:
            return np.full(0, -1, dtype=np.int64)
        inside = np.all((rows >= 0) & (rows <= self.maxes), axis=1)
        if not self.sorted_keys:
            get = self.table.get
            keys = self._bytes(rows)
            found = np.fromiter((get(k, -1) for k in keys), dtype=np.int64, count=len(keys))
            return np.where(inside, found, -1)
        return self.find_keys(self.row_keys(rows), inside, rows)


@dataclass(frozen=True)
class Edges:
    """Firing edges of the reachable-marking graph (any order); ``dst = -1`` outside it."""

    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    mode: NDArray[np.int64]


def _mode_cols(mode: Mode, n: int) -> NDArray[np.intp]:
    """The stacked columns a firing mode can change."""
    dep = np.concatenate([mode.dep_places, n + mode.dep_places])
    cols = [mode.pre_cols, mode.post_cols, dep, mode.reset_cols]
    return np.unique(np.concatenate(cols).astype(np.intp))


def firing_edges(
    graph: ReachabilityGraph, index: RowIndex, kind: Kind, budget: Budget | None = None
) -> Edges:
    """Every kind-``kind`` firing of every marking, as (source row, target row, mode).

    The markings are visited in key order, so that the successor keys of a mode
    (the source key plus the change on the columns the mode touches) come nearly
    sorted, which keeps :func:`numpy.searchsorted` cache-friendly.
    """
    net = graph.net
    n = net.n_places
    states = graph.states[index.order] if index.sorted_keys else graph.states
    src_keys = index.sorted if index.sorted_keys else None
    src_parts, dst_parts, mode_parts = [], [], []
    for mode_id, mode in enumerate(net.modes):
        if mode.kind is not kind:
            continue
        cols = _mode_cols(mode, n)
        for start in range(0, graph.n_markings, _CHUNK):
            block = states[start : start + _CHUNK]
            rows, succ = apply_mode(block, mode, n)
            if rows.size == 0:
                continue
            if src_keys is None:
                dst = index.lookup(succ)
                src = rows.astype(np.int64) + start
            else:
                new, old = succ[:, cols], block[rows][:, cols]
                inside = np.all(new <= index.maxes[cols], axis=1)
                with np.errstate(over="ignore"):
                    delta = (new - old).astype(np.int64) @ index.mult[cols]
                    keys = src_keys[start + rows] + delta
                dst = index.find_keys(keys, inside, succ)
                src = index.order[start + rows]
            if budget is not None:
                budget.add_edges(rows.size)
            src_parts.append(src)
            dst_parts.append(dst)
            mode_parts.append(np.full(rows.size, mode_id, dtype=np.int64))
    if not src_parts:
        empty = np.zeros(0, dtype=np.int64)
        return Edges(empty, empty.copy(), empty.copy())
    src, dst, modes = (np.concatenate(p) for p in (src_parts, dst_parts, mode_parts))
    return Edges(src, dst, modes)


def backward_bfs(
    n: int, human: Edges, seeds: NDArray[np.bool_]
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Markings from which human firings reach a seed, and the next hop toward one.

    One breadth-first search on the reversed human edges from a virtual node ``n``
    joined to every seed. Returns ``(bad, next_row)``: ``next_row[i]`` is the marking a
    human firing from ``i`` leads to on a shortest path to a seed (``n`` at a seed,
    -1 outside ``bad``).
    """
    ok = human.dst >= 0
    seed_rows = np.flatnonzero(seeds)
    # reversed edges dst -> src, plus virtual -> seed
    rows = np.concatenate([human.dst[ok], np.full(seed_rows.size, n, dtype=np.int64)])
    cols = np.concatenate([human.src[ok], seed_rows.astype(np.int64)])
    adj = sp.csr_matrix((np.ones(rows.size, dtype=np.int32), (rows, cols)), shape=(n + 1, n + 1))
    order, pred = breadth_first_order(adj, n, directed=True, return_predecessors=True)
    bad = np.zeros(n + 1, dtype=bool)
    bad[order] = True
    nxt = np.where(pred >= 0, pred, -1).astype(np.int64)
    return bad[:n], nxt[:n]
