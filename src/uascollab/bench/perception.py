"""``uascollab bench perception``: online perception update and heat map vs loop baselines.

After the hot-path table of :mod:`uascollab.perception.benchmark`, a second table gives
the per-step cost of :meth:`HumanPerception.update` with every intention model of the
factory (same humans, legs and walks), its ratio to the default ``paper`` model
measured in the same run, and whether it stays under the 1 ms budget per update.
A last table times the incremental banks (:mod:`uascollab.perception.banks`, which
:class:`HumanPerception` uses) against the per-human loop they replace (checked equal
first).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from uascollab.errors import PerceptionError
from uascollab.perception.benchmark import _median_time, _scene
from uascollab.perception.benchmark import add_arguments as _base_arguments
from uascollab.perception.benchmark import main as _base_main
from uascollab.perception.factory import MODEL_NAMES
from uascollab.perception.online import HumanPerception, PerceptionParams
from uascollab.workplace import astar

#: Budget of one online update of all humans, seconds.
BUDGET_S = 1e-3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench perception``."""
    _base_arguments(parser)
    parser.add_argument(
        "--models",
        default=",".join(MODEL_NAMES),
        help="intention models timed in the per-model table (default: all)",
    )


def model_update_times(
    names: list[str], n_humans: int, steps: int, repeat: int
) -> dict[str, float]:
    """Median seconds of one :meth:`HumanPerception.update` per intention model.

    Every model sees the same 20-ish humans on a 50 x 50 grid, each with 3 candidates,
    walking ``steps - 1`` noisy steps of its A* path to candidate 0 before the timed
    update at the last step.
    """
    out: dict[str, float] = {}
    for name in names:
        rng = np.random.default_rng(0)
        grid, _, legs = _scene(n_humans, rng)
        perc = HumanPerception(grid, PerceptionParams(d=2, n_p=50, N_p=10), model=name)
        for h, (o, c) in enumerate(legs):
            perc.set_leg(h, 0, o, c)
        paths = [astar(grid, tuple(o), tuple(c[0])) for o, c in legs]
        walk = [p[np.minimum(np.arange(steps), len(p) - 1)] for p in paths]
        pos = np.clip(np.stack(walk, 1) + rng.normal(0, 0.5, (steps, n_humans, 2)), 0, 49)
        for k in range(steps - 1):
            perc.update(k, pos[k])
        out[name] = _median_time(lambda: perc.update(steps - 1, pos[steps - 1]), repeat)  # noqa: B023
    return out


def bank_times(name: str, n_humans: int, steps: int, repeat: int) -> tuple[float, float]:
    """Median seconds of one online step of model ``name`` for all humans.

    Baseline: a loop over humans calling ``goal_probabilities`` on each history (what
    :class:`HumanPerception` did before the banks). New: the model's bank
    (:mod:`uascollab.perception.banks`), ``update`` + ``all_probabilities`` of the
    same step, restored from a copy before every repetition (not timed). Checked equal
    first.
    """
    import copy
    import time

    from uascollab.perception.banks import bank_of
    from uascollab.perception.factory import make_intention_model

    rng = np.random.default_rng(0)
    grid, _, legs = _scene(n_humans, rng)
    paths = [astar(grid, tuple(o), tuple(c[0])) for o, c in legs]
    walk = [p[np.minimum(np.arange(steps), len(p) - 1)] for p in paths]
    pos = np.clip(np.stack(walk, 1) + rng.normal(0, 0.5, (steps, n_humans, 2)), 0, 49)
    model = make_intention_model(name, grid)
    bank = bank_of(model, n_humans, 3)
    if bank is None:
        raise PerceptionError(f"intention model {name!r} has no online bank")
    for h, (o, c) in enumerate(legs):
        bank.set_leg(h, c, o)
    for k in range(steps - 1):
        bank.update(pos[k])

    def loop() -> list[np.ndarray]:
        return [model.goal_probabilities(pos[:, h], o, c) for h, (o, c) in enumerate(legs)]

    def step(b: object) -> np.ndarray:
        b.update(pos[steps - 1])  # type: ignore[attr-defined]
        return b.all_probabilities()  # type: ignore[attr-defined]

    if not np.allclose(np.stack(loop()), step(copy.deepcopy(bank)), rtol=1e-9, atol=1e-12):
        raise PerceptionError(f"the {name} bank disagrees with {type(model).__name__}")
    times = []
    for _ in range(repeat):
        b = copy.deepcopy(bank)
        t0 = time.perf_counter()
        step(b)
        times.append(time.perf_counter() - t0)
    return _median_time(loop, repeat), float(np.median(times))


#: Models with an online bank, timed against their per-human loop.
BANKED: tuple[str, ...] = (
    "heading", "ray-voronoi", "ray-voronoi-near", "ray-exit", "logit", "logit-time", "cv-heading",
    "extrapolation",
)


def main(args: argparse.Namespace) -> int:
    """Run the three tables; returns 0."""
    from uascollab.perception.factory import INTENTION_MODELS

    names = [m.strip() for m in str(args.models).split(",") if m.strip()]
    unknown = [n for n in names if n not in INTENTION_MODELS]
    if unknown or not names:  # before the first table, not after it
        raise PerceptionError(
            f"--models: unknown intention model(s) {unknown} (choose from "
            f"{', '.join(INTENTION_MODELS.names())})" if unknown else "--models: empty list"
        )
    _base_main(args)
    times = model_update_times(names, args.humans, args.steps, args.repeat)
    ref = times.get("paper")
    if ref is None:
        ref = model_update_times(["paper"], args.humans, args.steps, args.repeat)["paper"]
    out = sys.stdout
    out.write(f"\nHumanPerception.update per intention model: {args.humans} humans x 3 "
              f"candidates, step {args.steps - 1}, median of {args.repeat}\n")  # fmt: skip
    out.write(f"{'model':16s} {'ms/update':>10s} {'x paper':>8s} {'< 1 ms':>7s}\n")
    for name in names:
        t = times[name]
        ok = "yes" if t < BUDGET_S else "no"
        out.write(f"{name:16s} {t * 1e3:10.3f} {t / ref:8.3g} {ok:>7s}\n")  # 3 digits: a
        # model 20 times faster than paper printed "0.0"
    banked = [n for n in BANKED if n in names]
    if not banked:  # a header with no rows said nothing
        out.write(f"\nonline banks: none of the models asked for has one ({', '.join(BANKED)} "
                  "do)\n")
        return 0
    out.write(f"\nonline banks vs the per-human loop (goal_probabilities on each history), "
              f"{args.humans} humans x 3 candidates, step {args.steps - 1}, median of "
              f"{args.repeat}\n")  # fmt: skip
    out.write(f"{'model':16s} {'loop ms':>10s} {'bank ms':>10s} {'speed-up':>9s} {'< 1 ms':>7s}\n")
    for name in banked:
        base, new = bank_times(name, args.humans, args.steps, args.repeat)
        ok = "yes" if new < BUDGET_S else "no"
        out.write(f"{name:16s} {base * 1e3:10.3f} {new * 1e3:10.3f} {base / new:9.1f} {ok:>7s}\n")
    return 0


__all__ = ["BANKED", "BUDGET_S", "add_arguments", "bank_times", "main", "model_update_times"]
