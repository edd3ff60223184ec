"""Train a small policy by CMA-ES in the Gymnasium environment, compare it with the MDP.

The policy (``uascollab.sim.agent.LinearPolicy``) scores each of the nine moves linearly
from four features (progress along the geodesic distance to the goal, predicted heat of
the target cell, nearness of the closest human, hold); CMA-ES (the ``cma`` package, the
``agent`` extra: ``pip install '.[agent,gym]'``) tunes the four weights on the mean
return over a few training seeds. The trained policy and the paper's MDP planner, the
latter driving the same environment, are then evaluated on the same held-out seeds
(disjoint from the training seeds) and printed side by side.

Run: ``python examples/train_agent.py [OUT_DIR] [--scenario paper] [--generations 8]
[--popsize 8] [--train-seeds 4] [--seeds 20] [--quick]``. The default budget runs in
about 20 seconds on one core (``--quick``: a few seconds); OUT_DIR (optional) receives
``comparison.csv``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from uascollab.sim.agent import FEATURES, evaluate, mdp_policy, summarize, train_cma
from uascollab.sim.gym_env import UASCollabEnv

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", nargs="?", type=Path, help="directory for comparison.csv")
parser.add_argument("--scenario", default="paper", help="embedded name or scenario file")
parser.add_argument("--generations", type=int, default=8, help="CMA-ES generations")
parser.add_argument("--popsize", type=int, default=8, help="CMA-ES population size")
parser.add_argument("--train-seeds", type=int, default=4,
                    help="training seeds 0..N-1")
parser.add_argument("--seeds", type=int, default=20,
                    help="held-out evaluation seeds 1000..1000+N-1")
parser.add_argument("--seed", type=int, default=0, help="seed of CMA-ES and its start")
parser.add_argument("--quick", action="store_true",
                    help="a smoke-test budget: 2 generations of 4, 2 training seeds, "
                         "3 held-out seeds (a few seconds)")
args = parser.parse_args()
if args.quick:
    args.generations, args.popsize, args.train_seeds, args.seeds = 2, 4, 2, 3

env = UASCollabEnv(args.scenario)
train_seeds = list(range(args.train_seeds))
eval_seeds = list(range(1000, 1000 + args.seeds))
assert not set(train_seeds) & set(eval_seeds)

result = train_cma(env, train_seeds, generations=args.generations, popsize=args.popsize,
                   seed=args.seed)
weights = ", ".join(f"{n}={w:+.2f}" for n, w in zip(FEATURES, result.policy.weights,
                                                     strict=True))
print(f"trained on seeds {train_seeds[0]}..{train_seeds[-1]} of {args.scenario!r}: "
      f"{result.evaluations} weight vectors in {result.seconds:.1f} s; training return "
      f"{result.initial_score:.1f} (initial) -> {result.best_score:.1f}")
print(f"weights: {weights}")

rows = {
    "initial (untrained)": summarize(evaluate(env, result.initial, eval_seeds)),
    "CMA-ES linear": summarize(evaluate(env, result.policy, eval_seeds)),
    "MDP planner": summarize(evaluate(env, mdp_policy(), eval_seeds)),
}
print(f"\nheld-out seeds {eval_seeds[0]}..{eval_seeds[-1]} ({len(eval_seeds)} episodes):")
print(f"{'policy':<20} {'success':>8} {'return':>9} {'cost':>7} {'collisions':>10} "
      f"{'min sep m':>9}")
for name, r in rows.items():
    print(f"{name:<20} {r['success_rate']:>8.2f} {r['mean_return']:>9.1f} "
          f"{r['mean_cost']:>7.2f} {int(r['collisions']):>10d} {r['min_separation_m']:>9.2f}")

agent, mdp = rows["CMA-ES linear"], rows["MDP planner"]
better = agent["mean_return"] > mdp["mean_return"]
safer = agent["mean_cost"] < mdp["mean_cost"]
print(f"\nthe trained agent's mean return is {'higher' if better else 'lower'} than the "
      f"MDP's ({agent['mean_return']:.1f} vs {mdp['mean_return']:.1f}) and its mean safety "
      f"cost is {'lower' if safer else 'not lower'} ({agent['mean_cost']:.2f} vs "
      f"{mdp['mean_cost']:.2f})")

if args.out is not None:
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "comparison.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", *next(iter(rows.values()))])
        for name, r in rows.items():
            w.writerow([name, *r.values()])
