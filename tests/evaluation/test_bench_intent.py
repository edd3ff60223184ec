"""``uascollab bench intent``: its synthetic scene, output consistency and bad options
(no timing asserts)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from uascollab.bench import intent
from uascollab.cli import main
from uascollab.humans import load_eth_ucy


def test_the_synthetic_scene_is_a_readable_recording(tmp_path: Path) -> None:
    path = intent.synthetic_recording(tmp_path / "s.txt", n_pedestrians=40, seed=3)
    rec = load_eth_ucy(path)
    assert len(rec) == 40
    for track in rec.values():
        assert np.all(track.frames % 10 == 0)
        step = np.linalg.norm(np.diff(track.xy, axis=0), axis=1) / np.diff(track.t)
        assert np.all((step > 0.99) & (step < 1.61))  # 1.0-1.6 m/s, rounded to mm
        assert np.all((track.xy > -2) & (track.xy < 26))
    again = intent.synthetic_recording(tmp_path / "t.txt", n_pedestrians=40, seed=3)
    assert again.read_text() == path.read_text()


def test_json_output_is_consistent(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = intent.synthetic_recording(tmp_path / "s.txt", n_pedestrians=60)
    parser = argparse.ArgumentParser()
    intent.add_arguments(parser)
    args = parser.parse_args(["--file", str(path), "--repeat", "1", "--loop-walkers", "3",
                              "--json"])  # fmt: skip
    assert intent.main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pedestrians"] == 60 and out["walkers_timed"] == 3
    assert 0 < out["walkers_scored"] <= 60
    assert out["models"][-2:] == ["logit", "logit-time"]  # held out from a new scene
    assert out["loop_estimate_s"] == pytest.approx(out["loop_per_walker_s"]
                                                   * out["walkers_scored"])  # fmt: skip
    assert out["under_target"] == (out["command_s"] < out["target_s"] == 5.0)
    assert min(out["evaluate_s"], out["command_s"], out["batched_per_walker_s"]) > 0


@pytest.mark.parametrize("bad", [["--repeat", "0"], ["--loop-walkers", "0"],
                                 ["--file", "/nonexistent/scene.txt"]])
def test_bad_options_exit_2(bad: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "intent", *bad]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error:")


def test_fps_reads_a_recording_numbered_at_another_rate(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The synthetic scene renumbered at step 2 of 5 frames/s is the same 0.4-s sampling:
    with ``--fps 5`` the benchmark scores the same walkers as on the original."""
    path = intent.synthetic_recording(tmp_path / "s.txt", n_pedestrians=40)
    step2 = tmp_path / "step2.txt"
    step2.write_text("".join(f"{int(f) // 5}\t{q}\t{x}\t{y}\n" for f, q, x, y in
                             (line.split() for line in path.read_text().splitlines())))
    parser = argparse.ArgumentParser()
    intent.add_arguments(parser)
    runs = {}
    for name, extra in (("original", [str(path)]), ("step2", [str(step2), "--fps", "5"])):
        args = parser.parse_args(["--file", *extra, "--repeat", "1", "--loop-walkers", "2",
                                  "--json"])
        assert intent.main(args) == 0
        runs[name] = json.loads(capsys.readouterr().out)
    for key in ("pedestrians", "walkers_scored"):
        assert runs["step2"][key] == runs["original"][key]


@pytest.mark.parametrize("bad", ["0", "nan", "-5", "1e7", "x"])
def test_a_bad_fps_exits_2(bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "intent", "--fps", bad]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "argument --fps" in err
