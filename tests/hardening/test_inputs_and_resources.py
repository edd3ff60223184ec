"""Input files read with a size cap and never from devices; memory estimated before
allocating; messages that quote nothing of a file that failed to parse."""

from __future__ import annotations

from pathlib import Path

import pytest
from hardening_helpers import cli, tiny_doc, write_yaml

from uascollab.errors import DataError, InputFileError, ResourceError, ScenarioError
from uascollab.humans import load_eth_ucy
from uascollab.inputs import MAX_INPUT_ENV, read_text_file
from uascollab.planning import MDPPlanner, PlannerParams
from uascollab.resources import MAX_MEMORY_ENV, memory_limit_bytes, scenario_memory
from uascollab.scenario import load_scenario, scenario_from_document
from uascollab.workplace import Grid

SECRET = "hunter2-s3cr3t"


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_devices_never_read(device: str) -> None:
    with pytest.raises(InputFileError, match="not a regular file"):
        read_text_file(device)
    for argv in (["validate", device], ["intent-eval", device, "--out", "never"]):
        code, _, err = cli(argv)
        assert code == 2 and "not a regular file" in err, err
    assert not Path("never").exists()


def test_size_cap_and_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    p = write_yaml(tmp_path / "s.yaml", tiny_doc())
    size = p.stat().st_size
    monkeypatch.setenv(MAX_INPUT_ENV, str((size - 1) / 2**20))
    with pytest.raises(ScenarioError, match=r"s\.yaml: the scenario file is too large"):
        load_scenario(p)
    monkeypatch.setenv(MAX_INPUT_ENV, str(size / 2**20))  # exactly the cap: read
    assert load_scenario(p).name == "tiny"
    monkeypatch.setenv(MAX_INPUT_ENV, "-4")
    with pytest.raises(InputFileError, match=MAX_INPUT_ENV):
        read_text_file(p)


def test_proc_file_without_size_is_capped(monkeypatch: pytest.MonkeyPatch) -> None:
    """/proc files report size 0; the read itself is bounded."""
    monkeypatch.setenv(MAX_INPUT_ENV, str(10 / 2**20))  # 10 bytes
    with pytest.raises(InputFileError, match="too large"):
        read_text_file("/proc/self/status")


def test_nothing_quoted_from_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    shadow = tmp_path / "shadow"
    shadow.write_text(f"root:{SECRET}:19000:0:99999:7:::\nbin:*:19000::::::\n")
    with pytest.raises(DataError) as info:
        load_eth_ucy(shadow)
    assert SECRET not in str(info.value) and "shadow:1" in str(info.value)
    bad_tokens = tmp_path / "tokens.txt"
    bad_tokens.write_text(f"0 1 {SECRET} 0\n")
    with pytest.raises(DataError, match=r"tokens\.txt:1: field 3 \(x\) is not a number$"):
        load_eth_ucy(bad_tokens)
    for argv in (["validate", str(shadow)], ["intent-eval", str(shadow), "--out",
                                             str(tmp_path / "o")]):
        code, out, err = cli(argv)
        assert code == 2 and SECRET not in out + err


def test_binary_and_non_utf8_name_only_the_offset(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    p.write_bytes(b"name: ok\n" + SECRET.encode() + b"\xff\xfe")
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(invalid byte at offset 23\)") as e:
        load_scenario(p)
    assert SECRET not in str(e.value)
    p.write_bytes(b"name: \x00" + SECRET.encode())
    with pytest.raises(ScenarioError, match="binary, not text") as e:
        load_scenario(p)
    assert SECRET not in str(e.value)


def test_a_system_file_given_as_a_scenario_is_not_quoted(tmp_path: Path) -> None:
    p = tmp_path / "passwd.yaml"
    p.write_text(f"admin: {SECRET}\ndaemon: x\n")
    with pytest.raises(ScenarioError, match="not a scenario document") as e:
        load_scenario(p)
    assert SECRET not in str(e.value) and "admin" not in str(e.value)


def test_yaml_nested_20000_deep_and_billion_laughs(tmp_path: Path) -> None:
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: " + "[" * 20000 + "]" * 20000 + "\n")
    code, _, err = cli(["validate", str(deep)])
    assert code == 2 and "nested too deeply" in err
    deep_toml = tmp_path / "deep.toml"
    deep_toml.write_text("name = " + "[" * 20000 + "]" * 20000 + "\n")
    code, _, err = cli(["validate", str(deep_toml)])
    assert code == 2 and "nested too deeply" in err
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x","x"]']
    for prev, name in zip("abcdef", "bcdefg", strict=True):
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 10) + "]")
    laughs = tmp_path / "laughs.yaml"
    laughs.write_text("\n".join(lines) + "\n")
    code, _, err = cli(["validate", str(laughs)])
    assert code == 2 and "each alias counted" in err


