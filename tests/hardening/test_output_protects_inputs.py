"""--out never takes an input file: not the scenario, nor a file the scenario references.

Findings F1, F2, F3, F12, F13, F14 and F21 of the scenario-command fuzzing pass:
``fleet-campaign --out`` overwrote the scenario and was checked only after the campaign;
``run --force`` on a fleet, or on a scenario with a map, params or recording file,
deleted the folder holding it; an ``--out`` name too long for its temporary sibling
failed only after the simulation; huge ``--runs``/``--seeds`` crashed or ran forever.
"""

from __future__ import annotations

import errno
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hardening_helpers import cli, snapshot, tiny_doc, write_yaml

from uascollab.outdir import atomic_output_dir, check_output_dir
from uascollab.scenario import load_scenario
from uascollab.scenario.inputs import referenced_files, scenario_input_files

# --------------------------------------------------------------------------- fixtures


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty user folder, made the current folder (HOME elsewhere)."""
    home = tmp_path / "home"
    work = tmp_path / "work"
    home.mkdir()
    work.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    monkeypatch.chdir(work)
    return work


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _fleet_doc() -> dict[str, Any]:
    """The tiny scenario with two UAS (a -> b, d -> c)."""
    doc = tiny_doc()
    uas = dict(doc["uas"])
    doc["uas"] = [{**uas, "name": "u1"}, {**uas, "name": "u2", "start": "d", "goal": "c"}]
    doc["petri"]["transitions"].append("udc")
    doc["petri"]["uas_arcs"] += [["d", "udc"], ["udc", "c"]]
    doc["petri"]["marking"]["uas"] = {"a": 1, "d": 1}
    return doc


def _write_ros_map(folder: Path, image_folder: Path | None = None) -> tuple[Path, Path]:
    """A free 6x6 ROS map (1 m pixels): the YAML in ``folder``, the PGM in
    ``image_folder`` (default the same folder, named relatively)."""
    folder.mkdir(parents=True, exist_ok=True)
    img_dir = folder if image_folder is None else image_folder
    img_dir.mkdir(parents=True, exist_ok=True)
    image = img_dir / "hall.pgm"
    image.write_text("P2\n6 6\n255\n" + "\n".join(["255 " * 6] * 6) + "\n")
    named = "hall.pgm" if image_folder is None else str(image.resolve())
    yml = folder / "hall.yaml"
    yml.write_text(f"image: {named}\nresolution: 1.0\norigin: [0.0, 0.0, 0.0]\n"
                   "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return yml, image


def _write_recording(folder: Path) -> Path:
    """An ETH/UCY file with pedestrian 1 walking along y = 5 m."""
    folder.mkdir(parents=True, exist_ok=True)
    rec = folder / "ped.txt"
    rec.write_text("".join(f"{10 * k} 1 {1.0 + 0.5 * k:.2f} 5.0\n" for k in range(8)))
    return rec


def _with_map(doc: dict[str, Any], map_yaml: Path) -> dict[str, Any]:
    doc["grid"] = {"map": str(map_yaml.resolve())}
    return doc


def _with_params(doc: dict[str, Any], params: Path) -> dict[str, Any]:
    uas = doc["uas"]
    for v in uas if isinstance(uas, list) else [uas]:
        v["vehicle"] = {"params": str(params.resolve())}
    return doc


def _with_recording(doc: dict[str, Any], env_path: str) -> dict[str, Any]:
    doc["humans"][0]["motion"] = {"model": "recorded", "file": env_path, "pedestrian": 1}
    return doc


def _spy(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> list[Any]:
    """Replace ``module.name`` by a function that records its call and raises: the
    command must not get that far."""
    import importlib

    calls: list[Any] = []

    def forbidden(*args: Any, **kwargs: Any) -> Any:
        calls.append(args)
        raise AssertionError(f"{module}.{name} was called: the output was not checked first")

    monkeypatch.setattr(importlib.import_module(module), name, forbidden)
    return calls


def _recording_spy(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> list[Any]:
    """Wrap ``module.name`` so that its calls are recorded (and it still runs)."""
    import importlib

    mod = importlib.import_module(module)
    real: Callable[..., Any] = getattr(mod, name)
    calls: list[Any] = []

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(mod, name, wrapper)
    return calls


# ------------------------------------------------------- F1: fleet-campaign --out input


def _fleet_with_map(work: Path) -> tuple[Path, Path, Path]:
    map_yaml, image = _write_ros_map(work / "maps")
    scen = write_yaml(work / "fleet.yaml", _with_map(_fleet_doc(), map_yaml))
    return scen, map_yaml, image


@pytest.mark.parametrize("target", ["scenario", "symlink", "hardlink", "map", "image"])
def test_fleet_campaign_out_never_overwrites_an_input(workdir: Path, target: str) -> None:
    scen, map_yaml, image = _fleet_with_map(workdir)
    originals = {p: _sha(p) for p in (scen, map_yaml, image)}
    if target == "symlink":
        out = workdir / "link.yaml"
        out.symlink_to(scen)
    elif target == "hardlink":
        out = workdir / "hard.yaml"
        os.link(scen, out)
    else:
        out = {"scenario": scen, "map": map_yaml, "image": image}[target]
    code, _, err = cli(["fleet-campaign", "fleet.yaml", "--runs", "1", "--quiet",
                        "--out", os.path.relpath(out)])
    assert code == 2, err
    assert "it is the input file" in err
    assert "Traceback" not in err
    assert {p: _sha(p) for p in originals} == originals


# ----------------------------------------- F14: fleet-campaign --out checked up front


def _bad_file_targets() -> list[str]:
    targets = ["missing-folder/x.json", "fleet.yaml/x.json"]
    if Path("/dev/full").exists():
        targets.append("/dev/full")
    if Path("/proc/self").is_dir():
        targets.append("/proc/x.json")
    return targets


@pytest.mark.parametrize("out", _bad_file_targets())
def test_fleet_campaign_bad_out_refused_before_the_campaign(
    workdir: Path, monkeypatch: pytest.MonkeyPatch, out: str
) -> None:
    write_yaml(workdir / "fleet.yaml", _fleet_doc())
    calls = _recording_spy(monkeypatch, "uascollab.sim.fleet_campaign", "fleet_campaign")
    before = snapshot(workdir)
    code, _, err = cli(["fleet-campaign", "fleet.yaml", "--runs", "1", "--quiet",
                        "--out", out])
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: --out ")
    assert calls == []  # refused before any run
    assert snapshot(workdir) == before


def test_fleet_campaign_too_long_out_name_refused_up_front(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_yaml(workdir / "fleet.yaml", _fleet_doc())
    calls = _recording_spy(monkeypatch, "uascollab.sim.fleet_campaign", "fleet_campaign")
    name_max = os.pathconf(workdir, "PC_NAME_MAX")
    # A valid file name, but its temporary sibling '.NAME.tmp-XXXXXXXX' is not.
    code, _, err = cli(["fleet-campaign", "fleet.yaml", "--runs", "1", "--quiet",
                        "--out", "r" * (name_max - 5) + ".json"])
    assert code == 2, err
    assert "bytes long" in err
    assert calls == []


def test_fleet_campaign_failed_write_leaves_the_old_file(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_yaml(workdir / "fleet.yaml", _fleet_doc())
    old = workdir / "campaign.json"
    old.write_text('{"previous": true}\n')

    def disk_full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", disk_full)
    code, _, err = cli(["fleet-campaign", "fleet.yaml", "--runs", "1", "--quiet",
                        "--out", "campaign.json"])
    assert code == 2, err
    assert "campaign.json" in err
    assert old.read_text() == '{"previous": true}\n'
    assert sorted(p.name for p in workdir.iterdir()) == ["campaign.json", "fleet.yaml"]


# --------------------------------------------------------- F21: fleet-campaign --runs


@pytest.mark.parametrize("runs", ["1000001", "1" + "0" * 30])
def test_fleet_campaign_runs_capped_as_a_sweep(
    workdir: Path, monkeypatch: pytest.MonkeyPatch, runs: str
) -> None:
    write_yaml(workdir / "fleet.yaml", _fleet_doc())
    calls = _spy(monkeypatch, "uascollab.sim.fleet_campaign", "fleet_campaign")
    code, _, err = cli(["fleet-campaign", "fleet.yaml", "--runs", runs, "--quiet"])
    assert code == 2, err
    assert "--runs" in err and "1000000" in err
    assert calls == []


# ------------------------------------------------------ F2: fleet run --force, own folder


def test_fleet_run_force_keeps_the_folder_holding_the_scenario(workdir: Path) -> None:
    folder = workdir / "f2"
    folder.mkdir()
    write_yaml(folder / "fleet.yaml", _fleet_doc())
    (folder / "notes.txt").write_text("keep\n")
    before = {p.name: _sha(p) for p in folder.iterdir()}
    code, _, err = cli(["run", "f2/fleet.yaml", "--out", "f2", "--force", "--no-plots",
                        "--quiet"])
    assert code == 2, err
    assert "refused as an output folder: it holds the input file f2/fleet.yaml" in err
    assert {p.name: _sha(p) for p in folder.iterdir()} == before


# --------------------------------------- F3: folders holding files the scenario references


def _scenario_with_reference(work: Path, kind: str, fleet: bool,
                             monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """A scenario referencing one file of ``kind`` kept in its own folder; returns the
    scenario and that folder (the --out of the test)."""
    doc = _fleet_doc() if fleet else tiny_doc()
    folder = work / "refs"
    if kind == "map":
        map_yaml, _ = _write_ros_map(folder)
        doc = _with_map(doc, map_yaml)
    elif kind == "map-image":  # the image only, named by a map kept elsewhere
        map_yaml, _ = _write_ros_map(work / "maps", image_folder=folder)
        doc = _with_map(doc, map_yaml)
    elif kind == "params":
        folder.mkdir()
        (folder / "params.yaml").write_text("base: crazyflie\n")
        doc = _with_params(doc, folder / "params.yaml")
    else:  # a recording named through $UASCOLLAB_PEDESTRIANS
        _write_recording(folder)
        monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(folder))
        doc = _with_recording(doc, "$UASCOLLAB_PEDESTRIANS/ped.txt")
    (folder / "notes.txt").write_text("my notes\n")
    return write_yaml(work / "scen.yaml", doc), folder


@pytest.mark.parametrize("kind", ["map", "map-image", "params", "recording"])
@pytest.mark.parametrize("command", ["run", "run-fleet", "compare"])
def test_force_keeps_folders_holding_referenced_files(
    workdir: Path, monkeypatch: pytest.MonkeyPatch, kind: str, command: str
) -> None:
    scen, folder = _scenario_with_reference(workdir, kind, command == "run-fleet",
                                            monkeypatch)
    before = snapshot(folder)
    assert len(before) >= 2  # the referenced file(s) and notes.txt
    argv = {
        "run": ["run", scen.name, "--no-plots", "--quiet"],
        "run-fleet": ["run", scen.name, "--no-plots", "--quiet"],
        "compare": ["compare", scen.name, "--seeds", "1", "--planners", "astar"],
    }[command]
    code, _, err = cli([*argv, "--out", str(folder), "--force"])
    assert code == 2, err
    assert "refused as an output folder: it holds the input file" in err
    assert snapshot(folder) == before


def test_force_keeps_the_folder_holding_a_linked_scenario(workdir: Path) -> None:
    """The scenario named through a symbolic link in the output folder: the link is the
    user's file too."""
    real = write_yaml(workdir / "real.yaml", tiny_doc())
    folder = workdir / "links"
    folder.mkdir()
    (folder / "scen.yaml").symlink_to(real)
    code, _, err = cli(["run", "links/scen.yaml", "--out", "links", "--force", "--no-plots",
                        "--quiet"])
    assert code == 2, err
    assert (folder / "scen.yaml").is_symlink()
    assert _sha(real) == _sha(folder / "scen.yaml")


