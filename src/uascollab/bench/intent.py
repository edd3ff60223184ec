"""``uascollab bench intent``: ``intent-eval``'s speed against the per-prefix loop it replaced.

Issue 14 asked for a 400-pedestrian scene under 5 s. Three measurements, in one run, on
one recording (``--file``, an ETH/UCY file; default: a synthetic 400-pedestrian scene
written to a temporary folder, so that the benchmark runs without data):

1. **Scoring, per walker**: every default model of ``intent-eval`` and the three
   baselines on the same walkers (the first ``--loop-walkers`` scored). Baseline: one
   ``goal_probabilities`` call per observed prefix (what ``intent-eval`` did before issue
   14: each of the nine fractions a separate call); ours: one batched
   ``prefix_probabilities`` call per walker and model
   (:func:`uascollab.evaluation.intentions.prefix_probabilities`). Checked equal first.
2. **evaluate_intentions** on every walker, in this process after one warm-up call,
   against the loop's per-walker time times the number of walkers (an estimate: the loop
   on every walker of a 400-pedestrian scene takes half a minute or more).
3. **The whole command**, ``python -m uascollab intent-eval FILE`` in a fresh process
   (imports, cached numba kernels, the files and the figure), wall time, against the 5-s
   target.

Medians of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from uascollab.commands.argtypes import frame_rate
from uascollab.errors import DataError
from uascollab.humans.recordings import ETH_UCY_FPS
from uascollab.jsontext import dumps_json

#: Issue 14's target for the whole ``intent-eval`` command on a 400-pedestrian scene.
TARGET_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench intent``."""
    parser.add_argument("--file", type=Path, default=None,
                        help="an ETH/UCY recording (default: a synthetic 400-pedestrian "
                             "scene)")  # fmt: skip
    parser.add_argument("--repeat", type=int, default=5, help="repetitions (5)")
    parser.add_argument("--loop-walkers", type=int, default=20,
                        help="walkers the per-prefix loop is timed on (20)")  # fmt: skip
    parser.add_argument("--fps", type=frame_rate, default=ETH_UCY_FPS, metavar="F",
                        help=f"--file's frame rate, frames/s (default {ETH_UCY_FPS:g}, "
                             "as intent-eval --fps)")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print JSON")


def synthetic_recording(path: Path, n_pedestrians: int = 400, seed: int = 0) -> Path:
    """Write an ETH/UCY file of ``n_pedestrians`` walkers between four gates.

    A 24 x 16 m view with a gate in the middle of each side; each walker enters at one
    gate (±1.5 m along the side), walks at 1.0-1.6 m/s towards another with a heading
    that wanders (0.05 rad per 0.4 s, random walk) and leaves the view; entries spread
    over 20 minutes; frames every 10 at 25 fps (0.4 s), as the ETH/UCY files.
    """
    rng = np.random.default_rng(seed)
    gates = np.array([[0.0, 8.0], [24.0, 8.0], [12.0, 0.0], [12.0, 16.0]])
    along = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 0.0], [1.0, 0.0]])
    rows = []
    for pid in range(1, n_pedestrians + 1):
        a, b = rng.choice(4, size=2, replace=False)
        start = gates[a] + along[a] * rng.uniform(-1.5, 1.5)
        goal = gates[b] + along[b] * rng.uniform(-1.5, 1.5)
        speed = rng.uniform(1.0, 1.6) * 0.4
        heading = np.arctan2(*(goal - start)[::-1])
        frame = int(rng.integers(0, 3000)) * 10
        x = start.copy()
        for _ in range(400):
            rows.append(f"{frame} {pid} {x[0]:.3f} {x[1]:.3f}")
            if np.linalg.norm(goal - x) < speed:
                break
            target = np.arctan2(*(goal - x)[::-1])
            heading += 0.3 * np.angle(np.exp(1j * (target - heading))) + rng.normal(0, 0.05)
            x = x + speed * np.array([np.cos(heading), np.sin(heading)])
            frame += 10
    path.write_text("\n".join(rows) + "\n")
    return path


def _models(path: Path) -> tuple[str, ...]:
    """The models ``uascollab intent-eval FILE`` scores by default on ``path``: the
    fitted two only where their built-in weights are held out from it."""
    from uascollab.commands.intent_eval import _DEFAULT_MODELS
    from uascollab.evaluation import builtin_weights_apply

    fitted = ("logit", "logit-time") if builtin_weights_apply(path) else ()
    return tuple(_DEFAULT_MODELS.split(",")) + fitted


