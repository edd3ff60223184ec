"""A small learned UAS policy for the Gymnasium environment (the ``agent`` extra).

The policy is linear in a handful of action-conditioned features built from the
observation of :class:`~uascollab.sim.gym_env.UASCollabEnv` and the static map: for each
of the nine moves ``a`` into cell ``c = uas + Δ_a``,

==============  ==========================================================================
``progress``    geodesic distance to the goal (8-connected, no corner cutting, static
                obstacles only) at the UAS minus at ``c``, cells (about -1.4..1.4)
``heat``        predicted human occupancy at ``c`` for the next step (``obs["heat"]``)
``near_human``  ``1 / (1 + d)``, ``d`` the Euclidean distance in cells from ``c`` to the
                nearest human (``obs["humans"]``); 0 with no humans
``stay``        1 for the hold action ``O``, else 0
==============  ==========================================================================

The score of move ``a`` is ``w · φ(a)``; illegal moves (off the grid, into an obstacle,
cutting a corner) are masked and the policy takes the best legal move (ties: the lowest
index). The four weights are trained by CMA-ES (:mod:`cma`, Hansen's covariance matrix
adaptation evolution strategy, a standard direct policy-search method) on the mean
episode return over a few training seeds, optionally minus a multiple of the mean safety
cost (the sum of ``info["cost"]``).

:func:`evaluate` rolls out any policy, this one or the MDP planner driving the same
environment (:func:`mdp_policy`), on given seeds and returns per-episode rows for a
comparison table.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import SimulationError, missing_extra
from uascollab.sim.gym_env import UASCollabEnv
from uascollab.workplace import ACTION_DELTAS
from uascollab.workplace.grid import SQRT2, Grid

#: Names of the per-action features, in the order of the weight vector.
FEATURES: tuple[str, ...] = ("progress", "heat", "near_human", "stay")

#: ``policy(obs, env) -> action``: what :func:`evaluate` rolls out.
Policy = Callable[[dict[str, NDArray[Any]], UASCollabEnv], int]


def geodesic_distance(grid: Grid, goal: tuple[int, int]) -> NDArray[np.float64]:
    """Shortest 8-connected path length from every cell to ``goal`` (no corner cutting).

    Parameters
    ----------
    grid : Grid
        The workplace; its static obstacles are avoided.
    goal : tuple of int
        0-based goal cell.

    Returns
    -------
    ndarray, shape (n_x, n_y)
        Distance in cells (straight step 1, diagonal √2); ``inf`` where the goal cannot
        be reached or the cell is an obstacle.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n_x, n_y = grid.n_x, grid.n_y
    cells = np.stack(np.meshgrid(np.arange(n_x), np.arange(n_y), indexing="ij"),
                     axis=-1).reshape(-1, 2)
    rows, cols, wts = [], [], []
    for d in ACTION_DELTAS[:8]:
        ok = grid.move_allowed(cells, d) & grid.is_free(cells)
        src = cells[ok]
        dst = src + d
        rows.append(src[:, 0] * n_y + src[:, 1])
        cols.append(dst[:, 0] * n_y + dst[:, 1])
        wts.append(np.full(len(src), SQRT2 if d[0] and d[1] else 1.0))
    n = n_x * n_y
    graph = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(n, n)).tocsr()
    # The moves are symmetric, so the distance *to* the goal is the distance *from* it.
    dist = dijkstra(graph, directed=True, indices=goal[0] * n_y + goal[1])
    return np.asarray(dist, dtype=np.float64).reshape(n_x, n_y)


def action_features(obs: dict[str, NDArray[Any]], grid: Grid,
                    dist: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                        NDArray[np.bool_]]:
    """The features of the nine moves and which of them are legal.

    Parameters
    ----------
    obs : dict
        An observation of :class:`~uascollab.sim.gym_env.UASCollabEnv`.
    grid : Grid
        The workplace (for legality).
    dist : ndarray, shape (n_x, n_y)
        :func:`geodesic_distance` to the goal.

    Returns
    -------
    phi : ndarray, shape (9, len(FEATURES))
        Row ``a``: the features of :data:`FEATURES` for move ``a``.
    legal : ndarray of bool, shape (9,)
    """
    uas = np.asarray(obs["uas"], dtype=np.int64)
    legal = np.asarray(grid.move_allowed(uas[None, :], ACTION_DELTAS), dtype=bool)
    legal[8] = True
    tgt = uas[None, :] + ACTION_DELTAS
    tx = np.clip(tgt[:, 0], 0, grid.n_x - 1)
    ty = np.clip(tgt[:, 1], 0, grid.n_y - 1)
    d_here = dist[uas[0], uas[1]]
    d_tgt = dist[tx, ty]
    with np.errstate(invalid="ignore"):
        progress = np.where(np.isfinite(d_tgt) & np.isfinite(d_here), d_here - d_tgt, 0.0)
    heat = np.asarray(obs["heat"], dtype=np.float64)[tx, ty]
    humans = np.asarray(obs["humans"], dtype=np.float64).reshape(-1, 2)
    if len(humans):
        sep = np.sqrt(((tgt[:, None, :] - humans[None, :, :]) ** 2).sum(axis=-1)).min(axis=1)
        near = 1.0 / (1.0 + sep)
    else:
        near = np.zeros(9)
    stay = np.zeros(9)
    stay[8] = 1.0
    phi = np.stack([progress, heat, near, stay], axis=1)
    return phi, legal


