"""Inputs a fuzzing pass found mishandled: intent-eval / intent-loso, bench, paths, YAML."""

from __future__ import annotations

from pathlib import Path

import pytest

from uascollab.cli import main
from uascollab.errors import DataError
from uascollab.evaluation import cluster_endpoints, evaluate_intentions
from uascollab.evaluation.goals import MAX_REGIONS, MAX_SEED
from uascollab.humans import load_eth_ucy


def _walkers(path: Path) -> Path:
    """Walkers between the four corners of a 12 m square, straight, 0.5 m per 0.4 s."""
    corners = [(0.0, 0.0), (12.0, 0.0), (12.0, 12.0), (0.0, 12.0)]
    lines, pid = [], 0
    for a in range(4):
        for b in range(4):
            if a != b:
                for copy in range(2):
                    pid += 1
                    (x0, y0), (x1, y1) = corners[a], corners[b]
                    y0, y1 = y0 + 0.3 * copy, y1 + 0.2 * copy
                    n = int(((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5 / 0.5)
                    lines += [f"{10 * j}\t{pid}\t{x0 + (x1 - x0) * j / n:.3f}\t"
                              f"{y0 + (y1 - y0) * j / n:.3f}" for j in range(n + 1)]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("token", ["1_41", "３", "٣", "0x10", "1e", "."])
def test_numbers_are_ascii_decimal_only(tmp_path: Path, token: str) -> None:
    f = tmp_path / "odd.txt"
    f.write_text(f"0 1 0.0 0.0\n10 1 {token} 0.5\n")
    with pytest.raises(DataError, match=r"odd\.txt:2: field 3 \(x\) is not a number$"):
        load_eth_ucy(f)


def test_a_byte_order_mark_is_skipped(tmp_path: Path) -> None:
    f = tmp_path / "bom.txt"
    f.write_bytes("\ufeff0 1 1.5 2.0\n10 1 2.0 2.5\n".encode())
    rec = load_eth_ucy(f)
    assert rec[1].xy.tolist() == [[1.5, 2.0], [2.0, 2.5]]


def test_seed_and_k_bounds_are_clear_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = _walkers(tmp_path / "w.txt")
    out = tmp_path / "out"
    for args, said in (
        (["--seed", str(MAX_SEED + 1)], "--seed"),
        (["--k-max", "100000"], "--k-max"),
        (["--k", str(MAX_REGIONS + 1)], "--k"),
        (["--k-min", "9"], "--k-min, --k-max"),
    ):
        assert main(["intent-eval", str(rec), "--out", str(out), *args]) == 2, args
        assert said in capsys.readouterr().err
        assert not out.exists()
    assert main(["intent-loso", str(rec), str(_walkers(tmp_path / "v.txt")), "--seed",
                 str(2**40), "--out", str(out)]) == 2  # fmt: skip
    with pytest.raises(DataError, match="seed must be in"):
        cluster_endpoints([[0, 0], [1, 1], [2, 2]], [[3, 3], [4, 4], [5, 5]],
                          k_range=(2, 3), seed=-1)  # fmt: skip
    with pytest.raises(DataError, match=f"at most {MAX_REGIONS} goal regions"):
        cluster_endpoints([[0, 0]], [[1, 1]], k_range=(2, MAX_REGIONS + 1))


def test_a_cluster_error_names_the_recording(tmp_path: Path) -> None:
    f = tmp_path / "still.txt"
    f.write_text("".join(f"{10 * j} {p} 1.0 1.0\n" for p in (1, 2) for j in range(6)))
    with pytest.raises(DataError, match=r"still\.txt: cannot cluster 1 distinct"):
        evaluate_intentions(f, models=("heading",))


def test_fitting_on_the_scored_recording_warns_on_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = _walkers(tmp_path / "w.txt")
    code = main(["intent-eval", str(rec), "--fit-on", str(rec), "--models", "logit", "--k",
                 "3", "--out", str(tmp_path / "o")])  # fmt: skip
    assert code == 0
    assert "warning" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, said",
    [
        (["fleet", "--grids", "0"], "--grids"),
        (["fleet", "--grids", "-5"], "--grids"),
        (["fleet", "--steps", "0"], "--steps"),
        (["fleet", "--campaign", "-1"], "--campaign"),
        (["fleet", "--optimality", "-1"], "--optimality"),
        (["planner", "--sizes", "100000x100000x1000"], "memory limit"),
        (["perception", "--models", "nope,paper"], "unknown intention model(s) ['nope']"),
        (["sweep", "--runs", "1", "--repeats", "1", "--no-dask", "--planner", "nope"],
         "unknown planner"),
        (["sweep", "--runs", "1", "--repeats", "1", "--no-dask", "--set", "foo.bar=1"],
         "foo: unknown key"),
        # the plain-loop baseline ran 10,000,000 runs before the sweep's limit was checked
        (["sweep", "--runs", "10000000", "--no-dask"], "expected an integer <= 1000000"),
        (["perception", "--humans", "10000", "--steps", "100000"],
         "would need about"),  # 16 GB of positions: a MemoryError, exit 3
        (["tracking", "--control-rate-hz", "1e7", "--no-table"], "at least 10 ticks"),
        (["fleet", "--grids", "2000", "--uas", "64", "--steps", "1"], "would need about"),
        (["fleet", "--campaign", "2", "--optimality", "2"], "two studies: give one"),
    ],
)
def test_bench_options_are_checked_before_any_work(
    args: list[str], said: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", *args]) == 2
    captured = capsys.readouterr()
    assert said in captured.err
    assert "ms/update" not in captured.out  # no table printed before the error


def test_a_vehicle_file_that_is_not_one_is_not_quoted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash hunter2\n")
    mapping = tmp_path / "veh.yaml"
    mapping.write_text("secret_token: hunter2\n")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text('a: &a ["x","x","x","x","x","x","x","x","x"]\n'
                    + "".join(f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n"
                              for p, c in zip("abcdefgh", "bcdefghi", strict=True)))  # fmt: skip
    for f, said in ((secret, "expected a mapping of fields, got a str"),
                    (mapping, "in params file"),
                    (bomb, "each alias counted"),
                    (tmp_path, "is a folder")):  # fmt: skip
        assert main(["bench", "tracking", "--vehicle", str(f)]) == 2
        err = capsys.readouterr().err
        assert said in err, err
        assert "hunter2" not in err and "root:x" not in err and "pydantic.dev" not in err
        assert len(err) < 1000


def test_an_output_path_the_system_refuses_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    too_long = tmp_path / ("n" * 300)
    assert main(["run", "--out", str(too_long), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "File name too long" in err and "internal error" not in err
    assert len(err) < 300  # the name is shortened


@pytest.mark.parametrize("suffix, body", [(".yaml", "seed: 1{}\n"), (".toml", "seed = 1{}\n")])
def test_an_integer_of_5000_digits_is_a_clear_error(
    tmp_path: Path, suffix: str, body: str, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / f"huge{suffix}"
    f.write_text(body.format("0" * 5000))
    assert main(["validate", str(f)]) == 2
    assert "an integer has more than 4300 digits" in capsys.readouterr().err


def test_a_deeply_nested_vehicle_params_file_is_a_clear_error(tmp_path: Path) -> None:
    from uascollab.vehicle.config import VehicleConfig

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="nested too deeply"):
        VehicleConfig.model_validate({"params": str(deep)})


@pytest.mark.parametrize("text", ["name: &a [*a]\n", "name: x\nuas: &u {a: [*u]}\n"])
def test_a_recursive_alias_is_refused_not_expanded_forever(
    tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "loop.yaml"
    f.write_text(text)
    assert main(["validate", str(f)]) == 2
    assert "a recursive alias (a node that contains itself)" in capsys.readouterr().err


def test_shared_aliases_are_still_read(tmp_path: Path) -> None:
    from uascollab.scenario.loader import parse_text

    doc, _ = parse_text("a: &x [1, 2]\nb: *x\nc: [*x, *x]\n", "shared.yaml")
    assert doc == {"a": [1, 2], "b": [1, 2], "c": [[1, 2], [1, 2]]}


@pytest.mark.parametrize("doc, field", [
    ({"params": {"base": "crazyflie", "mass": True}}, "mass"),
    ({"params": {"base": "crazyflie", "inertia": [1e-5, True, 1e-5]}}, "inertia"),
    ({"params": "crazyflie", "aero": True,
      "wind": {"model": "constant", "velocity": [True, 0, 0]}}, "velocity"),
])
def test_vehicle_numbers_refuse_booleans(doc: dict[str, object], field: str) -> None:
    from pydantic import ValidationError

    from uascollab.vehicle.config import VehicleConfig

    with pytest.raises(ValidationError, match=field):
        VehicleConfig.model_validate(doc)
    # an int is a float (a Hummingbird's rotors lift 1 kg; a Crazyflie's do not)
    ok = {**doc, "params": {"base": "hummingbird", "mass": 1}}
    if "wind" not in doc:
        assert VehicleConfig.model_validate(ok).resolved_params().mass == 1.0


@pytest.mark.parametrize("written", ["0777", "0x1F", "0b11", "1_000", "007"])
def test_yaml_integers_are_plain_decimal(
    tmp_path: Path, written: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from uascollab.scenario import load_embedded
    from uascollab.scenario.loader import dump_yaml, parse_text

    doc, _ = parse_text(f"seed: {written}\n", "n.yaml")
    assert doc == {"seed": written}  # text, not 511 / 31 / 3 / 1000 / 7
    f = tmp_path / "s.yaml"
    text = dump_yaml(load_embedded("paper"))
    assert "\nseed: " in text
    f.write_text("\n".join(f"seed: {written}" if line.startswith("seed: ") else line
                           for line in text.splitlines()) + "\n")  # fmt: skip
    assert main(["validate", str(f)]) == 2
    assert "seed" in capsys.readouterr().err


@pytest.mark.parametrize("field, bound", [
    ("v_max", 10.0), ("v_floor", 10.0), ("gain", 10.0), ("margin_m", 100.0),
    ("horizon", 10_000),
])
def test_safety_layer_values_are_physically_bounded(field: str, bound: float) -> None:
    from pydantic import ValidationError

    from uascollab.config import SafetyConfig

    assert getattr(SafetyConfig(**{field: bound}), field) == bound  # the bound itself
    over = bound * 1e300 if isinstance(bound, float) else bound + 1
    with pytest.raises(ValidationError, match=field):
        SafetyConfig(**{field: over})


def test_fly_path_refuses_a_controller_that_never_ticks() -> None:
    from uascollab.control.flight import fly_path
    from uascollab.errors import ControlError

    wp = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    for rate in (1e-9, 0.2, 1.99):  # fewer than 10 ticks per 5-s step
        with pytest.raises(ControlError, match="at least 10"):
            fly_path(wp, dt=5.0, z0=1.0, control_rate_hz=rate)
    flown = fly_path(wp, dt=5.0, z0=1.0, control_rate_hz=2.0)  # ten ticks per step: flown
    assert flown.status in ("ok", "diverged", "singular") and len(flown.t) > 2


@pytest.mark.parametrize("command", [["run"], ["sweep", "paper", "--runs", "1"],
                                     ["fleet-campaign", "paper-fleet", "--runs", "1"]])
def test_run_seeds_are_int64(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*command, "--seed", str(2**63)]) == 2
    assert "expected an integer <= 9223372036854775807" in capsys.readouterr().err


def test_one_yaml_guard_for_scenarios_and_maps(tmp_path: Path) -> None:
    """The scenario and map readers refuse the same hostile YAML the same way."""
    import yaml

    from uascollab.errors import ScenarioError
    from uascollab.scenario.loader import parse_text
    from uascollab.workplace.map_files import load_map_yaml
    from uascollab.workplace.maps import MapError
    from uascollab.yamlsafe import MAX_NESTING, expanded_nodes

    deep = "a: " + "[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1) + "\n"
    for text, said in ((deep, "nested too deeply"), ("a: &x [*x]\n", "recursive alias")):
        with pytest.raises(ScenarioError, match=said):
            parse_text(text, "s.yaml")
        with pytest.raises(MapError, match=said):
            load_map_yaml(text, tmp_path / "m.yaml")
    assert load_map_yaml("resolution: 0.05\nnegate: 0\n", tmp_path / "m.yaml") == {
        "resolution": 0.05, "negate": 0}
    # 9 ** 4 leaves under four levels of 9-fold aliases, counted without building them
    bomb = "a: &a [1,1,1,1,1,1,1,1,1]\n" + "".join(
        f"{c}: &{c} [*{q},*{q},*{q},*{q},*{q},*{q},*{q},*{q},*{q}]\n"
        for q, c in zip("abc", "bcd", strict=True))
    root = yaml.compose(bomb, Loader=yaml.SafeLoader)
    assert root is not None

    def count(obj: object) -> int:  # the built document, node by node
        if isinstance(obj, dict):
            return 1 + sum(count(k) + count(v) for k, v in obj.items())
        if isinstance(obj, list):
            return 1 + sum(count(v) for v in obj)
        return 1

    built = count(yaml.safe_load(bomb))
    assert built == 1 + 4 + 10 + 91 + 820 + 7381  # keys, then a, b, c, d expanded
    assert expanded_nodes(root, 10**9) == built
    assert expanded_nodes(root, 100) == 101  # stops just past the limit


def test_an_id_used_again_much_later_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An audit's recording with pedestrian 1 seen again at frame 10**9: the resampling
    bridged the 4e7-s gap with 1e8 positions and the command ran until killed."""
    rec = _walkers(tmp_path / "w.txt")
    with rec.open("a") as fh:
        fh.writelines(f"{10**9 + 10 * s}\t1\t{0.1 * s}\t5\n" for s in range(5))
    out = tmp_path / "out"
    assert main(["intent-eval", str(rec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pedestrian 1 is not seen for 4e+07 s, between frames" in err
    assert "1000000000" in err and "id used again" in err and not out.exists()


def test_a_dt_far_below_the_frame_step_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--dt 1e-6`` resampled each 0.4-s step into 400,000 positions (killed at 90 s)."""
    rec = _walkers(tmp_path / "w.txt")
    out = tmp_path / "out"
    assert main(["intent-eval", str(rec), "--out", str(out), "--dt", "1e-6"]) == 2
    err = capsys.readouterr().err
    assert "--dt 1e-06 s resamples pedestrian" in err and "use a larger --dt" in err
    assert not out.exists()
    other = _walkers(tmp_path / "v.txt")
    with other.open("a") as fh:
        fh.write("0\t999\t6.0\t6.0\n10\t999\t6.5\t6.0\n")  # not the same bytes
    assert main(["intent-loso", str(rec), str(other), "--out", str(out), "--dt", "1e-6"]) == 2
    assert "use a larger --dt" in capsys.readouterr().err


def test_two_sightings_hours_apart_are_refused_below_every_size_cap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """100 walkers seen twice, 999,900 frames apart: 99,997 positions each, under the
    first size caps, ran for more than 15 minutes (an audit); the gap itself is refused."""
    rec = _walkers(tmp_path / "w.txt")
    with rec.open("a") as fh:
        fh.writelines(f"0\t{500 + i}\t{i * 0.1}\t1\n999900\t{500 + i}\t{i * 0.1}\t9\n"
                      for i in range(100))  # fmt: skip
    assert main(["intent-eval", str(rec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "pedestrian 500 is not seen for 39996 s, between frames 0 and 999900" in err
    assert main(["intent-eval", str(rec), "--out", str(tmp_path / "o"), "--dt", "1e-320"]) == 2


def test_the_scene_total_is_bounded_too(tmp_path: Path) -> None:
    from uascollab.evaluation import intentions
    from uascollab.humans import resample_track

    rec = load_eth_ucy(_walkers(tmp_path / "w.txt"))
    total = sum(resample_track(tr, 0.01)[0].size for tr in rec.values())
    intentions._check_resampled_size("w.txt", rec, 0.01)  # within both bounds
    saved = intentions.MAX_SCENE_STEPS
    intentions.MAX_SCENE_STEPS = total - 1
    try:
        want = rf"into {total} positions \(at most {total - 1}\)"
        with pytest.raises(DataError, match=want):
            intentions._check_resampled_size("w.txt", rec, 0.01)
    finally:
        intentions.MAX_SCENE_STEPS = saved


@pytest.mark.parametrize("name", ["claims.csv.txt", "claims.png.txt", "..txt"])
def test_a_recording_named_after_the_runs_own_files_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """``claims.csv.txt``'s folder ``claims.csv`` clashed with the summary file (exit 3,
    an OSError from the CSV writer); ``..txt`` would have been written into --out itself."""
    a = _walkers(tmp_path / "a.txt")
    b = tmp_path / name
    b.write_text(a.read_text() + "0\t999\t6.0\t6.0\n10\t999\t6.5\t6.0\n")
    out = tmp_path / "lo"
    assert main(["intent-loso", str(a), str(b), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "rename the recording" in err and name in err
    assert not out.exists()


def test_a_folder_stands_for_its_txt_files_in_any_case(tmp_path: Path) -> None:
    from uascollab.evaluation.loso import check_scenes

    folder = tmp_path / "scenes"
    folder.mkdir()
    a = _walkers(folder / "a.txt")
    b = folder / "B.TXT"
    b.write_text(a.read_text() + "0\t999\t6.0\t6.0\n10\t999\t6.5\t6.0\n")
    (folder / "notes.md").write_text("not a recording\n")
    assert [f.name for f in check_scenes([folder])] == ["B.TXT", "a.txt"]


def test_a_file_named_with_a_dollar_is_read_as_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``$HOME.txt`` was expanded to the home folder's name: "no such file"."""
    monkeypatch.setenv("HOME", str(tmp_path / "elsewhere"))
    f = tmp_path / "$HOME.txt"
    f.write_text("0 1 0.0 0.0\n10 1 0.5 0.5\n")
    assert sorted(load_eth_ucy(f)) == [1]
    (tmp_path / "plain.txt").write_text("0 2 0.0 0.0\n10 2 0.5 0.5\n")
    monkeypatch.setenv("SCENES", str(tmp_path))
    assert sorted(load_eth_ucy("$SCENES/plain.txt")) == [2]  # variables still expand


def test_a_training_recording_without_walkers_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    still = tmp_path / "still.txt"
    still.write_text("".join(f"{10 * j}\t{p}\t{p}.0\t{p}.0\n" for p in range(1, 9)
                             for j in range(8)))  # fmt: skip
    rec = _walkers(tmp_path / "w.txt")
    assert main(["intent-eval", str(rec), "--fit-on", str(still), "--out",
                 str(tmp_path / "o")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert f"--fit-on {still}" in err and "no pedestrian there moves" in err


def test_a_cell_size_that_merges_goal_regions_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """At --cell-size 1e6 every region centre fell on one cell and every model scored
    exactly the uniform guess, with exit 0 (an audit)."""
    rec = _walkers(tmp_path / "w.txt")
    out = tmp_path / "o"
    assert main(["intent-eval", str(rec), "--out", str(out), "--cell-size", "1e6"]) == 2
    err = capsys.readouterr().err
    assert "fall on the same cell (2, 2) at --cell-size 1e+06 m" in err and not out.exists()
    assert main(["intent-eval", str(rec), "--out", str(out), "--cell-size", "0.5"]) == 0


def test_a_symlink_loop_or_a_dangling_link_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A symlink loop was reported as "recording not found"."""
    good = _walkers(tmp_path / "good.txt")
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    (tmp_path / "dangling.txt").symlink_to(tmp_path / "nothere.txt")
    out = tmp_path / "o"
    assert main(["intent-loso", str(tmp_path / "loop1"), str(good), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "loop1: cannot read the recording (Too many levels of symbolic links)" in err
    assert main(["intent-eval", str(good), "--fit-on", str(tmp_path / "dangling.txt"),
                 "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert ("dangling.txt: training recording (--fit-on) not found (a symbolic link to a "
            "file that does not exist)") in err
    assert not out.exists()
