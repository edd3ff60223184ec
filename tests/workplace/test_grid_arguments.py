"""Arguments of the grid helpers that were read quietly wrong: ``mns_offsets(1.5)``
gave 4 x 4 off-centre offsets through ``int()`` (-1..2), and ``Grid.in_bounds`` /
``is_free`` read ``[1, 2, 3]`` as cell ``(1, 2)`` and ``[1]`` as an ``IndexError``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uascollab.errors import UascollabError, WorkplaceError
from uascollab.perception import prior_histogram
from uascollab.workplace import Grid, astar, mns_offsets


@pytest.mark.parametrize("d", [1.5, 1.0, True, -1, None, "1"])
def test_mns_degree_must_be_a_non_negative_integer(d: object) -> None:
    with pytest.raises(ValueError, match="the MNS degree d must be an integer >= 0"):
        mns_offsets(d)  # type: ignore[arg-type]


def test_mns_offsets_of_an_integer_degree_are_centred() -> None:
    for d in (0, 2, np.int64(1)):
        off = mns_offsets(d)  # type: ignore[arg-type]
        n = 2 * int(d) + 1
        assert off.shape == (n, n, 2)
        assert (off.reshape(-1, 2).sum(axis=0) == 0).all()
    # the prior over the MNS (Eq. 14) is built on the same offsets
    assert prior_histogram(1).shape == (3, 3)


@pytest.mark.parametrize("cells", [[1, 2, 3], [1], 5, np.zeros((4, 3), dtype=int)])
def test_in_bounds_and_is_free_want_cells_of_shape_dots_2(cells: object) -> None:
    grid = Grid(4, 4)
    with pytest.raises(ValueError, match=r"cells must have shape \(\.\.\., 2\)"):
        grid.in_bounds(cells)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"cells must have shape \(\.\.\., 2\)"):
        grid.is_free(cells)  # type: ignore[arg-type]


def test_in_bounds_and_is_free_on_good_shapes() -> None:
    obstacles = np.zeros((4, 4), dtype=bool)
    obstacles[1, 2] = True
    grid = Grid(4, 4, obstacles=obstacles)
    assert grid.in_bounds([1, 2]) and not grid.is_free([1, 2])
    cells = np.array([[[0, 0], [4, 0]], [[1, 2], [3, 3]]])
    assert grid.in_bounds(cells).tolist() == [[True, False], [True, True]]
    assert grid.is_free(cells).tolist() == [[True, False], [False, True]]
    assert grid.is_free(np.zeros((0, 2), dtype=int)).shape == (0,)


@pytest.mark.parametrize("call", [
    lambda: Grid(0, 3), lambda: Grid(3, 3, cell_size=float("nan")),
    lambda: Grid(3, 3).is_free([1, 2, 3]), lambda: mns_offsets(-1),
    lambda: astar(Grid(3, 3), (0.5, 0), (2, 2)),
])
def test_workplace_errors_are_the_project_s_and_still_value_errors(call: Any) -> None:
    """CONVENTIONS: raise only uascollab.errors classes, bad values being ValueError
    (the grid, cell and MNS checks raised the builtin ValueError)."""
    with pytest.raises(WorkplaceError) as exc:
        call()
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, UascollabError)
