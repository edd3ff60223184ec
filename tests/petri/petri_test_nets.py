"""Nets shared by the Petri-net tests, built from their textual descriptions.

Imported by the test modules as a plain module (its basename is unique in tests/).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from uascollab.petri import PetriNet

R_H_PAPER = {
    "1": ("6", "11", "16"),
    "2": ("7", "12", "17"),
    "3": ("8", "13", "18"),
    "4": ("9", "14", "19"),
    "5": ("10", "15", "20"),
}


def build_paper_net() -> PetriNet:
    """The Fig. 3 reconstruction (issue 3 / assignment text)."""
    places = [str(i) for i in range(1, 34)]
    transitions: list[str] = []
    h: list[tuple[str, str, int]] = []
    u: list[tuple[str, str, int]] = []

    def tr(name: str, arcs: list[tuple[str, str, int]], ins: list[str], outs: list[str]) -> None:
        transitions.append(name)
        arcs.extend((p, name, 1) for p in ins)
        arcs.extend((name, p, 1) for p in outs)

    for p, targets in R_H_PAPER.items():
        for q in targets:
            tr(f"h{p}_{q}", h, [p], [q])
    for q in range(6, 21):
        tr(f"c{q}", h, [str(q)], [str(q)])
    tr("h14_22", h, ["14"], ["22"])
    tr("h20_22", h, ["20"], ["22"])
    tr("d16_17", h, ["16", "17"], ["23"])
    tr("f23", h, ["23"], ["24", "25"])
    tr("j24_25", h, ["24", "25"], ["26"])
    tr("h26_27", h, ["26"], ["27"])
    tr("u21_22", u, ["21"], ["22"])
    tr("c22u", u, ["22"], ["22"])
    ring = ["22", *(str(i) for i in range(28, 34)), "22"]
    for a, b in itertools.pairwise(ring):
        tr(f"u{a}_{b}", u, [a], [b])
    return PetriNet(
        places, transitions, h, u, {str(i): 1 for i in range(1, 6)}, {"21": 1}, name="paper-fig3"
    )


def build_dining_philosophers(n: int) -> PetriNet:
    """Classic dining philosophers: think_i, eat_i, fork_i; take_i needs forks i and i+1."""
    places = [f"think{i}" for i in range(n)] + [f"eat{i}" for i in range(n)]
    places += [f"fork{i}" for i in range(n)]
    transitions = [f"take{i}" for i in range(n)] + [f"put{i}" for i in range(n)]
    arcs: list[tuple[str, str, int]] = []
    for i in range(n):
        j = (i + 1) % n
        arcs += [(f"think{i}", f"take{i}", 1), (f"fork{i}", f"take{i}", 1)]
        arcs += [(f"fork{j}", f"take{i}", 1), (f"take{i}", f"eat{i}", 1)]
        arcs += [(f"eat{i}", f"put{i}", 1), (f"put{i}", f"think{i}", 1)]
        arcs += [(f"put{i}", f"fork{i}", 1), (f"put{i}", f"fork{j}", 1)]
    marking = {f"think{i}": 1 for i in range(n)} | {f"fork{i}": 1 for i in range(n)}
    return PetriNet(places, transitions, arcs, [], marking, {}, name=f"philosophers-{n}")


def build_token_ring(n_places: int, n_tokens: int, kind: str = "human") -> PetriNet:
    """A ring p0 -> t0 -> p1 -> ... -> p0 holding n_tokens tokens at p0."""
    places = [f"p{i}" for i in range(n_places)]
    transitions = [f"t{i}" for i in range(n_places)]
    arcs = []
    for i in range(n_places):
        arcs += [(f"p{i}", f"t{i}", 1), (f"t{i}", f"p{(i + 1) % n_places}", 1)]
    marking = {"p0": n_tokens}
    if kind == "human":
        return PetriNet(places, transitions, arcs, [], marking, {}, name="ring")
    return PetriNet(places, transitions, [], arcs, {}, marking, name="ring")


def random_net(
    rng: np.random.Generator,
    *,
    n_places: int = 4,
    n_transitions: int = 4,
    max_weight: int = 2,
    max_tokens: int = 2,
    single_input: bool = False,
    uas: bool = True,
) -> PetriNet:
    """A random two-kind net; with ``single_input`` every transition has <= 1 input place."""
    places = [f"p{i}" for i in range(n_places)]
    transitions = [f"t{j}" for j in range(n_transitions)]
    arcs: dict[str, dict[tuple[str, str], int]] = {"human": {}, "uas": {}}
    kinds = ["human", "uas"] if uas else ["human"]
    for t in transitions:
        inputs = (
            [places[int(rng.integers(n_places))]]
            if single_input
            else [p for p in places if rng.random() < 0.35]
        )
        for p in inputs:
            for k in kinds:
                if rng.random() < 0.6:
                    arcs[k][(p, t)] = int(rng.integers(1, max_weight + 1))
        for p in places:
            for k in kinds:
                if rng.random() < 0.3:
                    arcs[k][(t, p)] = int(rng.integers(1, max_weight + 1))
    mh = {p: int(rng.integers(0, max_tokens + 1)) for p in places}
    mu = {p: int(rng.integers(0, 2)) for p in places} if uas else {}
    return PetriNet(
        places,
        transitions,
        [(s, d, w) for (s, d), w in arcs["human"].items()],
        [(s, d, w) for (s, d), w in arcs["uas"].items()],
        mh,
        mu,
        name="random",
    )


def _naive_compile(net: PetriNet) -> list[tuple]:
    """Per (transition, kind): Rule-4 inputs, pre and post lists, written from the arcs."""
    n = len(net.places)
    idx = {p: i for i, p in enumerate(net.places)}
    w = {k: {(s, d): wt for s, d, wt in net.arcs(k)} for k in ("human", "uas")}
    out = []
    for t in net.transitions:
        inputs: dict[int, int] = {}
        for k in ("human", "uas"):
            for (s, d), wt in w[k].items():
                if d == t:
                    inputs[idx[s]] = max(inputs.get(idx[s], 0), wt)
        for k, off, other in (("human", 0, n), ("uas", n, 0)):
            if not any(t in arc for arc in w[k]):
                continue
            pre = [(idx[s], wt) for (s, d), wt in w[k].items() if d == t]
            post = [(idx[d], wt) for (s, d), wt in w[k].items() if s == t]
            out.append((t, k, off, other, len(inputs) >= 2, list(inputs.items()), pre, post))
    return out


def naive_successors(
    net: PetriNet, state: tuple[int, ...], supervised: bool = False, compiled: list | None = None
) -> list[tuple[tuple[str, str], tuple[int, ...]]]:
    """Successors by a direct, loop-by-loop transcription of Rules 2-5 (independent code)."""
    n = len(net.places)
    out = []
    for t, k, off, other, dependency, inputs, pre, post in compiled or _naive_compile(net):
        new = list(state)
        if dependency:  # Rule 4
            if not all(state[i] + state[n + i] >= need for i, need in inputs):
                continue
            if not any(state[off + i] > 0 for i, _ in inputs):
                continue
            for i, need in inputs:
                own = min(state[off + i], need)
                new[off + i] -= own
                new[other + i] -= need - own
        else:  # Rules 2-3
            if not all(state[off + i] >= wt for i, wt in pre):
                continue
            for i, wt in pre:
                new[off + i] -= wt
        for i, wt in post:
            new[off + i] += wt
        if supervised:
            broken = False
            for i in range(n):
                grew = new[i] > state[i] or new[n + i] > state[n + i]
                if grew and new[n + i] > 0 and new[n + i] + new[i] > 2:
                    broken = True
            if broken:
                continue
        out.append(((t, k), tuple(new)))
    return out


def naive_reachable(
    net: PetriNet, supervised: bool = False, cap: int = 10**6
) -> dict[tuple[int, ...], int] | None:
    """All reachable stacked markings with their BFS depth (plain Python); None past ``cap``."""
    start = tuple(int(x) for x in net.initial_marking.stacked())
    depth = {start: 0}
    frontier = [start]
    compiled = _naive_compile(net)
    while frontier:
        nxt = []
        for s in frontier:
            for _, s2 in naive_successors(net, s, supervised, compiled):
                if s2 not in depth:
                    depth[s2] = depth[s] + 1
                    nxt.append(s2)
                    if len(depth) > cap:
                        return None
        frontier = nxt
    return depth


def violates_rule5(state: tuple[int, ...], n: int) -> bool:
    """Eq. 10 written out: a UAS at p and more than 2 co-workers there."""
    return any(state[n + i] > 0 and state[n + i] + state[i] > 2 for i in range(n))


@functools.cache
def paper_naive(supervised: bool) -> dict[tuple[int, ...], int]:
    """The naive reachable set of the paper net, computed once per test session."""
    result = naive_reachable(build_paper_net(), supervised)
    assert result is not None
    return result