def test_a_document_of_too_many_nodes_is_refused_before_its_tree_is_built(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A 19 MB list was composed whole (117 s, 4.2 GB) before the node count refused it;
    the count now comes from the event stream."""
    from uascollab.scenario import loader

    def never(self: object) -> None:
        raise AssertionError("the node tree was built")

    monkeypatch.setattr(loader.ScenarioLoader, "get_single_node", never)
    big = tmp_path / "big.yaml"
    big.write_text("name: big\nobstacles:\n  cells: ["
                   + ",".join(["[1,2]"] * 340_000) + "]\n")  # 1,020,000 nodes and more
    code, _, err = cli(["validate", str(big)])
    assert code == 2 and "more than 1,000,000 YAML nodes" in err


def test_memory_limit_default_and_override(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    monkeypatch.delenv(MAX_MEMORY_ENV, raising=False)
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert memory_limit_bytes() == int(0.5 * total)
    monkeypatch.setenv(MAX_MEMORY_ENV, "100")
    assert memory_limit_bytes() == 100 * 2**20
    monkeypatch.setenv(MAX_MEMORY_ENV, "lots")
    with pytest.raises(ResourceError, match=MAX_MEMORY_ENV):
        memory_limit_bytes()


def test_planner_refuses_before_allocating(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(MAX_MEMORY_ENV, "1")
    # 2 arrays x 20 layers x 100 x 100 cells x 8 bytes = 3.05 MiB, the estimate quoted
    with pytest.raises(ResourceError, match=r"n_tau=20, state box 100x100.*about 3 MiB"):
        MDPPlanner(Grid(100, 100), (0, 0), (99, 99), PlannerParams(n_tau=20, region="full"))
    monkeypatch.setenv(MAX_MEMORY_ENV, "4")
    MDPPlanner(Grid(100, 100), (0, 0), (99, 99), PlannerParams(n_tau=20, region="full"))


def test_memory_estimate_matches_the_allocated_arrays() -> None:
    """The planner part of the estimate is the size of the planner's real arrays."""
    doc = tiny_doc()
    doc["planner"]["full_state_set"] = True
    s = scenario_from_document(doc)
    p = MDPPlanner(s.build_grid(), s.cell("a"), s.cell("b"),
                   PlannerParams(n_tau=s.planner.n_tau, region="full"))
    real = p.values.nbytes + p.cost.nbytes
    assert scenario_memory(s)["planner"] == pytest.approx(1.5 * real)  # 3 arrays estimated


@pytest.mark.parametrize(
    ("block", "field", "value"),
    [("planner", "n_tau", 10_000_000), ("perception", "d", 100_000),
     ("perception", "N_p", 2_000_000_000), ("clock", "max_steps", 2**31 - 1)],
)
def test_huge_sizes_refused_by_validate_with_estimate(
    tmp_path: Path, block: str, field: str, value: int
) -> None:
    doc = tiny_doc()
    doc[block][field] = value
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2, err
    assert "s.yaml:" in err and "more than the memory limit" in err and MAX_MEMORY_ENV in err
    # the message names the field of the largest part of the estimate
    named = f"{block}.{field}"
    assert f": {named}: a run would need" in err


def test_a_huge_mns_degree_is_named_where_it_is_set(tmp_path: Path) -> None:
    from uascollab.scenario import load_embedded

    text = load_embedded("paper").model_dump(mode="json", exclude_none=True)
    text["humans"][2]["motion"]["mns_degree"] = 100_000
    p = write_yaml(tmp_path / "s.yaml", text)
    code, _, err = cli(["validate", str(p)])
    assert code == 2 and ": humans[2].motion.mns_degree: a run would need" in err, err


def test_vary_huge_values_refused_before_the_sweep(tmp_path: Path) -> None:
    p = write_yaml(tmp_path / "s.yaml", tiny_doc())
    cases = {
        "planner.n_tau=[100000000]": "more than the memory limit",
        "planner.c0=range(0,100000000000)": "range has 100,000,000,000 values",
        "planner.c0=linspace(0,1,1000000000)": "linspace has 1,000,000,000 values",
        "seed=1,2": "seed cannot be varied",
    }
    for spec, message in cases.items():
        out = tmp_path / "sweep"
        code, _, err = cli(["sweep", str(p), "--runs", "2", "--vary", spec, "--out", str(out),
                            "--no-progress", "--workers", "1"])
        assert code == 2 and message in err, (spec, err)
        assert not (out / "results").exists()


def test_wide_recording_refused_with_the_extent(tmp_path: Path) -> None:
    rec = tmp_path / "wide.txt"
    rec.write_text("0 1 0 0\n10 1 100000 0\n0 2 0 1\n10 2 1 1\n0 3 2 2\n10 3 3 3\n")
    code, _, err = cli(["intent-eval", str(rec), "--out", str(tmp_path / "o")])
    assert code == 2 and "spans 100000 x 3 m" in err and "10000 cells per axis" in err


def test_bench_and_intent_eval_options_bounded(tmp_path: Path) -> None:
    for argv in (["bench", "perception", "--humans", "0"],
                 ["intent-eval", "x.txt", "--seed", "-1"],
                 ["intent-eval", "x.txt", "--cell-size", "nan"],
                 ["bench", "tracking", "--dt", "inf"]):
        code, _, err = cli(argv)
        assert code == 2 and "expected" in err, (argv, err)


def test_huge_recording_ids_and_nan_offset(tmp_path: Path) -> None:
    rec = tmp_path / "r.txt"
    rec.write_text("0 1 0 0\n1e300 1 1 1\n")
    with pytest.raises(DataError, match=r"r\.txt:2: field 1 \(frame\) is larger"):
        load_eth_ucy(rec)
    doc = tiny_doc()
    rec.write_text("0 7 0 0\n10 7 1 0\n")
    doc["humans"][0]["motion"] = {"model": "recorded", "file": str(rec), "pedestrian": 7,
                                  "offset": [float("nan"), 0.0]}
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2 and "humans[0].motion.offset" in err and "finite" in err
    from uascollab.errors import HumanMotionError
    from uascollab.humans import RecordedWalker

    with pytest.raises(HumanMotionError, match=r"offset\[0\] is NaN"):
        RecordedWalker.placed_at(load_eth_ucy(rec), 7, Grid(6, 6), (0, 0), 1.0,
                                 (float("nan"), 0.0))


def test_sweep_run_count_bounded(tmp_path: Path) -> None:
    p = write_yaml(tmp_path / "s.yaml", tiny_doc())
    code, _, err = cli(["sweep", str(p), "--runs", str(10**12), "--out", str(tmp_path / "w"),
                        "--no-progress"])
    assert code == 2 and "more than 1,000,000 runs" in err


def test_perception_refuses_a_huge_mns_before_allocating(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from uascollab.perception import PerceptionParams

    monkeypatch.setenv(MAX_MEMORY_ENV, "100")
    with pytest.raises(ResourceError, match=r"degree d=100000 .* more than the memory limit"):
        PerceptionParams(d=100_000)
    PerceptionParams(d=50)  # 101^2 x 64 B: well under the limit


def test_map_files_go_through_the_input_reader(tmp_path: Path) -> None:
    from uascollab.workplace.map_files import MapError, read_movingai, read_ros_map

    for reader in (read_ros_map, read_movingai):
        with pytest.raises(MapError, match="not a regular file"):
            reader("/dev/zero")
    bad = tmp_path / "m.map"
    bad.write_text(f"type octile\nheight 1\nwidth 1\nmap\n{SECRET}é\n")
    with pytest.raises(MapError, match="not an ASCII map file") as e:
        read_movingai(bad)
    assert SECRET not in str(e.value)


def test_closed_loop_memory_does_not_grow_by_a_heat_map_per_step() -> None:
    """The estimate's history is one float32 heat layer per step; the loop used to keep
    every step's decision, and with it the full (n_tau, n_x, n_y) float64 heat map (an
    audit's n_tau = 100000 run was killed by the kernel at 24 GB). Traced memory after 12
    steps exceeds that after 2 by far less than one heat map."""
    import tracemalloc

    from uascollab.scenario import apply_overrides, load_embedded
    from uascollab.sim.loop import ClosedLoop

    s = apply_overrides(load_embedded("paper"), {"planner.n_tau": 400, "clock.max_steps": 40})
    heat_bytes = 400 * s.grid.n_x * s.grid.n_y * 8
    loop = ClosedLoop(s, seed=0)
    tracemalloc.start()
    try:
        used = []
        for k in range(12):
            assert not loop.observe()
            loop.step()
            if k in (1, 11):
                used.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    assert used[1] - used[0] < 0.5 * heat_bytes, (used, heat_bytes)
    assert sum(scenario_memory(s).values()) > heat_bytes  # the estimate counts one