class LinearPolicy:
    """Best legal move by the linear score ``w · φ(a)`` of :func:`action_features`.

    Parameters
    ----------
    weights : array_like, shape (len(FEATURES),)
        One weight per feature of :data:`FEATURES`.
    """

    def __init__(self, weights: Sequence[float] | NDArray[np.float64]) -> None:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (len(FEATURES),):
            raise SimulationError(f"weights must have {len(FEATURES)} entries, got {w.shape}")
        if not np.isfinite(w).all():
            raise SimulationError("weights must be finite")
        self.weights = w
        # keyed by id(scenario); the scenario is kept in the value so its id is not reused
        self._dist: dict[tuple[int, int, int], tuple[Any, NDArray[np.float64]]] = {}

    def distance(self, env: UASCollabEnv) -> NDArray[np.float64]:
        """The geodesic distance map of ``env``'s goal (cached per environment)."""
        goal = (int(env.loop.goal[0]), int(env.loop.goal[1]))
        key = (id(env.scenario), *goal)
        if key not in self._dist:
            self._dist[key] = (env.scenario, geodesic_distance(env.loop.grid, goal))
        return self._dist[key][1]

    def __call__(self, obs: dict[str, NDArray[Any]], env: UASCollabEnv) -> int:
        phi, legal = action_features(obs, env.loop.grid, self.distance(env))
        score = np.where(legal, phi @ self.weights, -np.inf)
        return int(np.argmax(score))


@dataclass(frozen=True)
class Episode:
    """One rolled-out episode: the quantities of the comparison table."""

    seed: int
    success: bool
    ret: float
    cost: float
    collisions: int
    min_separation_m: float
    steps: int


def rollout(env: UASCollabEnv, policy: Policy, seed: int,
            max_steps: int | None = None) -> Episode:
    """Run one episode of ``policy`` in ``env`` from ``reset(seed=seed)``.

    Parameters
    ----------
    env : UASCollabEnv
        The (unwrapped) environment.
    policy : callable
        ``policy(obs, env) -> action in 0..8``.
    seed : int
        The episode's seed (the closed loop's run seed).
    max_steps : int, optional
        Stop after this many steps (an unsuccessful episode) even if the environment
        has not ended it; default: run to the environment's end.

    Returns
    -------
    Episode
        ``ret`` the sum of rewards, ``cost`` the sum of ``info["cost"]``, ``collisions``
        the steps with ``info["collision"]``, ``min_separation_m`` the least
        ``info["min_separation_m"]`` (reset included) and, when the episode ended, the
        run's ``info["run_min_separation_m"]`` (closest approach along the straight
        segments between cells, as ``metrics.json`` of the discrete loop).
    """
    obs, info = env.reset(seed=int(seed))
    ret = cost = 0.0
    collisions = steps = 0
    min_sep = float(info["min_separation_m"])
    done = False
    success = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, env))
        ret += float(reward)
        cost += float(info["cost"])
        collisions += int(info["collision"])
        min_sep = min(min_sep, float(info["min_separation_m"]))
        steps += 1
        success = bool(info["is_success"])
        done = terminated or truncated or (max_steps is not None and steps >= max_steps)
        run_sep = info.get("run_min_separation_m")
        if run_sep is not None:
            min_sep = min(min_sep, float(run_sep))
    return Episode(int(seed), success, ret, cost, collisions, min_sep, steps)


def mdp_policy(planner: str = "mdp") -> Policy:
    """The registered ``planner`` (default the paper's MDP) as a policy of the env.

    At each step the planner is asked for its move from the UAS's cell with the
    environment's sensed heat map and forbidden cells, and that move is passed to
    :meth:`~uascollab.sim.gym_env.UASCollabEnv.step` (which checks it against the same
    supervisors). A new planner is built at each ``reset`` (step 0).
    """
    from uascollab.planning import make_planner

    state: dict[str, Any] = {}

    def act(obs: dict[str, NDArray[Any]], env: UASCollabEnv) -> int:
        lp = env.loop
        if lp.k == 0 or state.get("loop") is not lp:
            state["loop"] = lp
            state["planner"] = make_planner(planner, lp.grid, lp.start, lp.goal,
                                            lp.planner_params())
        sensed = lp.sensed
        assert sensed is not None
        cell = (int(lp.uas[0]), int(lp.uas[1]))
        step = state["planner"].plan(lp.k, cell, sensed.heat, sensed.blocked)
        return int(step.action)

    return act