def scoring_times(
    path: Path, names: tuple[str, ...], n_loop: int, repeat: int, fps: float = ETH_UCY_FPS
) -> dict[str, float]:
    """Median seconds per walker of the per-prefix loop and of the batched scoring, on the
    first ``n_loop`` walkers scored, every default model and baseline (checked equal)."""
    from uascollab.evaluation.intentions import (
        DEFAULT_FRACTIONS,
        _make_models,
        _prefix_rows,
        _recording,
        prefix_probabilities,
    )
    from uascollab.perception.motion import (
        ConstantVelocityIntention,
        ExtrapolationIntention,
        UniformIntention,
    )

    rec = _recording(path, None, 0.5, 0.4, 5, 2, (3, 8), 0, fps)
    grid = rec.scene.mapping.grid
    models = {**_make_models(names, grid, None), "cv-heading": ConstantVelocityIntention(grid),
              "extrapolation": ExtrapolationIntention(grid), "uniform": UniformIntention(grid)}
    legs = rec.legs[: max(1, int(n_loop))]
    fractions = np.asarray(DEFAULT_FRACTIONS)

    def batched() -> list[np.ndarray]:
        return [prefix_probabilities(m, leg.track, leg.origin, leg.goals)[
                    _prefix_rows(len(leg.track), fractions) - 1]
                for leg in legs for m in models.values()]  # fmt: skip

    def loop() -> list[np.ndarray]:
        return [np.stack([np.asarray(m.goal_probabilities(leg.track[:n], leg.origin, leg.goals))
                          for n in _prefix_rows(len(leg.track), fractions)])
                for leg in legs for m in models.values()]  # fmt: skip

    for a, b in zip(batched(), loop(), strict=True):
        if not np.allclose(a, b, rtol=1e-9, atol=1e-12):
            raise DataError("the batched scoring disagrees with the per-prefix loop")
    t_loop = _median(loop, repeat) / len(legs)
    t_batched = _median(batched, repeat) / len(legs)
    return {"loop_per_walker_s": t_loop, "batched_per_walker_s": t_batched,
            "walkers_timed": float(len(legs)), "walkers_scored": float(len(rec.legs)),
            "pedestrians": float(rec.scene.n_tracks)}  # fmt: skip


def evaluation_time(path: Path, names: tuple[str, ...], repeat: int,
                    fps: float = ETH_UCY_FPS) -> float:
    """Median seconds of :func:`evaluate_intentions` on every walker (after a warm-up)."""
    from uascollab.evaluation import evaluate_intentions

    def run() -> object:
        return evaluate_intentions(path, models=names, fps=fps)

    run()
    return _median(run, repeat)


def command_time(path: Path, repeat: int, fps: float = ETH_UCY_FPS) -> float:
    """Median wall seconds of ``python -m uascollab intent-eval FILE`` in a new process."""
    times = []
    with tempfile.TemporaryDirectory(prefix="uascollab-bench-intent-") as folder:
        for i in range(repeat):
            out = Path(folder) / f"run{i}"
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "uascollab", "-q", "intent-eval",
                                  str(path), "--fps", repr(float(fps)), "--out", str(out)],
                                 capture_output=True, text=True, check=False)  # fmt: skip
            times.append(time.perf_counter() - t0)
            if res.returncode != 0:
                raise DataError(f"uascollab intent-eval {path} failed (exit "
                                f"{res.returncode}): {res.stderr.strip()[-500:]}")  # fmt: skip
    return float(np.median(times))


def _median(fn: object, repeat: int) -> float:
    times = []
    for _ in range(max(1, int(repeat))):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(args: argparse.Namespace) -> int:
    """Run the benchmark and print medians and ratios; returns 0."""
    if args.repeat < 1 or args.loop_walkers < 1:
        raise DataError(f"--repeat and --loop-walkers must be at least 1, got "
                        f"{args.repeat} and {args.loop_walkers}")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="uascollab-bench-intent-") as folder:
        if args.file is None:
            path = synthetic_recording(Path(folder) / "synthetic400.txt")
        else:
            path = args.file
            if not path.is_file():
                raise DataError(f"--file {path}: not a file")
        names = _models(path)
        s = scoring_times(path, names, args.loop_walkers, args.repeat, args.fps)
        t_eval = evaluation_time(path, names, args.repeat, args.fps)
        t_cmd = command_time(path, args.repeat, args.fps)
    n_w = int(s["walkers_scored"])
    t_loop_all = s["loop_per_walker_s"] * n_w
    out = sys.stdout
    if args.json:
        out.write(dumps_json({
            **s, "models": list(names), "evaluate_s": t_eval, "loop_estimate_s": t_loop_all,
            "command_s": t_cmd, "target_s": TARGET_S, "under_target": t_cmd < TARGET_S,
            "repeat": args.repeat, "file": None if args.file is None else str(args.file),
        }, indent=1) + "\n")  # fmt: skip
        return 0
    out.write(f"intent-eval benchmark: {path.name if args.file else 'synthetic, 400 pedestrians'}"
              f" ({int(s['pedestrians'])} pedestrians, {n_w} walkers scored; "
              f"{len(names)} models and 3 baselines, 9 fractions), median of "
              f"{args.repeat}\n")  # fmt: skip
    out.write(f"{'case':52s} {'baseline s':>11s} {'ours s':>9s} {'speed-up':>9s}\n")
    first = f"scoring per walker ({int(s['walkers_timed'])} walkers; loop vs batched)"
    out.write(f"{first:52s} "
              f"{s['loop_per_walker_s']:11.4f} {s['batched_per_walker_s']:9.4f} "
              f"{s['loop_per_walker_s'] / s['batched_per_walker_s']:9.1f}\n")  # fmt: skip
    out.write(f"{'evaluate_intentions, every walker (loop: estimate)':52s} "
              f"{t_loop_all:11.2f} {t_eval:9.2f} {t_loop_all / t_eval:9.1f}\n")
    verdict = "yes" if t_cmd < TARGET_S else "NO"
    out.write(f"{'whole command, new process (target 5 s)':52s} {TARGET_S:11.2f} "
              f"{t_cmd:9.2f} {TARGET_S / t_cmd:9.2f}   under 5 s: {verdict}\n")
    return 0
