"""Hypothesis properties: state equation, non-negativity, and the Rule-5 supervisor."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from petri_test_nets import random_net

from uascollab.petri import Kind, PetriNet, explore

SETTINGS = settings(max_examples=60, deadline=None)


def _firing_walk(net: PetriNet, data: st.DataObject, steps: int) -> list[tuple[str, Kind]]:
    m = net.initial_marking
    fired = []
    for _ in range(steps):
        enabled = net.enabled(m)
        if not enabled:
            break
        t, k = data.draw(st.sampled_from(enabled))
        m = net.fire(m, t, k)
        fired.append((t, k))
        assert (m.human >= 0).all() and (m.uas >= 0).all()  # Rule 1
    return fired


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), data=st.data(), steps=st.integers(0, 25))
def test_state_equation_per_kind(seed: int, data: st.DataObject, steps: int) -> None:
    # ordinary transitions only (<= 1 input place): M = M0 + C_k sigma_k for each kind
    rng = np.random.default_rng(seed)
    net = random_net(rng, n_places=4, n_transitions=4, single_input=True)
    fired = _firing_walk(net, data, steps)
    m = net.initial_marking
    for t, k in fired:
        m = net.fire(m, t, k)
    for kind in Kind:
        sigma = np.zeros(len(net.transitions), dtype=np.int64)
        for t, k in fired:
            if k is kind:
                sigma[net.transitions.index(t)] += 1
        expected = net.initial_marking.of(kind) + net.incidence(kind) @ sigma
        np.testing.assert_array_equal(m.of(kind), expected)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), data=st.data(), steps=st.integers(0, 25))
def test_state_equation_with_dependencies(seed: int, data: st.DataObject, steps: int) -> None:
    # with Rule-4 transitions the kinds of consumed tokens may mix, but the total count
    # obeys M_H + M_U = M0 + sum over firings of (Post_k - Pre) with Pre the Rule-4 weight
    # max(W_H, W_U) at dependency transitions and Pre_k elsewhere
    rng = np.random.default_rng(seed)
    net = random_net(rng, n_places=4, n_transitions=4)
    fired = _firing_walk(net, data, steps)
    m = net.initial_marking
    total = (net.initial_marking.human + net.initial_marking.uas).copy()
    for t, k in fired:
        m = net.fire(m, t, k)
        j = net.transitions.index(t)
        if net.is_dependency(t):
            pre = np.maximum(net.pre(Kind.HUMAN)[:, j], net.pre(Kind.UAS)[:, j])
        else:
            pre = net.pre(k)[:, j]
        total += net.post(k)[:, j] - pre
    np.testing.assert_array_equal(m.human + m.uas, total)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_supervisor_keeps_rule5(seed: int) -> None:
    rng = np.random.default_rng(seed)
    net = random_net(rng, n_places=int(rng.integers(2, 5)), n_transitions=4, max_tokens=2)
    if not net.rule5_ok(net.initial_marking):
        # a supervisor cannot repair the start: make it safe by removing the UAS there
        m0 = net.initial_marking
        bad = [net.places[i] for i in np.flatnonzero((m0.uas > 0) & (m0.uas + m0.human > 2))]
        net = PetriNet(
            net.places,
            net.transitions,
            net.arcs(Kind.HUMAN),
            net.arcs(Kind.UAS),
            {p: int(c) for p, c in zip(net.places, m0.human, strict=True)},
            {p: int(c) for p, c in zip(net.places, m0.uas, strict=True) if p not in bad},
        )
    graph = explore(net, limit=500, supervised=True)
    n = net.n_places
    h, u = graph.states[:, :n].astype(int), graph.states[:, n:].astype(int)
    assert not np.any((u > 0) & (u + h > 2))  # Eq. 10 written out
    assert (graph.states >= 0).all()
    # supervision never adds markings: the supervised set is inside the unsupervised one
    free = explore(net, limit=2000)
    if not free.truncated and not graph.truncated:
        keys = {r.tobytes() for r in free.states}
        assert all(r.tobytes() in keys for r in graph.states)