@pytest.mark.parametrize("kind", ["recording", "map", "params"])
def test_force_keeps_a_folder_holding_a_linked_referenced_file(
    workdir: Path, kind: str
) -> None:
    """A referenced file named through a symbolic link in the output folder: the
    scenario held the link's target, so ``run --out links --force`` replaced the link
    with the run's files (an audit; the recording's case came with relative recording
    paths, the map's was older)."""
    data = workdir / "data"
    if kind == "recording":
        real = _write_recording(data)
    elif kind == "map":
        real, _ = _write_ros_map(data)
    else:
        data.mkdir()
        real = data / "params.yaml"
        real.write_text("base: crazyflie\n")
    links = workdir / "links"
    links.mkdir()
    (links / real.name).symlink_to(real)
    if kind == "map":  # its relative image is read beside the link, as nav2 reads it
        (links / "hall.pgm").symlink_to(data / "hall.pgm")
    doc = tiny_doc()
    if kind == "recording":
        doc = _with_recording(doc, f"links/{real.name}")
    elif kind == "map":
        doc["grid"] = {"map": f"links/{real.name}"}
    else:
        doc["uas"]["vehicle"] = {"params": f"links/{real.name}"}
    scen = write_yaml(workdir / "scen.yaml", doc)
    before = snapshot(links)
    code, _, err = cli(["run", scen.name, "--out", "links", "--force", "--no-plots",
                        "--quiet"])
    assert code == 2, err
    assert "refused as an output folder: it holds the input file" in err
    assert snapshot(links) == before and (links / real.name).is_symlink()


