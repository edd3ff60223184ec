"""Nets shared by the Petri-net tests, built from their textual descriptions.

Imported by the test modules as a plain module (its basename is unique in tests/).
"""

from __future__ import annotations

import itertools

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
