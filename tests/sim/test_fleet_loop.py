"""The fleet closed loop (issue 17, points 1, 4, 5): scenario, monitor, campaign.

Every figure the loop reports is recomputed here from the returned trace (cells of every
UAS and human at each step) or from the world's own record of the humans' legs.
"""

from __future__ import annotations

import copy
import json
from itertools import combinations

import numpy as np
import pytest

from uascollab.cli import main
from uascollab.errors import ScenarioError, UascollabError
from uascollab.planning.fleet import FleetParams
from uascollab.scenario import load_embedded, scenario_from_document, scenario_to_document
from uascollab.scenario.embedded import embedded_text
from uascollab.scenario.loader import parse_text
from uascollab.sim import simulate
from uascollab.sim.fleet_campaign import fleet_campaign
from uascollab.sim.fleet_loop import FleetLoop, simulate_fleet_scenario


@pytest.fixture(scope="module")
def fleet_doc() -> dict:
    doc, _ = parse_text(embedded_text("paper-fleet"), "<paper-fleet>")
    return doc


@pytest.fixture(scope="module")
def paper_fleet():
    return load_embedded("paper-fleet")


@pytest.fixture(scope="module")
def fleet_run(paper_fleet):
    loop = FleetLoop(paper_fleet, seed=0)
    while not loop.observe():
        loop.step()
    return loop, loop.result(track=False)


# --- point 1: the scenario ------------------------------------------------------------

def test_list_form_loads_and_round_trips(paper_fleet):
    assert paper_fleet.is_fleet
    assert [v.name for v in paper_fleet.vehicles] == ["uas-a", "uas-b", "uas-c"]
    assert paper_fleet.uas.start == "21" and paper_fleet.uas.goal == "22"  # the first
    doc = scenario_to_document(paper_fleet)
    assert isinstance(doc["uas"], list) and "fleet" not in doc
    assert scenario_from_document(doc) == paper_fleet


def test_single_uas_form_unchanged():
    s = load_embedded("paper")
    assert not s.is_fleet
    assert "fleet" not in scenario_to_document(s)
    (v,) = s.vehicles
    assert (v.name, v.start, v.goal) == ("uas", "21", "22")


def _problems(doc: dict) -> str:
    with pytest.raises(ScenarioError) as exc:
        scenario_from_document(doc, "<test>")
    return str(exc.value)


def test_a_fleet_needs_a_positive_gamma(fleet_doc):
    """gamma 0 validated, then every run failed naming the warm-up's internal UAS 'w'
    (and a sweep wrote a folder of failures)."""
    doc = copy.deepcopy(fleet_doc)
    doc["planner"] = {**doc.get("planner", {}), "gamma": 0.0}
    msg = _problems(doc)
    assert "planner.gamma" in msg and "gamma > 0" in msg and "(got 0.0)" in msg
    single = scenario_to_document(load_embedded("paper"))
    single["planner"] = {**single.get("planner", {}), "gamma": 0.0}
    assert scenario_from_document(single).planner.gamma == 0.0  # one UAS: greedy, allowed