def test_referenced_files_lists_map_image_params_and_recordings(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    map_yaml, image = _write_ros_map(workdir / "maps", image_folder=workdir / "images")
    params = workdir / "params.yaml"
    params.write_text("base: hummingbird\n")
    rec = _write_recording(workdir / "recordings")
    monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(workdir / "recordings"))
    doc = _with_recording(_with_params(_with_map(_fleet_doc(), map_yaml), params),
                          "$UASCOLLAB_PEDESTRIANS/ped.txt")
    scen = write_yaml(workdir / "scen.yaml", doc)
    s = load_scenario(scen)
    expected = [map_yaml.resolve(), image.resolve(), params.resolve(), rec]
    assert [p.resolve() for p in referenced_files(s)] == [p.resolve() for p in expected]
    inputs = scenario_input_files("scen.yaml", s)
    assert inputs[0] == Path("scen.yaml")
    assert [p.resolve() for p in inputs[1:]] == [p.resolve() for p in expected]


# ------------------------------------------------------------- F12: --out name too long


@pytest.mark.parametrize("command", ["run", "run-fleet", "compare"])
def test_too_long_out_name_refused_before_any_work(
    workdir: Path, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    write_yaml(workdir / "scen.yaml", _fleet_doc() if command == "run-fleet" else tiny_doc())
    calls = _spy(monkeypatch, "uascollab.sim", "simulate")
    calls += _spy(monkeypatch, "uascollab.sim.fleet_loop", "simulate_fleet_scenario")
    (workdir / "outs").mkdir()
    name_max = os.pathconf(workdir / "outs", "PC_NAME_MAX")
    # A valid folder name whose temporary sibling '.NAME.tmp-XXXXXXXX' is too long.
    out = workdir / "outs" / ("n" * (name_max - 5))
    argv = {
        "run": ["run", "scen.yaml", "--no-plots", "--quiet"],
        "run-fleet": ["run", "scen.yaml", "--no-plots", "--quiet"],
        "compare": ["compare", "scen.yaml", "--seeds", "1", "--planners", "astar"],
    }[command]
    code, _, err = cli([*argv, "--out", str(out)])
    assert code == 2, err
    assert "bytes long" in err and str(name_max - 14) in err
    assert calls == []
    assert list((workdir / "outs").iterdir()) == []


def test_longest_out_name_accepted(workdir: Path) -> None:
    """The limit is exact: NAME_MAX less the 14 characters of the temporary name fits,
    one more does not."""
    name_max = os.pathconf(workdir, "PC_NAME_MAX")
    longest = workdir / ("a" * (name_max - 14))
    with atomic_output_dir(longest) as tmp:
        (tmp / "x.txt").write_text("x")
    assert (longest / "x.txt").read_text() == "x"
    from uascollab.errors import OutputDirError

    with pytest.raises(OutputDirError, match="bytes long"):
        check_output_dir(workdir / ("a" * (name_max - 13)), False)


# --------------------------------------------------------- F13: compare seed bounds


@pytest.mark.parametrize("extra, named", [
    (["--seeds", "1" + "0" * 30], "--seeds"),
    (["--seeds", "1000001"], "--seeds"),
    (["--first-seed", "1" + "0" * 30, "--seeds", "1"], "--first-seed"),
    (["--first-seed", str(2**63 - 1), "--seeds", "2"], "--first-seed"),  # the last overflows
])
def test_compare_seed_bounds(workdir: Path, monkeypatch: pytest.MonkeyPatch,
                             extra: list[str], named: str) -> None:
    write_yaml(workdir / "scen.yaml", tiny_doc())
    calls = _spy(monkeypatch, "uascollab.sim", "simulate")
    code, _, err = cli(["compare", "scen.yaml", "--planners", "astar", *extra,
                        "--out", "cmp"])
    assert code == 2, err
    assert named in err
    assert "Traceback" not in err and "internal error" not in err
    assert calls == []
    assert not (workdir / "cmp").exists()


@pytest.mark.parametrize("kind", ["map", "params", "recording"])
def test_sweep_refuses_a_folder_holding_a_referenced_file(
    workdir: Path, monkeypatch: pytest.MonkeyPatch, kind: str
) -> None:
    scen, folder = _scenario_with_reference(workdir, kind, False, monkeypatch)
    before = snapshot(folder)
    code, _, err = cli(["sweep", scen.name, "--runs", "1", "--workers", "1", "--out",
                        str(folder)])  # fmt: skip
    assert code == 2, err
    assert "it holds the input file" in err
    assert snapshot(folder) == before  # no .sweep.lock either