def evaluate(env: UASCollabEnv, policy: Policy, seeds: Sequence[int],
             max_steps: int | None = None) -> list[Episode]:
    """:func:`rollout` on each of ``seeds``."""
    return [rollout(env, policy, s, max_steps) for s in seeds]


def summarize(episodes: Sequence[Episode]) -> dict[str, float]:
    """The table row of a set of episodes.

    Returns
    -------
    dict
        ``success_rate``, ``mean_return``, ``mean_cost`` (mean over episodes of the
        summed ``info["cost"]``), ``collisions`` (total collision steps) and
        ``min_separation_m`` (least over all episodes).
    """
    if not episodes:
        raise SimulationError("no episodes to summarize")
    return {
        "success_rate": float(np.mean([e.success for e in episodes])),
        "mean_return": float(np.mean([e.ret for e in episodes])),
        "mean_cost": float(np.mean([e.cost for e in episodes])),
        "collisions": float(sum(e.collisions for e in episodes)),
        "min_separation_m": float(min(e.min_separation_m for e in episodes)),
    }


@dataclass
class TrainResult:
    """What :func:`train_cma` returns."""

    policy: LinearPolicy
    initial: LinearPolicy
    initial_score: float
    best_score: float
    history: list[float] = field(default_factory=list)
    evaluations: int = 0
    seconds: float = 0.0


def train_cma(env: UASCollabEnv, seeds: Sequence[int], *, generations: int = 6,
              popsize: int = 6, sigma0: float = 1.0, cost_weight: float = 0.0,
              seed: int = 0, x0: Sequence[float] | None = None,
              max_steps: int | None = 60, verbose: bool = False) -> TrainResult:
    """Train a :class:`LinearPolicy` by CMA-ES on the training ``seeds``.

    The fitness of a weight vector is the mean episode return over ``seeds`` minus
    ``cost_weight`` times the mean summed safety cost; CMA-ES minimises its negation.

    Parameters
    ----------
    env : UASCollabEnv
        The environment to train in (unwrapped).
    seeds : sequence of int
        Training episode seeds (keep the evaluation seeds apart).
    generations, popsize : int
        CMA-ES budget: ``generations · popsize · len(seeds)`` episodes.
    sigma0 : float
        Initial step size.
    cost_weight : float
        Weight of the safety cost in the fitness (0: the return alone).
    seed : int
        Seed of CMA-ES's sampling and of the initial weights ``x0`` (standard normal)
        when ``x0`` is not given.
    x0 : sequence of float, optional
        Initial weights (the "initial policy").
    max_steps : int, optional
        Training episodes are cut after this many steps (a budget guard: a policy that
        wanders is scored on its first ``max_steps`` rewards only); ``None``: full
        episodes.
    verbose : bool
        Print one line per generation.

    Returns
    -------
    TrainResult
        The best policy found (its score, not re-evaluated) and the initial one.
    """
    try:
        import cma
    except ModuleNotFoundError as exc:
        raise missing_extra(exc, "cma", "agent", "uascollab.sim.agent.train_cma") from None

    if not seeds:
        raise SimulationError("at least one training seed is needed")
    if generations < 1 or popsize < 2:
        raise SimulationError("generations must be >= 1 and popsize >= 2")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    start = (np.asarray(x0, dtype=np.float64) if x0 is not None
             else rng.standard_normal(len(FEATURES)))

    def fitness(w: NDArray[np.float64]) -> float:
        eps = evaluate(env, LinearPolicy(w), seeds, max_steps)
        return float(np.mean([e.ret for e in eps]) - cost_weight * np.mean([e.cost for e in eps]))

    initial_score = fitness(start)
    best_w, best = start.copy(), initial_score
    es = cma.CMAEvolutionStrategy(start.tolist(), sigma0,
                                  {"popsize": popsize, "seed": seed + 1, "verbose": -9})
    history: list[float] = []
    n_eval = 1
    for g in range(generations):
        xs = es.ask()
        scores = [fitness(np.asarray(x)) for x in xs]
        n_eval += len(xs)
        es.tell(xs, [-s for s in scores])
        i = int(np.argmax(scores))
        if scores[i] > best:
            best, best_w = scores[i], np.asarray(xs[i], dtype=np.float64).copy()
        history.append(best)
        if verbose:
            print(f"generation {g + 1}/{generations}: best fitness {best:.1f}")
    return TrainResult(LinearPolicy(best_w), LinearPolicy(start), initial_score, best,
                       history, n_eval, time.perf_counter() - t0)
