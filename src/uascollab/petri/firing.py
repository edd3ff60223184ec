"""Firing modes and their vectorised application to batches of markings (Rules 2-4).

A *firing mode* is a pair (transition, kind): the transition fired by a co-worker
of that kind. A net has one mode per transition and per kind that has at least one
arc at that transition. Markings are handled as *stacked* state rows
``[M_H(p_1..p_n), M_U(p_1..p_n)]`` so that a batch of markings is one integer array
of shape (n_markings, 2 n_places) and enabling a mode is one comparison over the
batch (DESIGN.md, example 1).

Rules implemented here (docs/paper-readings.md):

* Rules 2-3 (Eqs. 8-9): an ordinary transition fires for kind ``k`` when every input
  place ``p`` holds ``M_k(p) >= W_k(p, zeta)``; it removes and adds tokens of kind
  ``k`` only, so the state changes by the column ``C_k = Post_k - Pre_k``.
* Rule 4: a *dependency* transition (two or more input places, arcs of either kind)
  needs, at each input place ``p``, at least ``w(p) = max(W_H(p, zeta), W_U(p, zeta))``
  co-workers of either kind. Fired for kind ``k`` it consumes ``w(p)`` co-workers at
  each input place, those of kind ``k`` first and then of the other kind, requires
  that at least one consumed co-worker is of kind ``k`` (the one who carries on), and
  adds tokens along the kind-``k`` output arcs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uascollab.petri.marking import Kind

__all__ = ["Mode", "apply_mode"]


@dataclass(frozen=True)
class Mode:
    """One firing mode compiled to column indices of the stacked state.

    Attributes
    ----------
    transition : int
        Transition index.
    kind : Kind
        The kind of co-worker that fires it.
    dependency : bool
        Whether Rule 4 applies (the transition has two or more input places).
    pre_cols, pre_vals : ndarray of int, shape (n_in,)
        Ordinary modes: stacked columns and weights consumed (kind ``kind`` only).
    dep_places, dep_weights : ndarray of int, shape (n_in,)
        Dependency modes: input place indices and the Rule-4 weights ``w(p)``.
    post_cols, post_vals : ndarray of int, shape (n_out,)
        Stacked columns and weights produced (kind ``kind`` only).
    """

    transition: int
    kind: Kind
    dependency: bool
    pre_cols: NDArray[np.intp]
    pre_vals: NDArray[np.int64]
    dep_places: NDArray[np.intp]
    dep_weights: NDArray[np.int64]
    post_cols: NDArray[np.intp]
    post_vals: NDArray[np.int64]


def apply_mode(
    states: NDArray[np.integer], mode: Mode, n_places: int
) -> tuple[NDArray[np.intp], NDArray[np.integer]]:
    """Fire one mode from every marking of a batch where it is enabled.

    Parameters
    ----------
    states : ndarray of int, shape (n, 2 n_places)
        Stacked markings ``[M_H, M_U]``.
    mode : Mode
        The compiled firing mode.
    n_places : int
        Number of places (the offset of the UAS block).

    Returns
    -------
    rows : ndarray of intp, shape (m,)
        Indices of the markings of ``states`` that enable the mode.
    successors : ndarray, shape (m, 2 n_places), same dtype as ``states``
        The markings reached by firing the mode from ``states[rows]``.
    """
    if not mode.dependency:
        if mode.pre_cols.size:
            ok = np.all(states[:, mode.pre_cols] >= mode.pre_vals, axis=1)
            rows = np.flatnonzero(ok)
        else:
            rows = np.arange(states.shape[0], dtype=np.intp)
        succ = states[rows]
        if mode.pre_cols.size:
            succ[:, mode.pre_cols] -= mode.pre_vals.astype(succ.dtype)
    else:
        own = 0 if mode.kind is Kind.HUMAN else n_places
        other = n_places - own
        own_cols = own + mode.dep_places
        other_cols = other + mode.dep_places
        have_own = states[:, own_cols]
        have_other = states[:, other_cols]
        ok = np.all(have_own + have_other >= mode.dep_weights, axis=1) & np.any(
            have_own > 0, axis=1
        )
        rows = np.flatnonzero(ok)
        succ = states[rows]
        w = mode.dep_weights.astype(succ.dtype)
        take_own = np.minimum(have_own[rows], w)
        succ[:, own_cols] -= take_own
        succ[:, other_cols] -= w - take_own
    if mode.post_cols.size:
        succ[:, mode.post_cols] += mode.post_vals.astype(succ.dtype)
    return rows, succ
