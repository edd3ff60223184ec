"""``steps.parquet`` and ``ticks.parquet``: two typed tables with integer indices, units
and provenance, read back with pandas."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from uascollab import __version__
from uascollab.metadata import read_metadata
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate
from uascollab.sim.artifacts import STEP_SCHEMA, TICK_SCHEMA, write_run_files


@pytest.fixture(scope="module")
def result():  # type: ignore[no-untyped-def]
    s = apply_overrides(load_embedded("warehouse"), {"planner.n_tau": 8, "clock.max_steps": 40})
    return simulate(s, seed=5)


def test_steps_and_ticks_tables(result, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    paths = write_run_files(result, str(tmp_path), command=["uascollab", "run", "warehouse"])
    assert [p.name for p in paths] == ["metrics.json", "steps.parquet", "ticks.parquet"]
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    ticks = pd.read_parquet(tmp_path / "ticks.parquet")
    assert str(steps["k"].dtype) == "int64" and str(ticks["tick"].dtype) == "int64"
    assert steps["k"].tolist() == list(range(len(result.k)))
    assert len(ticks) == len(result.t) > len(steps)
    dt = result.scenario.clock.dt
    np.testing.assert_allclose(steps["t_s"], np.arange(len(steps)) * dt)
    # the 1-based UAS cells of the result
    assert steps[["uas_x", "uas_y"]].to_numpy().tolist() == (result.uas_cells + 1).tolist()
    # per-step separation: the nearest human by hand, in metres
    cs = result.grid.cell_size
    for k in (0, len(steps) // 2, len(steps) - 1):
        d = np.hypot(*(result.human_cells[k] - result.uas_cells[k]).T).min() * cs
        assert steps.loc[k, "separation_m"] == pytest.approx(d)
    assert min(steps["separation_m"].min(), ticks["separation_m"].min()) == pytest.approx(
        result.metrics["min_separation_m"])
    assert ticks["k"].is_monotonic_increasing and ticks["k"].iloc[-1] <= len(steps) - 1
    np.testing.assert_allclose(ticks[["r_x_m", "r_y_m", "r_z_m"]].to_numpy(), result.r)
    for name, schema in (("steps", STEP_SCHEMA), ("ticks", TICK_SCHEMA)):
        got = pq.read_schema(tmp_path / f"{name}.parquet")
        assert got.remove_metadata().equals(schema.remove_metadata())
        meta = read_metadata(got)
        assert meta["provenance"]["version"] == __version__
        assert meta["provenance"]["command"] == "uascollab run warehouse"
        assert meta["provenance"]["seed"] == 5
        assert meta["provenance"]["scenario_sha256"] == result.metrics["scenario_sha256"]
        assert meta["units"]["t_s"] == "s"


def test_tables_read_by_fastparquet(result, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A second Parquet implementation (fastparquet, not built on Arrow) reads both
    tables, list columns included, to the same values as pyarrow. With pyarrow 27's
    default version-2 data pages it raised ``UnboundLocalError`` on the list columns.
    fastparquet reads one level of nesting only: the two lists of lists
    (``human_candidates``, ``intention``) come back empty (docs/file-formats.md)."""
    fastparquet = pytest.importorskip("fastparquet")
    write_run_files(result, str(tmp_path), command=["uascollab", "run", "warehouse"])
    for name in ("steps", "ticks"):
        path = tmp_path / f"{name}.parquet"
        ours = pq.read_table(path).to_pylist()
        theirs = fastparquet.ParquetFile(str(path)).to_pandas()
        assert list(theirs.columns) == list(ours[0])
        assert len(theirs) == len(ours)
        for col in theirs.columns:
            if col in ("human_candidates", "intention"):
                continue
            got = [v.tolist() if isinstance(v, np.ndarray) else v for v in theirs[col]]
            want = [r[col] for r in ours]
            if isinstance(want[0], float):
                np.testing.assert_allclose(np.array(got, float), np.array(want, float))
            else:
                assert got == want, (name, col)
