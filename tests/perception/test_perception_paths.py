"""Desired paths (time-indexed, Eq. 13), speed classes and the path cache."""

from __future__ import annotations

import doctest

import numpy as np

import uascollab.perception.paths as paths_mod
from uascollab.perception import (
    SPEED_DIAGONAL,
    SPEED_STAY,
    SPEED_STRAIGHT,
    DesiredPath,
    PathCache,
    speed_class,
    stack_paths,
)
from uascollab.workplace import Grid, astar, path_length


def test_time_indexed_positions_hold_at_the_end() -> None:
    cells = np.array([[0, 0], [1, 1], [2, 1], [3, 1]])
    p = DesiredPath(cells)
    np.testing.assert_array_equal(p.position([-2, 0, 1, 3, 4, 100]),
                                  [[0, 0], [0, 0], [1, 1], [3, 1], [3, 1], [3, 1]])
    np.testing.assert_array_equal(p.velocity([0, 1, 2, 3, 9]),
                                  [[1, 1], [1, 0], [1, 0], [0, 0], [0, 0]])
    assert p.speed_class([0, 1, 3]).tolist() == [SPEED_DIAGONAL, SPEED_STRAIGHT, SPEED_STAY]


def test_speed_class_matches_velocity_norm() -> None:
    v = np.array([[dx, dy] for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    norms = np.linalg.norm(v, axis=1)
    want = np.select([norms == 0, norms == 1], [SPEED_STAY, SPEED_STRAIGHT], SPEED_DIAGONAL)
    np.testing.assert_array_equal(speed_class(v), want)


def test_stack_pads_by_holding() -> None:
    a = DesiredPath(np.array([[0, 0], [0, 1]]))
    b = DesiredPath(np.array([[5, 5], [6, 6], [7, 7], [8, 8]]))
    s = stack_paths([a, b], length=6)
    assert s.shape == (2, 6, 2)
    np.testing.assert_array_equal(s[0, 1:], np.tile([0, 1], (5, 1)))
    np.testing.assert_array_equal(s[1], b.position(np.arange(6)))


def test_cache_computes_each_pair_once_per_grid() -> None:
    free = Grid(10, 10)
    obs = np.zeros((10, 10), dtype=bool)
    obs[4, 0:8] = True
    walled = Grid(10, 10, obstacles=obs)
    cache = PathCache()
    p1 = cache.get(free, (0, 0), (9, 0))
    assert cache.get(free, np.array([0, 0]), np.array([9, 0])) is p1
    p2 = cache.get(walled, (0, 0), (9, 0))
    assert cache.misses == 2 and len(cache) == 2
    assert path_length(p1.cells) == 9.0
    assert path_length(p2.cells) == path_length(astar(walled, (0, 0), (9, 0)))
    assert path_length(p2.cells) > 9.0
    # Steps are 8-connected moves, so the desired speed is 1 or sqrt(2) per step.
    assert set(np.abs(np.diff(p2.cells, axis=0)).max(axis=1).tolist()) == {1}


def test_docstring_examples() -> None:
    assert doctest.testmod(paths_mod).failed == 0


def test_benchmark_runs_and_reports_ratios(capsys) -> None:
    import argparse

    from uascollab.perception import benchmark

    parser = argparse.ArgumentParser()
    benchmark.add_arguments(parser)
    assert benchmark.main(parser.parse_args(["--humans", "2", "--steps", "5", "--repeat",
                                             "1", "--n-tau", "2"])) == 0
    out = capsys.readouterr().out
    assert "speed-up" in out and "heatmap (n_tau=2)" in out
