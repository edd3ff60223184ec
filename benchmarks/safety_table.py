"""Re-measure the MDP-vs-A* safety table of docs/simulation.md and the README.

Configurations on the paper scenario (discrete loop, no tracking): the MDP with the
``corrected`` preset (MNS shield on), the same with the shield off, the MDP with the
``paper`` preset (the printed equations), and A* ignoring the humans; with the paper's
destinations (``--seeds``) and with destinations drawn from ``R_H`` (``--random-seeds``).

Run ``python benchmarks/safety_table.py [--seeds 30] [--random-seeds 100]``; prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate


def row(scenario, planner: str, seeds: range) -> dict[str, float]:
    steps, sep, intr, shared = [], [], [], 0
    for seed in seeds:
        m = simulate(scenario, planner=planner, seed=seed, track=False).metrics
        steps.append(m["steps"])
        s = float(m["min_separation_cells"])
        sep.append(s)
        shared += int(s == 0.0)
        intr.append(m["mns_intrusions"])
    return {"steps": float(np.mean(steps)), "sep_mean": float(np.mean(sep)),
            "sep_worst": float(np.min(sep)), "intr_mean": float(np.mean(intr)),
            "intr_max": float(np.max(intr)), "shared": shared}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--random-seeds", type=int, default=100)
    args = ap.parse_args()
    paper = load_embedded("paper")
    bases = [("paper destinations", paper, args.seeds),
             ("random destinations", apply_overrides(paper, {"humans.*.destination": None}),
              args.random_seeds)]
    t0 = time.perf_counter()
    print("| scenario, seeds | planner (preset) | steps | min separation mean / worst (cells) "
          "| MNS intrusions mean / max | shared cells |")
    print("|---|---|---|---|---|---|")
    for label, base, n in bases:
        configs = [
            ("MDP (corrected: shield on)", "mdp", base),
            ("MDP (corrected, shield off)", "mdp",
             apply_overrides(base, {"safety.mns_shield": False})),
            ("MDP (paper: printed equations)", "mdp", apply_overrides(base, {"fidelity": "paper"})),
            ("A* ignoring humans (corrected)", "astar", base),
        ]
        for name, planner, s in configs:
            r = row(s, planner, range(n))
            print(f"| {label}, {n} | {name} | {r['steps']:.1f} | {r['sep_mean']:.2f} / "
                  f"{r['sep_worst']:.2f} | {r['intr_mean']:.2f} / {r['intr_max']:.0f} | "
                  f"{r['shared']} |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
