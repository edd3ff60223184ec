"""The UAS-only Rule-5 supervisor (humans uncontrollable), against plain-Python methods.

The independent references here are a loop-by-loop transcription of the firing rules
(``petri_test_nets.naive_successors``), the fixpoint of the synthesis written as a
plain ``while`` loop over a dict, and plain breadth-first searches of the closed loop.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from petri_test_nets import (
    _naive_compile,
    build_dining_philosophers,
    build_paper_net,
    naive_reachable,
    naive_successors,
    paper_naive,
    violates_rule5,
)

from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import (
    Kind,
    Marking,
    PetriNet,
    UasSupervisor,
    explore,
    markgraph,
    synthesize_uas_supervisor,
    write_pnml,
)

State = tuple[int, ...]


# ------------------------------------------------------------------ helpers
def crossing_rings(lh: int, nh: int, lu: int, nu: int) -> PetriNet:
    """A human ring and a UAS ring sharing place ``x``; humans start at h1, UAS at u1."""
    hp = ["x"] + [f"h{i}" for i in range(1, lh)]
    up = ["x"] + [f"u{i}" for i in range(1, lu)]
    transitions, human, uas = [], [], []
    for i in range(lh):
        transitions.append(f"th{i}")
        human += [(hp[i], f"th{i}", 1), (f"th{i}", hp[(i + 1) % lh], 1)]
    for i in range(lu):
        transitions.append(f"tu{i}")
        uas += [(up[i], f"tu{i}", 1), (f"tu{i}", up[(i + 1) % lu], 1)]
    return PetriNet(hp + up[1:], transitions, human, uas, {"h1": nh}, {"u1": nu}, name="crossing")


def walk_in_net() -> PetriNet:
    """Two humans walk into the place of a UAS that cannot move: no UAS-only supervisor."""
    return PetriNet(
        ["a", "b", "x", "y"],
        ["ha", "hb", "ux"],
        [("a", "ha", 1), ("ha", "b", 1), ("b", "hb", 1), ("hb", "x", 1)],
        [("y", "ux", 1), ("ux", "x", 1)],
        {"a": 2},
        {"x": 1, "y": 1},
        name="walk-in",
    )


def random_bounded_net(rng: np.random.Generator, n_places: int = 5, n_trans: int = 6) -> PetriNet:
    """A random token-conserving two-kind net (some dependency transitions), so bounded."""
    places = [f"p{i}" for i in range(n_places)]
    transitions = [f"t{j}" for j in range(n_trans)]
    arcs: dict[str, list[tuple[str, str, int]]] = {"human": [], "uas": []}
    for t in transitions:
        k = 2 if rng.random() < 0.3 else 1
        ins = rng.choice(places, size=k, replace=False)
        outs = rng.choice(places, size=k, replace=False)
        kinds = [["human"], ["uas"], ["human", "uas"]][int(rng.integers(3))]
        for kind in kinds:
            arcs[kind] += [(t, str(q), 1) for q in outs]
        for p in ins:
            for kind in kinds if k == 1 else [kinds[int(rng.integers(len(kinds)))]]:
                arcs[kind].append((str(p), t, 1))
    mh: dict[str, int] = {}
    for _ in range(3):
        p = str(rng.choice(places))
        mh[p] = mh.get(p, 0) + 1
    mu = {str(p): 1 for p in rng.choice(places, size=int(rng.integers(1, 3)), replace=False)}
    return PetriNet(places, transitions, arcs["human"], arcs["uas"], mh, mu, name="random")


def to_marking(state: State, n: int) -> Marking:
    return Marking(state[:n], state[n:])


def naive_synthesis(net: PetriNet) -> tuple[dict[State, list], set[State]]:
    """Reachable markings, their successors and the fixpoint ``bad`` set, in plain Python."""
    reach = naive_reachable(net)
    assert reach is not None
    compiled = _naive_compile(net)
    succ = {s: naive_successors(net, s, False, compiled) for s in reach}
    n = net.n_places
    bad = {s for s in reach if violates_rule5(s, n)}
    changed = True
    while changed:
        changed = False
        for s in reach:
            if s not in bad and any(k == "human" and s2 in bad for (_, k), s2 in succ[s]):
                bad.add(s)
                changed = True
    return succ, bad


def closed_loop_bfs(net: PetriNet, sup: UasSupervisor) -> set[State]:
    """Humans free, UAS firings filtered by ``sup.allows``: every marking reached."""
    n = net.n_places
    compiled = _naive_compile(net)
    start = tuple(int(x) for x in net.initial_marking.stacked())
    seen = {start}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for (t, k), s2 in naive_successors(net, s, False, compiled):
            if k == "uas" and not sup.allows(to_marking(s, n), t):
                continue
            if s2 not in seen:
                seen.add(s2)
                queue.append(s2)
    return seen


def graph_bad_set(sup: UasSupervisor) -> set[State]:
    return {tuple(int(x) for x in row) for row in sup.graph.states[sup.bad]}


# ------------------------------------------------------------------ the paper net
@pytest.fixture(scope="module")
def paper_sup() -> UasSupervisor:
    return synthesize_uas_supervisor(build_paper_net())


def test_paper_fixpoint_matches_plain_python(paper_sup: UasSupervisor) -> None:
    net = paper_sup.net
    succ, bad = naive_synthesis(net)
    assert set(succ) == set(paper_naive(False))
    assert graph_bad_set(paper_sup) == bad
    assert paper_sup.n_markings == len(succ)
    assert paper_sup.n_safe == len(succ) - len(bad)
    disabled = sum(
        1
        for s, out in succ.items()
        if s not in bad
        for (_, k), s2 in out
        if k == "uas" and s2 in bad
    )
    assert paper_sup.n_disabled == disabled


def test_paper_supervisor_exists_and_closed_loop_is_safe(paper_sup: UasSupervisor) -> None:
    net = paper_sup.net
    assert paper_sup.exists is True and paper_sup.complete and paper_sup.verified
    assert paper_sup.uncontrollable_path is None
    reached = closed_loop_bfs(net, paper_sup)
    assert not any(violates_rule5(s, net.n_places) for s in reached)
    assert len(reached) == paper_sup.n_closed_loop
    rows = {tuple(int(x) for x in r) for r in paper_sup.graph.states[paper_sup.closed_loop]}
    assert rows == reached
    # the UAS still gets to WS 22 in some runs
    i22 = net.n_places + net.places.index("22")
    assert any(s[i22] for s in reached)


def test_blocking_only_uas_rule5_moves_is_not_enough() -> None:
    """The motivation: the UAS enters 22 while it is safe, then two humans walk in."""
    net = build_paper_net()
    n = net.n_places
    compiled = _naive_compile(net)
    start = tuple(int(x) for x in net.initial_marking.stacked())
    seen, queue, violated = {start}, deque([start]), False
    while queue and not violated:
        s = queue.popleft()
        for (t, k), s2 in naive_successors(net, s, False, compiled):
            if k == "uas" and net.would_violate_rule5(to_marking(s, n), t, Kind.UAS):
                continue
            violated |= violates_rule5(s2, n)
            if s2 not in seen:
                seen.add(s2)
                queue.append(s2)
    assert violated


def test_paper_uas_waits_at_21(paper_sup: UasSupervisor) -> None:
    """u21_22 is disabled exactly when two humans are at 22 or can still get there."""
    net = paper_sup.net
    init = net.initial_marking
    assert paper_sup.disabled(init) == ["u21_22"]
    assert not paper_sup.allows(init, "u21_22")
    assert paper_sup.allows(init, "h4_9", kind=Kind.HUMAN)
    idx = {p: i for i, p in enumerate(net.places)}
    for row in np.flatnonzero(paper_sup.closed_loop)[::7]:
        m = paper_sup.graph.marking(int(row))
        if m.uas[idx["21"]] != 1:
            continue
        could_reach_22 = sum(int(m.human[idx[p]]) for p in ("4", "14", "5", "20", "22"))
        assert (paper_sup.disabled(m) == ["u21_22"]) == (could_reach_22 >= 2)
    # every disabled firing of the closed loop leads where humans alone break Rule 5
    for row, t, succ_row in paper_sup.disabled_examples(50):
        after = net.fire(paper_sup.graph.marking(row), t, Kind.UAS)
        path = paper_sup.human_path(succ_row)
        assert path is not None and all(k is Kind.HUMAN for _, k in path)
        for t2, k2 in path:
            after = net.fire(after, t2, k2)
        assert not net.rule5_ok(after)


def test_paper_figures(paper_sup: UasSupervisor) -> None:
    """The figures docs/petri.md quotes (computed by the independent test above too)."""
    doc = paper_sup.as_dict()
    assert doc["n_markings"] == 16000 and doc["n_violating"] == 80
    assert doc["n_safe"] == 15280 and doc["n_disabled"] == 1440
    assert doc["n_closed_loop"] == 10960 and doc["n_disabled_closed_loop"] == 720
    assert doc["exists"] is True and doc["initial_safe"] is True
    # only u21_22 is ever disabled in the closed loop; 80 markings leave the UAS at 21 for good
    examples = paper_sup.disabled_examples(10_000)
    assert len(examples) == 720 and {t for _, t, _ in examples} == {"u21_22"}
    net = paper_sup.net
    s = paper_sup.graph.states[paper_sup.closed_loop]
    n, i21, i22 = net.n_places, net.places.index("21"), net.places.index("22")
    assert int(np.count_nonzero((s[:, n + i21] == 1) & (s[:, i22] == 2))) == 80


def test_embedded_paper_scenario_same_figures(paper_sup: UasSupervisor) -> None:
    from uascollab.scenario import load_embedded

    sup = synthesize_uas_supervisor(load_embedded("paper").petri_net())
    assert sup.as_dict() == paper_sup.as_dict()


# ------------------------------------------------------------------ no supervisor
def test_no_supervisor_when_humans_alone_break_rule5() -> None:
    net = walk_in_net()
    sup = synthesize_uas_supervisor(net)
    assert sup.exists is False and not sup.verified
    path = sup.uncontrollable_path
    assert path is not None and len(path) == 4  # shortest: both humans walk a -> b -> x
    assert sorted(path) == [("ha", Kind.HUMAN)] * 2 + [("hb", Kind.HUMAN)] * 2
    m = net.initial_marking
    for t, k in path:
        m = net.fire(m, t, k)
    assert sup.violation_places == net.rule5_violations(m) == ["x"]
    _, bad = naive_synthesis(net)
    assert graph_bad_set(sup) == bad
    assert "NONE EXISTS" in sup.message


def test_violating_initial_marking() -> None:
    net = PetriNet(["x"], [], [], [], {"x": 2}, {"x": 1})
    sup = synthesize_uas_supervisor(net)
    assert sup.exists is False and sup.uncontrollable_path == []
    assert sup.violation_places == ["x"] and sup.n_safe == 0


def test_net_without_uas() -> None:
    net = build_dining_philosophers(3)
    sup = synthesize_uas_supervisor(net)
    assert sup.exists is True and sup.n_disabled == 0 and sup.n_safe == sup.n_markings


# ------------------------------------------------------------------ other nets
@pytest.mark.parametrize("seed", range(40))
def test_random_nets_against_plain_python(seed: int) -> None:
    net = random_bounded_net(np.random.default_rng(seed))
    sup = synthesize_uas_supervisor(net)
    _, bad = naive_synthesis(net)
    assert graph_bad_set(sup) == bad
    start = tuple(int(x) for x in net.initial_marking.stacked())
    assert sup.exists is (start not in bad)
    if sup.exists:
        reached = closed_loop_bfs(net, sup)
        assert not any(violates_rule5(s, net.n_places) for s in reached)
        assert len(reached) == sup.n_closed_loop and sup.verified
    else:
        m = net.initial_marking
        for t, k in sup.uncontrollable_path or []:
            assert k is Kind.HUMAN
            m = net.fire(m, t, k)
        assert not net.rule5_ok(m)


def test_crossing_rings_small_against_plain_python() -> None:
    net = crossing_rings(6, 3, 5, 2)
    sup = synthesize_uas_supervisor(net)
    _, bad = naive_synthesis(net)
    assert graph_bad_set(sup) == bad
    reached = closed_loop_bfs(net, sup)
    assert sup.exists and not any(violates_rule5(s, net.n_places) for s in reached)
    assert len(reached) == sup.n_closed_loop


def test_crossing_rings_1e5_markings() -> None:
    """~1e5 markings: a UAS at the crossing x is bad (humans can always bring two)."""
    net = crossing_rings(12, 4, 12, 2)
    sup = synthesize_uas_supervisor(net)
    assert sup.n_markings == 106470 and sup.complete
    ux = net.n_places + net.places.index("x")
    assert np.array_equal(sup.bad, sup.graph.states[:, ux] > 0)
    assert sup.exists and sup.verified
    assert not np.any(sup.graph.states[sup.closed_loop, ux])


def test_hashed_and_dict_fallbacks_match_int_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    net = crossing_rings(6, 3, 5, 2)
    dense = synthesize_uas_supervisor(net)
    monkeypatch.setattr(markgraph, "_KEY_LIMIT", 1)
    hashed = synthesize_uas_supervisor(net)
    # every hashed key equal: states collide, so the exact dict of row bytes is used
    monkeypatch.setattr(markgraph, "_hash_multipliers", lambda size: np.zeros(size, np.int64))
    loose = synthesize_uas_supervisor(net)
    assert dense._index.dense and not dense._index.hashed
    assert hashed._index.hashed and not hashed._index.dense
    assert not loose._index.sorted_keys
    for other in (hashed, loose):
        assert np.array_equal(dense.bad, other.bad)
        assert np.array_equal(dense.closed_loop, other.closed_loop)
        assert dense.n_disabled == other.n_disabled
        assert dense.as_dict() == other.as_dict()


# ------------------------------------------------------------------ truncation, errors
def test_truncated_graph_is_conservative() -> None:
    net = build_paper_net()
    sup = synthesize_uas_supervisor(net, limit=300)
    assert not sup.complete and sup.exists in (None, False)
    assert sup.as_dict()["complete"] is False
    full = synthesize_uas_supervisor(net)
    # every marking the truncated synthesis calls safe is safe
    safe_trunc = {tuple(int(x) for x in r) for r in sup.graph.states[~sup.bad]}
    assert safe_trunc.isdisjoint(graph_bad_set(full))
    crossing = synthesize_uas_supervisor(crossing_rings(6, 3, 5, 2), limit=200)
    assert crossing.exists is None and "UNKNOWN" in crossing.message


def test_query_errors(paper_sup: UasSupervisor) -> None:
    net = paper_sup.net
    init = net.initial_marking
    with pytest.raises(PetriNetError, match="unknown transition"):
        paper_sup.allows(init, "nope")
    with pytest.raises(PetriNetError, match="no UAS arcs"):
        paper_sup.allows(init, "h4_14")
    assert paper_sup.allows(init, "u22_28") is False  # not enabled
    assert paper_sup.allows(init, "h14_22", kind="human") is False
    far = net.marking({"22": 3}, {"33": 1})  # not reachable, nor is its successor
    with pytest.raises(PetriNetError, match="outside the reachable markings"):
        paper_sup.allows(far, "u33_22")
    assert paper_sup.row_of(far) == -1 and paper_sup.row_of(init) == 0
    with pytest.raises(PetriNetError, match="unsupervised"):
        synthesize_uas_supervisor(net, graph=explore(net, supervised=True))
    with pytest.raises(PetriNetError, match="another net"):
        synthesize_uas_supervisor(build_paper_net(), graph=paper_sup.graph)


# ------------------------------------------------------------------ command line
def test_cli_text_and_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], paper_sup: UasSupervisor
) -> None:
    path = tmp_path / "paper.pnml"
    write_pnml(build_paper_net(), path)
    assert main(["petri", "check", str(path)]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "UAS-only supervisor (humans uncontrollable): EXISTS" in out
    assert f"safe markings: {paper_sup.n_safe} of {paper_sup.n_markings}" in out
    assert f"pairs: {paper_sup.n_disabled} over the safe markings" in out
    assert f"{paper_sup.n_closed_loop} reachable marking(s); Rule 5: SAFE" in out
    assert "u21_22 is disabled" in out
    assert main(["petri", "check", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["unsupervised"]["safe"] is False and doc["supervised"]["safe"] is True
    assert doc["uas_supervisor"] == json.loads(json.dumps(paper_sup.as_dict()))


def test_cli_no_supervisor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "walk.pnml"
    write_pnml(walk_in_net(), path)
    assert main(["petri", "check", str(path)]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "UAS-only supervisor (humans uncontrollable): NONE EXISTS" in out
    assert "4 human firing(s) from the initial marking break Rule 5 at place(s) x" in out
    assert main(["petri", "check", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)["uas_supervisor"]
    assert doc["exists"] is False and len(doc["uncontrollable_path"]) == 4


def test_cli_safe_net_keeps_exit_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "phil.pnml"
    write_pnml(build_dining_philosophers(3), path)
    assert main(["petri", "check", str(path)]) == 0
    assert "UAS-only supervisor (humans uncontrollable): EXISTS" in capsys.readouterr().out


def test_random_nets_cover_both_verdicts() -> None:
    verdicts = {
        synthesize_uas_supervisor(random_bounded_net(np.random.default_rng(s))).exists
        for s in range(40)
    }
    assert verdicts == {True, False}


def test_cli_limit_reached(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.pnml"
    write_pnml(build_paper_net(), path)
    assert main(["petri", "check", str(path), "--limit", "300"]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "UAS-only supervisor (humans uncontrollable): UNKNOWN (limit reached)" in out
    assert "closed loop" not in out
