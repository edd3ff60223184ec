"""``uascollab bench tracking``: output keys and internal consistency (no timing asserts)."""

from __future__ import annotations

import argparse
import json

import pytest

from uascollab.bench import tracking
from uascollab.control.tracking import TrackingResult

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
    from uascollab.bench.tracking import _summary

    assert _summary(_flight(0.5, 0.3), 0.0)["status"] == "ok"
    assert _summary(_flight(0.5, 7.77), 0.0)["status"] == "off_track"
    assert _summary(_flight(-0.2, 0.3), 0.0)["status"] == "ground_contact"
    # RotorPy's circle is centred on z = 0 in its own frame: no floor there
    assert _summary(_flight(-0.2, 0.3), 0.0, floor=False)["status"] == "ok"


def _flight(z_min: float, err: float, off_from: int = 1, n: int = 2) -> TrackingResult:
    """A flight of ``n`` samples 1 s apart, at z = 1 then ``z_min``, ``err`` m off its
    reference (in x) from sample ``off_from`` on."""
    import numpy as np

    from uascollab.control.tracking import TrackingResult

    r = np.zeros((n, 3))
    r[:, 2] = 1.0
    r[1:, 2] = z_min
    r_d = r.copy()
    r_d[off_from:, 0] -= err
    x = np.zeros((n, 14))
    x[:, :3] = r
    return TrackingResult(
        t=np.arange(n, dtype=float), r=r, r_d=r_d, x=x, u=np.zeros((n, 4)),
        thrust=np.zeros(n), moments=np.zeros((n, 3)), status="ok", rms_error_m=err,
        max_error_m=err, message="tracked", integrator="rk4")


def test_bench_cell_gives_when_the_flight_went_off_track() -> None:
    """'(off_track at T s)' printed the flight's end, not when it left its path."""
    from uascollab.bench.tracking import _cell, _summary

    row = _summary(_flight(0.5, 1.5, off_from=3, n=8), 0.0)  # off from t = 3 s, ends at 7
    assert row["status"] == "off_track" and row["t_end"] == 7.0
    assert row["t_status"] == 3.0
    assert _cell(row).endswith("(off_track at 3.00 s)")
    low = _summary(_flight(-0.1, 0.2, n=5), 0.0)  # below the floor from the second sample
    assert _cell(low).endswith("(ground_contact at 1.00 s)")


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    tracking.add_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize("rate", ["0.01", "1.9", "1e7"])
def test_control_rates_a_scenario_refuses_are_refused(rate: str) -> None:
    """0.01 Hz printed an RTF of 146,798 and "max err 0" (no flight); 1e7 Hz ran out of
    memory with exit 3."""
    from uascollab.errors import ControlError

    with pytest.raises(ControlError, match=r"--control-rate-hz .*at least 10 ticks"):
        tracking.main(_args("--control-rate-hz", rate, "--no-table"))


def test_a_failed_timed_flight_makes_the_bench_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The speed figure of a flight that did not fly is no figure; the bench said so
    nowhere and exited 0."""
    def fake_speed(*args: object, **kwargs: object) -> dict[str, object]:
        return {"sim_seconds": 75.0, "ours_wall_s": 0.01, "ours_rtf": 7500.0,
                "paper_wall_s": 0.01, "paper_rtf": 7500.0, "robust_cost_ratio": 1.0,
                "rotorpy_wall_s": 1.0, "rotorpy_rtf": 75.0, "ratio": 100.0, "ratios": [100.0],
                "load_average": [0.1, 0.1], "control_rate_hz": 100.0, "track_wall_s": 0.01,
                "adaptive_wall_s": 1.0, "adaptive_rtf": 75.0, "rk4_vs_adaptive_max_m": 0.0,
                "ours_max_error_m": 0.0, "rotorpy_max_error_m": 17.5, "repeats": 1,
                "rotorpy_repeats": 1,
                "flight_status": {"robust": "ok", "paper": "ok", "track": "ok",
                                  "track_adaptive": "ok", "rotorpy": "off_track"}}

    monkeypatch.setattr(tracking, "run_speed", fake_speed)
    assert tracking.main(_args("--no-table")) == 1
    text = capsys.readouterr().out
    assert "NOT A VALID FIGURE" in text and "rotorpy: off_track" in text


def test_dt_and_segments_are_bounded_before_any_flight(
        capsys: pytest.CaptureFixture[str]) -> None:
    """--dt 1e9 was exit 3 (an internal MemoryError sampling 1.5e12 ticks); --segments 100
    silently flew the path's 15."""
    from uascollab.cli import main
    from uascollab.errors import ControlError

    with pytest.raises(ControlError, match=r"--dt 1e\+09: at most 3600 s .*clock\.dt"):
        tracking.main(_args("--dt", "5", "1e9", "--no-speed"))
    with pytest.raises(ControlError, match="--segments 100: the paper path has 15 segments"):
        tracking.main(_args("--segments", "100", "--no-speed"))
    with pytest.raises(ControlError, match="has 15 segments"):
        tracking.benchmark_trajectory(5.0, 16)
    assert tracking.benchmark_trajectory(5.0, 15).n_segments == 15
    assert main(["bench", "tracking", "--dt", "1e9", "--no-speed"]) == 2
    err = capsys.readouterr().err
    assert "--dt" in err and "internal error" not in err


def test_a_flight_too_long_for_memory_is_a_resource_error() -> None:
    """Every flight loop samples its reference through one function, which checks the
    ticks' memory first (1e11 ticks were a MemoryError, or a long allocation)."""
    from uascollab.control.config import ControllerConfig
    from uascollab.control.flight import fly_builtin, make_law
    from uascollab.control.tracking import track
    from uascollab.errors import ResourceError
    from uascollab.trajectory import MinSnapTrajectory
    from uascollab.vehicle.config import VehicleConfig
    from uascollab.vehicle.params import VehicleParams

    traj = MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0]], dt=1e9, z0=1.0)
    phys = VehicleConfig().resolved_params()
    with pytest.raises(ResourceError, match="control ticks"):
        fly_builtin(traj, phys, make_law(ControllerConfig(), phys, 100.0), 100.0)
    with pytest.raises(ResourceError, match="control ticks"):
        track(traj, params=VehicleParams.crazyflie())