def test_duplicate_names(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    doc["uas"][1]["name"] = "uas-a"
    msg = _problems(doc)
    assert "uas[1].name" in msg and "duplicate UAS name" in msg and "uas-a" in msg


def test_goal_not_in_r_u(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    doc["uas"][2]["goal"] = 22  # R_U(12) = {19}
    msg = _problems(doc)
    assert "uas[2].goal" in msg and "R_U(12)" in msg


def test_marking_must_match_the_starts(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    doc["petri"]["marking"]["uas"] = {21: 1, 23: 1}
    msg = _problems(doc)
    assert "M_U(12) = 0 but 1 UAS start there" in msg


def test_unknown_workstation_and_empty_list(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    doc["uas"][0]["start"] = 99
    assert "uas[0].start" in _problems(doc) and "unknown workstation" in _problems(doc)
    doc = copy.deepcopy(fleet_doc)
    doc["uas"] = []
    assert "empty list" in _problems(doc)


def test_unreachable_goal(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    # wall in WS 19 (cell [4, 22]) with obstacle cells all around it
    ring = [[4 + dx, 22 + dy] for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    doc["obstacles"] = {**doc["obstacles"], "cells": ring}
    msg = _problems(doc)
    assert "uas[2].goal" in msg and "unreachable" in msg


# --- point 4: the closed loop and its monitor -----------------------------------------

def test_one_uas_fleet_flies_as_the_single_loop():
    s = load_embedded("paper")
    fleet = simulate_fleet_scenario(s, track=False)
    single = simulate(s, track=False)
    np.testing.assert_array_equal(fleet.uas_cells["uas"], single.uas_cells)
    assert fleet.status == single.status == "reached_goal"


def test_every_uas_lands_at_its_goal(fleet_run, paper_fleet):
    _, r = fleet_run
    assert r.status == "reached_goal"
    assert {u["status"] for u in r.per_uas.values()} == {"reached_goal"}
    for v in paper_fleet.vehicles:
        c = r.uas_cells[v.name]
        air = np.flatnonzero((c >= 0).all(axis=1))
        assert tuple(c[air[0]]) == paper_fleet.cell(v.start)
        assert tuple(c[air[-1]]) == paper_fleet.cell(v.goal)
        assert air[0] == v.departure_step  # starts are clear of one another
        # airborne without gaps, from take-off to the landing step
        assert np.array_equal(air, np.arange(air[0], air[-1] + 1))
        assert r.per_uas[v.name]["arrival_step"] == air[-1]
        moves = np.abs(np.diff(c[air], axis=0)).max(axis=1)
        assert moves.max() <= 1
        length = np.hypot(*np.diff(c[air], axis=0).T).sum()
        assert r.per_uas[v.name]["path_length_m"] == pytest.approx(length)
    arrivals = [r.per_uas[n]["arrival_step"] for n in r.uas_cells]
    assert r.metrics["makespan_steps"] == max(arrivals)
    total = sum(r.per_uas[n]["path_length_m"] for n in r.uas_cells)
    assert r.metrics["sum_path_length_m"] == pytest.approx(total)


def test_separations_recomputed_from_the_trace(fleet_run):
    _, r = fleet_run
    names = list(r.uas_cells)
    cheb = np.inf
    uu_coll = hu_coll = 0
    hu = np.inf
    for k in range(len(r.human_cells)):
        here = {n: r.uas_cells[n][k] for n in names if r.uas_cells[n][k][0] >= 0}
        for a, b in combinations(sorted(here), 2):
            d = np.abs(here[a] - here[b]).max()
            cheb = min(cheb, d)
            uu_coll += int(d == 0)
        for c in here.values():
            d = np.hypot(*(r.human_cells[k] - c).T)
            hu = min(hu, d.min())
            hu_coll += int((d == 0).sum())
    assert r.metrics["min_uas_uas_chebyshev_cells"] == cheb
    assert cheb > 1  # the fleet planner's separation of one cell
    assert r.metrics["uas_uas_collisions"] == uu_coll == 0
    assert r.metrics["human_uas_collisions"] == hu_coll == 0
    assert r.metrics["min_human_uas_separation_m"] <= hu  # segments also checked


def test_no_take_off_beside_a_human_at_the_pad(paper_fleet):
    # uas-c's departure moved to step 30: h2 (seed 5) has walked to WS 12, uas-c's pad,
    # and works there. The take-off checked only the other UAS, so uas-c entered the air
    # in her cell: a collision the loop made itself by taking off.
    from uascollab.scenario import apply_overrides, workstation_cells

    s = apply_overrides(paper_fleet, {"uas.2.departure_step": 30, "clock.max_steps": 60})
    res = simulate_fleet_scenario(s, seed=5, track=False)
    pad = np.array(workstation_cells(s)["12"])
    # Independent, from the trace: the humans near the pad at step 30 (the old take-off).
    near = np.abs(res.human_cells[30] - pad).max(axis=1) <= 1
    assert near.any()
    c = res.uas_cells["uas-c"]
    air = np.flatnonzero((c >= 0).all(axis=1))
    for k in air[:1]:  # the take-off step, if any: nobody within one cell of the pad
        assert (np.abs(res.human_cells[k] - pad).max(axis=1) > 1).all()
    for k in air:
        assert not (res.human_cells[k] == c[k]).all(axis=1).any()
    assert res.per_uas["uas-c"]["human_shared_cells"] == 0
    assert res.per_uas["uas-c"]["status"] != "collision"


def test_rule5_binds_at_the_shared_goal(fleet_run):
    """uas-a lands at WS 22 first; while h4's token is at 22 (from its departure to 22
    until its departure from 22, the world's record of legs) uas-b may not land there."""
    loop, r = fleet_run
    h4 = next(a for a in loop.world.agents if a.name == "h4")
    to22 = [k for k, o, d, _ in h4.legs if d == "22"]
    from22 = [k for k, o, d, _ in h4.legs if o == "22"]
    assert to22, "h4 went to WS 22 in this seed"
    lo, hi = to22[0], (from22[0] if from22 else np.inf)
    a, b = r.per_uas["uas-a"]["arrival_step"], r.per_uas["uas-b"]["arrival_step"]
    assert a < lo  # uas-a was there before h4 set off
    assert not lo <= b < hi  # 3 co-workers would break Eq. 10
    assert r.per_uas["uas-b"]["rule5_goal_blocked_steps"] > 0
    assert r.metrics["rule5_violations"] == 0


def test_independent_baseline_runs(paper_fleet):
    r = simulate_fleet_scenario(paper_fleet, seed=0, track=False,
                                fleet=FleetParams("independent"))
    assert r.metrics["coordination"] == "independent"
    assert r.status in ("reached_goal", "collision", "timeout")
    assert (r.status == "collision") == (r.metrics["uas_uas_collisions"] > 0
                                         or r.metrics["min_uas_uas_separation_m"] < 0.5)


def test_tracked_flight_separation(paper_fleet):
    r = simulate_fleet_scenario(paper_fleet, seed=0, track=True, record_ticks=True)
    assert r.status == "reached_goal" and r.metrics["separation_source"] == "ticks"
    assert set(r.tracks) == {"uas-a", "uas-b", "uas-c"}
    tr_a, tr_b = r.tracks["uas-a"], r.tracks["uas-b"]
    assert tr_b.t[0] == 0.0 and r.tracks["uas-c"].t[0] == pytest.approx(2 * 5.0)
    both = (tr_a.t >= tr_b.t[0]) & (tr_a.t <= min(tr_a.t[-1], tr_b.t[-1]))
    d = np.hypot(tr_a.r[both, 0] - np.interp(tr_a.t[both], tr_b.t, tr_b.r[:, 0]),
                 tr_a.r[both, 1] - np.interp(tr_a.t[both], tr_b.t, tr_b.r[:, 1]))
    assert r.metrics["min_uas_uas_separation_m"] <= d.min() + 1e-9
    assert r.metrics["min_uas_uas_separation_m"] > 1.0
    for n, row in r.per_uas.items():
        assert row["tracking_status"] == "ok"
        assert row["tracking_rms_m"] < 0.05, n


# --- point 5: a small campaign and the CLI --------------------------------------------

def test_small_campaign_is_safe(paper_fleet):
    out = fleet_campaign(paper_fleet, 6, seed=100)
    s = out["summary"]
    assert s["runs"] == 6 == len(out["runs"])
    assert s["reached_goal"] + s["deadlock"] + s["timeout"] == 6
    for key in ("human_uas_collisions", "uas_uas_collisions", "rule5_violations",
                "collision", "rule5_violation", "obstacle", "numerical_failure"):
        assert s[key] == 0, key
    assert len(out["unfinished"]) == 6 - s["reached_goal"]
    assert s["human_uas_collisions"] == sum(x["human_uas_collisions"] for x in out["runs"])


def test_small_tracked_campaign(paper_fleet):
    """Issue 17, point 7: a small campaign with tracking on (distances at every control
    tick); one of its runs re-flown with the ticks kept and its human-UAS distance
    recomputed here by interpolating the humans between steps."""
    out = fleet_campaign(paper_fleet, 3, seed=190, track=True)
    s = out["summary"]
    assert s["tracked"] and s["runs"] == 3 == s["reached_goal"]
    for key in ("collision", "rule5_violation", "obstacle", "numerical_failure",
                "human_uas_collisions", "uas_uas_collisions", "rule5_violations",
                "runs_human_uas_below_collision_distance",
                "runs_uas_uas_below_collision_distance"):
        assert s[key] == 0, key
    assert s["min_human_uas_separation_m"] == min(
        r["min_human_uas_separation_m"] for r in out["runs"])
    r = simulate_fleet_scenario(paper_fleet, seed=193, track=True, record_ticks=True)
    hum = r.human_cells.astype(float) * r.grid.cell_size + r.grid.cell_size  # metres
    step_t = np.arange(len(hum)) * paper_fleet.clock.dt
    ticks = np.inf
    for tr in r.tracks.values():
        hx = np.stack([np.stack([np.interp(tr.t, step_t, hum[:, j, ax]) for ax in (0, 1)],
                                axis=-1) for j in range(hum.shape[1])], axis=1)
        ticks = min(ticks, float(np.hypot(*(hx - tr.r[:, None, :2]).transpose(2, 0, 1))
                                 .min()))
    assert r.metrics["separation_source"] == "ticks"
    assert r.metrics["min_human_uas_separation_m"] <= ticks + 1e-9
    assert ticks >= 0.5 and r.status == "reached_goal"


def test_cli_run_fleet(tmp_path, capsys):
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["run", "paper-fleet", "--out", str(out), "--no-plots", "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["per_uas"]) == {"uas-a", "uas-b", "uas-c"}
    assert m["reached_goal"] == sum(v["status"] == "reached_goal"
                                    for v in m["per_uas"].values())
    assert "| uas-b |" in (out / "per_uas.md").read_text()
    # the printed per-UAS table keeps its names, statuses and column heads whole when
    # piped (at 80 columns every cell read "ua…", "re…")
    printed = capsys.readouterr().out
    assert "uas-b" in printed and "reached_goal" in printed and "tracking_status" in printed


def test_cli_rejects_planner_on_a_fleet(tmp_path, capsys):
    code = main(["run", "paper-fleet", "--planner", "astar", "--out", str(tmp_path / "x"),
                 "--quiet"])
    assert code == 2
    assert "fleet" in capsys.readouterr().err


def test_cli_bad_fleet_file(tmp_path, fleet_doc, capsys):
    import yaml

    doc = copy.deepcopy(fleet_doc)
    doc["uas"][1]["name"] = "uas-a"
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(doc))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "uas[1].name" in err and "uas-a" in err


def test_cli_fleet_campaign(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["fleet-campaign", "paper-fleet", "--runs", "2", "--seed", "40", "--quiet",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert [r["seed"] for r in data["runs"]] == [40, 41]
    s = data["summary"]
    assert s["reached_goal"] == sum(r["status"] == "reached_goal" for r in data["runs"])
    assert f"| reached_goal | {s['reached_goal']} |" in capsys.readouterr().out
    assert main(["fleet-campaign", "paper", "--runs", "1", "--quiet"]) == 2
    assert "not a fleet scenario" in capsys.readouterr().err
    # the same --out again: refused before any run unless --force (a user's file)
    before = out.read_text()
    assert main(["fleet-campaign", "paper-fleet", "--runs", "1", "--quiet",
                 "--out", str(out)]) == 2
    assert "the file exists; pass --force" in capsys.readouterr().err
    assert out.read_text() == before
    assert main(["fleet-campaign", "paper-fleet", "--runs", "1", "--quiet", "--force",
                 "--out", str(out)]) == 0
    assert len(json.loads(out.read_text())["runs"]) == 1


def test_fleet_outputs_with_plots(paper_fleet, tmp_path):
    from PIL import Image

    from uascollab.scenario import apply_overrides
    from uascollab.sim.fleet_result import write_fleet_outputs

    short = apply_overrides(paper_fleet, {"clock.max_steps": 4})
    r = simulate_fleet_scenario(short, seed=0, track=False)
    assert r.status == "timeout"  # honest: nobody landed in 4 steps
    assert all(u["status"] == "timeout" for u in r.per_uas.values())
    files = {p.name for p in write_fleet_outputs(r, tmp_path)}
    assert {"metrics.json", "fleet_steps.parquet", "per_uas.md", "fleet_paths.png",
            "animation.gif", "report.html"} <= files
    assert Image.open(tmp_path / "animation.gif").n_frames == r.metrics["steps"] + 1 == 5
    page = (tmp_path / "report.html").read_text()
    assert "<h2>Per UAS</h2>" in page and page.count('<th scope="row">uas-') == 3
    assert 'class="verdict bad"' in page  # the budget ran out: not a success
    import pyarrow.parquet as pq

    from uascollab.metadata import read_metadata

    table = pq.read_table(tmp_path / "fleet_steps.parquet")
    meta = read_metadata(table.schema)
    assert meta["units"]["x_cell"] == "cell (1-based)"
    assert meta["provenance"]["scenario"] == "paper-fleet"
    assert table.schema.field("k").type == "int64"
    t = table.to_pydict()
    rows_b = [i for i, n in enumerate(t["uas"]) if n == "uas-b"]
    xy = [(t["x_cell"][i], t["y_cell"][i]) for i in rows_b if t["airborne"][i]]
    cells = r.uas_cells["uas-b"]
    assert xy == [(int(c[0]) + 1, int(c[1]) + 1) for c in cells if c[0] >= 0]
    # every row carries the humans' cells of its step: separations can be recomputed
    for i, k in enumerate(t["k"]):
        assert t["human_x"][i] == (r.human_cells[k][:, 0] + 1).tolist()
        assert t["human_y"][i] == (r.human_cells[k][:, 1] + 1).tolist()


@pytest.mark.parametrize("name", ["paper-fleet-8", "warehouse-fleet"])
def test_eight_uas_fleets(name):
    s = load_embedded(name)
    assert len(s.vehicles) == 8
    r = simulate_fleet_scenario(s, seed=1, track=False)
    landed = [n for n, u in r.per_uas.items() if u["status"] == "reached_goal"]
    assert (r.status == "reached_goal") == (len(landed) == 8)
    cheb = np.inf
    for k in range(len(r.human_cells)):
        here = [r.uas_cells[n][k] for n in r.uas_cells if r.uas_cells[n][k][0] >= 0]
        for a, b in combinations(here, 2):
            cheb = min(cheb, np.abs(a - b).max())
        for c in here:
            assert not (r.human_cells[k] == c).all(axis=1).any()
    assert cheb == r.metrics["min_uas_uas_chebyshev_cells"] > 1


def test_report_verdict_of_fleet_statuses():
    from uascollab.report.html import verdict

    assert verdict({"status": "reached_goal", "steps": 30, "rule5_violations": 0})[1]
    assert not verdict({"status": "reached_goal", "steps": 30, "rule5_violations": 1})[1]
    line, ok = verdict({"status": "deadlock", "steps": 12})
    assert not ok and "deadlock" in line


def test_single_uas_drivers_refuse_a_fleet(paper_fleet, tmp_path, capsys):
    with pytest.raises(UascollabError, match="is a fleet"):
        simulate(paper_fleet, track=False)
    gym_env = pytest.importorskip("uascollab.sim.gym_env")
    with pytest.raises(UascollabError, match="is a fleet"):
        gym_env.UASCollabEnv(paper_fleet)
    code = main(["compare", "paper-fleet", "--seeds", "1", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == 2 and "is a fleet" in err
    # the commands a CLI user can run instead, not a Python function
    assert "uascollab fleet-campaign paper-fleet --runs N" in err and "fleet_loop" not in err
    assert not (tmp_path / "c").exists()


def test_priorities_from_the_scenario(fleet_doc):
    doc = copy.deepcopy(fleet_doc)
    doc["uas"][0]["priority"] = 1
    msg = _problems(doc)
    assert "uas[1].priority" in msg and "uas[2].priority" in msg
    for i, p in enumerate((3, 1, 2)):
        doc["uas"][i]["priority"] = p
    loop = FleetLoop(scenario_from_document(doc), seed=0)
    assert loop.fleet.priority == "fixed"
    loop.observe()
    step = loop.step()
    assert step is not None
    airborne = [n for n in ("uas-b", "uas-a") if n in step.order]  # uas-c departs at 2
    assert list(step.order) == airborne  # priority 1 (uas-b) before 3 (uas-a)


def test_fleet_step_goes_through_the_core(paper_fleet, monkeypatch):
    """Issue 11: the fleet's step is the core's (``sense_all`` then ``decide_all``):
    per step one perception and one supervision per airborne UAS, in that order, then
    one planning call; a single loop is the same step with N = 1."""
    from uascollab.sim.core import LoopCore

    calls: list[tuple[str, int]] = []
    for name in ("perceive", "supervise", "decide_all"):
        orig = getattr(LoopCore, name)

        def spy(self, *a, _orig=orig, _name=name, **kw):
            calls.append((_name, len(a)))
            return _orig(self, *a, **kw)
        monkeypatch.setattr(LoopCore, name, spy)
    loop = FleetLoop(paper_fleet, seed=0)
    for _ in range(4):
        loop.observe()
        airborne = len(loop.air)
        loop.step()
        names = [c[0] for c in calls]
        assert names == ["perceive"] + ["supervise"] * airborne + ["decide_all"]
        calls.clear()
    s = load_embedded("paper")
    core = LoopCore(s, "mdp")
    obs = core.observation(0, s.cell(s.uas.start), [s.cell(h.start) for h in s.humans])
    d = core.step(obs)
    assert [c[0] for c in calls] == ["perceive", "supervise", "decide_all"]
    assert d.k == 0 and d.plan is not None


def test_sweep_runs_a_fleet_scenario(tmp_path, capsys):
    """Issue 17 / sweep: one row per fleet run in the sweep's schema (the fleet's status,
    per-UAS figures in extra_metrics), equal to a direct run of the same seed;
    sweep-report reads it; a single-UAS planner is refused."""
    import pyarrow.dataset as ds

    from uascollab.sim.fleet_metrics import sweep_metrics

    out = tmp_path / "sw"
    assert main(["sweep", "paper-fleet", "--runs", "2", "--seed", "5", "--workers", "1",
                 "--out", str(out), "--no-progress", "-q"]) == 0
    rows = sorted(ds.dataset(out / "results").to_table().to_pylist(),
                  key=lambda r: r["seed"])
    assert [r["seed"] for r in rows] == [5, 6]
    s = load_embedded("paper-fleet")
    for row in rows:
        direct = simulate_fleet_scenario(s, seed=row["seed"], record_ticks=False)
        want = sweep_metrics(direct)
        extra = json.loads(row["extra_metrics"])
        assert row["status"] == direct.status == want["status"]
        assert row["reached_goal"] == all(u["status"] == "reached_goal"
                                          for u in direct.per_uas.values())
        assert row["min_separation_m"] == pytest.approx(
            direct.metrics["min_human_uas_separation_m"])
        assert row["path_length_m"] == pytest.approx(
            sum(u["path_length_m"] for u in direct.per_uas.values()))
        for n, u in direct.per_uas.items():
            assert extra[f"uas.{n}.status"] == u["status"]
        assert extra["n_uas"] == 3 and extra["uas_uas_collisions"] == 0
    capsys.readouterr()
    assert main(["sweep-report", str(out)]) == 0
    assert "mdp" in capsys.readouterr().out
    assert main(["sweep", "paper-fleet", "--runs", "1", "--planner", "astar", "--workers",
                 "1", "--out", str(tmp_path / "x"), "--no-progress", "-q"]) == 2
    assert "fleet planner" in capsys.readouterr().err


def test_validate_lists_every_uas_route(capsys):
    assert main(["validate", "paper-fleet"]) == 0
    out = capsys.readouterr().out
    assert "3 UAS: uas-a 21 -> 22, uas-b 23 -> 22, uas-c 12 -> 19" in out


def test_campaign_totals_include_the_fleet_blocked_steps_and_path_length(paper_fleet):
    """docs/fleet.md's campaign table had rows (UAS-steps blocked by the fleet, the mean
    path length) that summarise_runs did not produce (an audit)."""
    out = fleet_campaign(paper_fleet, 3)
    rows, s = out["runs"], out["summary"]
    assert s["fleet_blocked_steps"] == sum(int(r["fleet_stalls"]) for r in rows)
    assert s["sum_path_length_mean_m"] == pytest.approx(
        sum(r["sum_path_length_m"] for r in rows) / len(rows))


def test_an_unfinished_run_names_the_shield_holds_that_stalled_it() -> None:
    """warehouse-fleet seed 35 deadlocks by the stall rule: uas-5 hovered, held by the
    shield 46 times near a picker; the campaign's explanation left the holds out (an
    audit), although docs/fleet.md gives them as the cause of these deadlocks."""
    from uascollab.scenario import load_embedded
    from uascollab.sim.fleet_loop import simulate_fleet_scenario

    out = fleet_campaign(load_embedded("warehouse-fleet"), 1, seed=35)
    assert out["summary"]["deadlock"] == 1
    held = out["unfinished"][0]["uas"]
    run = simulate_fleet_scenario(load_embedded("warehouse-fleet"), seed=35)
    for name, why in held.items():
        assert why["shield_holds"] == run.per_uas[name]["shield_holds"]
    assert any(why["shield_holds"] > 0 for why in held.values())
