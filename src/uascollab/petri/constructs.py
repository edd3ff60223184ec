"""Classification of a net into the five constructs of Fig. 1 (Section II).

For any :class:`~uascollab.petri.net.PetriNet`, per co-worker kind ``k``:

* **cyclic**: a transition ``zeta`` with arcs ``(p, zeta)`` and ``(zeta, p)`` in
  ``E_k`` (Def. 3, the task progresses at the same workstation); places ``(p,)``.
* **conflict**: a place ``p`` left by transitions of ``N_k(p)`` (kind-``k`` arcs
  ``(p, zeta)`` that are not cyclic) towards two or more workstations, ``|R_k(p)| > 1``
  (Section II: the co-worker chooses its next task); places ``(p, *R_k(p))``.
* **sequential**: a place ``p`` whose leaving transitions all have one input place and
  all lead to one non-cyclic output place ``p'`` (the target is known, ``|R_k(p)| =
  1``; usually one transition, but two transitions from ``p`` to ``p'`` are still one
  possible target); places ``(p, p')``.
* **dependency**: a transition with two or more input places (arcs of either kind,
  Rule 4); places are its inputs then its outputs.
* **concurrency**: a transition with two or more non-cyclic output places of one kind
  (one co-worker starts several tasks; a human output and a UAS output of one
  transition are two co-workers, one task each); places are its inputs then its
  outputs, ``kinds`` the kinds with two or more.

A transition can be both a dependency and a concurrency; each is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uascollab.petri.marking import KINDS, Kind
from uascollab.petri.net import PetriNet

__all__ = ["CONSTRUCT_NAMES", "Construct", "classify_constructs"]

#: The construct names, in the order of Section II.
CONSTRUCT_NAMES: tuple[str, ...] = ("cyclic", "sequential", "conflict", "dependency", "concurrency")


@dataclass(frozen=True)
class Construct:
    """One construct instance of a net.

    Attributes
    ----------
    name : str
        One of :data:`CONSTRUCT_NAMES`.
    places : tuple of str
        The places involved (see the module docstring for the order).
    transitions : tuple of str
        The transitions involved.
    kinds : tuple of Kind
        The co-worker kinds whose arcs form it.
    """

    name: str
    places: tuple[str, ...]
    transitions: tuple[str, ...]
    kinds: tuple[Kind, ...]

    def as_dict(self) -> dict[str, object]:
        """A JSON-friendly view."""
        return {
            "name": self.name,
            "places": list(self.places),
            "transitions": list(self.transitions),
            "kinds": [k.value for k in self.kinds],
        }


def classify_constructs(net: PetriNet) -> list[Construct]:
    """List the cyclic, sequential, conflict, dependency and concurrency constructs.

    Parameters
    ----------
    net : PetriNet
        Any net.

    Returns
    -------
    list of Construct
        Grouped by construct name in :data:`CONSTRUCT_NAMES` order, then by kind
        (human first) and declaration order.
    """
    P, T = net.places, net.transitions
    pre = {k: net.pre(k) > 0 for k in KINDS}
    post = {k: net.post(k) > 0 for k in KINDS}
    cyc = {k: pre[k] & post[k] for k in KINDS}
    leave = {k: pre[k] & ~cyc[k] for k in KINDS}  # (p, zeta) arcs that leave p
    out_nc = {k: post[k] & ~cyc[k] for k in KINDS}  # (zeta, p') arcs that are not cyclic
    any_in = pre[Kind.HUMAN] | pre[Kind.UAS]
    any_out_nc = out_nc[Kind.HUMAN] | out_nc[Kind.UAS]
    n_in = any_in.sum(axis=0)

    found: dict[str, list[Construct]] = {name: [] for name in CONSTRUCT_NAMES}
    for kind in KINDS:
        for p, t in zip(*np.nonzero(cyc[kind]), strict=True):
            found["cyclic"].append(Construct("cyclic", (P[p],), (T[t],), (kind,)))
        for p in range(len(P)):
            ts = np.flatnonzero(leave[kind][p])
            targets = np.flatnonzero(np.any(out_nc[kind][:, ts], axis=1))
            if ts.size >= 2 and targets.size >= 2:
                found["conflict"].append(
                    Construct(
                        "conflict",
                        (P[p], *(P[i] for i in targets)),
                        tuple(T[t] for t in ts),
                        (kind,),
                    )
                )
            elif ts.size >= 1 and targets.size == 1 and all(
                    n_in[t] == 1 and np.count_nonzero(out_nc[kind][:, t]) == 1 for t in ts):
                found["sequential"].append(
                    Construct("sequential", (P[p], P[int(targets[0])]),
                              tuple(T[t] for t in ts), (kind,)))
    for t in range(len(T)):
        ins = tuple(P[i] for i in np.flatnonzero(any_in[:, t]))
        outs = tuple(P[i] for i in np.flatnonzero(any_out_nc[:, t]))
        kinds = tuple(k for k in KINDS if pre[k][:, t].any() or post[k][:, t].any())
        if n_in[t] >= 2:
            found["dependency"].append(Construct("dependency", ins + outs, (T[t],), kinds))
        several = tuple(k for k in KINDS if np.count_nonzero(out_nc[k][:, t]) >= 2)
        if several:
            found["concurrency"].append(Construct("concurrency", ins + outs, (T[t],), several))
    return [c for name in CONSTRUCT_NAMES for c in found[name]]
