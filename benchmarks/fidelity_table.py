"""Measure each fidelity departure's effect on safety (the table of docs/simulation.md).

For every switch of :data:`uascollab.config.FIDELITY_PRESETS` the paper scenario runs
on ``--seeds`` seeds with the ``corrected`` preset and with that one switch at its
``paper`` value; then with the whole ``paper`` preset. Per configuration: runs that
reached the goal, runs in which the UAS shared a cell with a human, the mean and worst
minimum UAS-human separation (discrete cells, metres), MNS intrusions.

Run ``python benchmarks/fidelity_table.py [--seeds 30] [--scenario paper] [--planner mdp]``;
prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uascollab.config import FIDELITY_PRESETS, SWITCHES
from uascollab.scenario import apply_overrides, load_any
from uascollab.sim import simulate

BLOCK = {"heat_aligned": "perception", "prior_weight": "perception",
         "intention_window": "perception", "mns_shield": "safety"}


def measure(scenario, planner: str, seeds: list[int]) -> dict[str, float]:
    sep, shared, reached, intr = [], 0, 0, []
    for seed in seeds:
        m = simulate(scenario, planner=planner, seed=seed, track=False).metrics
        s = m["min_separation_cells"]
        s = float("inf") if s is None else float(s)
        sep.append(s * scenario.grid.cell_size)
        shared += int(s == 0.0)
        reached += int(bool(m["reached_goal"]))
        intr.append(int(m["mns_intrusions"]))
    a = np.asarray(sep)
    return {"reached": reached, "shared": shared, "mean": float(a.mean()),
            "worst": float(a.min()), "intrusions": float(np.mean(intr))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--planner", default="mdp")
    args = ap.parse_args()
    base = apply_overrides(load_any(args.scenario), {"fidelity": "corrected"})
    seeds = list(range(args.seeds))
    rows = [("corrected (all departures)", base)]
    for key in SWITCHES:
        value = FIDELITY_PRESETS["paper"][key]
        rows.append((f"corrected, `{key}` = {value!r} (printed)",
                     apply_overrides(base, {f"{BLOCK[key]}.{key}": value})))
    rows.append(("paper (no departure)", apply_overrides(base, {"fidelity": "paper"})))
    t0 = time.perf_counter()
    print(f"{args.scenario}, planner {args.planner}, seeds 0..{args.seeds - 1}, discrete "
          "loop (no tracking)\n")
    print("| configuration | reached goal | runs sharing a cell with a human | "
          "mean min separation (m) | worst min separation (m) | mean MNS intrusions |")
    print("|---|---|---|---|---|---|")
    for label, s in rows:
        r = measure(s, args.planner, seeds)
        print(f"| {label} | {r['reached']}/{len(seeds)} | {r['shared']}/{len(seeds)} | "
              f"{r['mean']:.2f} | {r['worst']:.2f} | {r['intrusions']:.2f} |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
