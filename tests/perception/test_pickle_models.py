"""Intention models pickle (for multiprocessing and Dask): the Boltzmann, heading and
logit models keep their cost-to-go fields in a ``DistanceFields`` cache of weak
references, which pickle refused (and so did a Gymnasium environment using one,
whose docstring says it pickles at any point)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from uascollab.perception import DistanceFields, make_intention_model
from uascollab.workplace import Grid


@pytest.mark.parametrize("name", ["boltzmann", "heading", "logit"])
def test_field_based_models_pickle(name: str) -> None:
    model = make_intention_model(name, Grid(8, 8))
    assert type(pickle.loads(pickle.dumps(model))) is type(model)


def test_distance_fields_cache_is_rebuilt_after_unpickling() -> None:
    grid = Grid(6, 5)
    fields = DistanceFields()
    before = fields.filled(grid, (5, 4)).copy()
    copy = pickle.loads(pickle.dumps(fields))
    after = copy.filled(grid, (5, 4))
    # the octile distance to the corner on a free grid: an independent value
    ix, iy = np.meshgrid(np.arange(6), np.arange(5), indexing="ij")
    dx, dy = 5 - ix, 4 - iy
    octile = np.maximum(dx, dy) + (np.sqrt(2) - 1) * np.minimum(dx, dy)
    assert np.allclose(after, octile)
    assert np.array_equal(after, before)
