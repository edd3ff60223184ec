"""``uascollab bench tracking``: output keys and internal consistency (no timing asserts)."""

from __future__ import annotations

import argparse
import json

import pytest

from uascollab.bench import tracking

KEYS = {
    "sim_seconds",
    "ours_wall_s",
    "ours_rtf",
    "rotorpy_wall_s",
    "rotorpy_rtf",
    "ratio",
    "control_rate_hz",
}


def test_json_output_consistent(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("rotorpy")
    parser = argparse.ArgumentParser()
    tracking.add_arguments(parser)
    args = parser.parse_args(["--json", "--segments", "1", "--dt", "1.0", "--repeats", "1"])
    assert tracking.main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= set(out)
    assert out["sim_seconds"] == pytest.approx(1.0)
    assert out["control_rate_hz"] == 100.0
    assert out["ours_rtf"] == pytest.approx(out["sim_seconds"] / out["ours_wall_s"])
    assert out["rotorpy_rtf"] == pytest.approx(out["sim_seconds"] / out["rotorpy_wall_s"])
    assert out["ratio"] == pytest.approx(out["ours_rtf"] / out["rotorpy_rtf"])
    assert out["rk4_vs_adaptive_max_m"] < 1e-6  # 1-m step in 1 s: RK4 at 100 Hz vs DOP853


def test_benchmark_trajectory_is_the_astar_path() -> None:
    traj = tracking.benchmark_trajectory()
    assert traj.n_segments == 15 and traj.duration == 75.0
    # metres = 1-based cell index × 1 m: the paper's (6, 15) -> (21, 6)
    assert traj.waypoints[0].tolist() == [6.0, 15.0, 1.0]
    assert traj.waypoints[-1].tolist() == [21.0, 6.0, 1.0]


def test_bench_reports_a_flight_off_its_path_or_below_the_floor() -> None:
    """The bench said SE3 "ok" at 7.77 m of error on a 6 m path (an audit): its flights
    now get the closed loop's rule, with the floor only in the paper's frame."""
    from types import SimpleNamespace

    import numpy as np

    from uascollab.bench.tracking import _summary

    def flight(z_min: float, err: float) -> SimpleNamespace:
        r = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, z_min]])
        return SimpleNamespace(r=r, r_d=r, status="ok", max_error_m=err, rms_error_m=err,
                               t=np.array([0.0, 1.0]), message="")

    assert _summary(flight(0.5, 0.3), 0.0)["status"] == "ok"  # type: ignore[arg-type]
    assert _summary(flight(0.5, 7.77), 0.0)["status"] == "off_track"  # type: ignore[arg-type]
    assert _summary(flight(-0.2, 0.3), 0.0)["status"] == "ground_contact"  # type: ignore[arg-type]
    # RotorPy's circle is centred on z = 0 in its own frame: no floor there
    assert _summary(flight(-0.2, 0.3), 0.0, floor=False)["status"] == "ok"  # type: ignore[arg-type]
