"""Writing an :class:`~uascollab.evaluation.EvaluationResult` to a folder, atomically.

The folder gets:

- ``intentions.parquet`` and ``intentions.csv``: the per-(pedestrian, fraction, model)
  table (:attr:`EvaluationResult.table`);
- ``summary.csv``: accuracy and mean probability of the true goal per model and
  fraction, with the ``uniform`` guess;
- ``goals.csv``: the goal regions (centre in world metres and grid cell, 0-based);
- ``intent_eval.png``: top-1 accuracy and mean probability of the true goal against the
  fraction observed, one line per model plus the uniform guess;
- ``meta.json``: the source file and parameters.

Everything is written into a fresh temporary folder next to the target, which is then
renamed into place, so an interrupted run never leaves a half-written folder. A
non-empty target is refused unless ``force``; with ``force`` the old folder is replaced
only once the new one is complete.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from numpy.typing import NDArray

from uascollab.errors import OutputDirError
from uascollab.evaluation.intentions import UNIFORM, EvaluationResult


def _arrow(columns: dict[str, NDArray[Any]]) -> pa.Table:
    return pa.table({k: pa.array(v.tolist()) for k, v in columns.items()})


if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_evaluation(result: EvaluationResult) -> Figure:
    """Figure of top-1 accuracy and mean ``Pr(true goal)`` vs fraction observed.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels; one line per model and a dashed ``uniform guess`` line.
    """
    from matplotlib.figure import Figure  # lazily: the CLI imports this module

    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    x = 100.0 * np.sort(result.fractions)
    for name in (*result.models, UNIFORM):
        style: dict[str, Any] = (
            {"color": "0.4", "linestyle": "--", "label": "uniform guess"}
            if name == UNIFORM
            else {"marker": "o", "label": name}
        )
        axes[0].plot(x, result.accuracy(name), **style)
        axes[1].plot(x, result.mean_p_true(name), **style)
    axes[0].set_ylabel("top-1 accuracy")
    axes[1].set_ylabel("mean Pr(true goal)")
    for ax in axes:
        ax.set_xlabel("path observed (%)")
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    fig.suptitle(
        f"{Path(result.source).name}: {result.n_evaluated} pedestrians, "
        f"{result.regions.k} goal regions, cell {result.mapping.cell_size:g} m, "
        f"Δt {result.dt:g} s"
    )
    return fig


def _write_all(result: EvaluationResult, folder: Path) -> None:
    table = _arrow(result.table)
    from uascollab.metadata import provenance, with_metadata

    prov = provenance(command=list(sys.argv), source=str(result.source))
    meta = with_metadata(table.schema, prov, "intention estimates, one row per "
                         "(pedestrian, fraction, model)").metadata
    pq.write_table(table.replace_schema_metadata(meta), folder / "intentions.parquet")
    pacsv.write_csv(table, folder / "intentions.csv")
    pacsv.write_csv(_arrow(result.summary), folder / "summary.csv")
    world = result.regions.centres
    cells = result.region_cells
    goals = {
        "region": np.arange(result.regions.k, dtype=np.int64),
        "x_m": world[:, 0],
        "y_m": world[:, 1],
        "ix": cells[:, 0],
        "iy": cells[:, 1],
        "n_starts": np.bincount(result.regions.start_labels, minlength=result.regions.k),
        "n_ends": np.bincount(result.regions.end_labels, minlength=result.regions.k),
    }
    pacsv.write_csv(_arrow(goals), folder / "goals.csv")
    plot_evaluation(result).savefig(folder / "intent_eval.png", dpi=120)
    meta = {
        "source": result.source,
        "models": list(result.models),
        "fractions": [float(f) for f in result.fractions],
        "n_tracks": result.n_tracks,
        "n_evaluated": result.n_evaluated,
        "k": result.regions.k,
        "silhouette": {str(k): v for k, v in result.regions.silhouette.items()},
        "grid": [result.mapping.n_x, result.mapping.n_y],
        "xy_min_m": list(result.mapping.xy_min),
        **result.params,
    }
    (folder / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")


def check_output_dir(out_dir: str | Path, *, force: bool = False) -> Path:
    """Check that ``out_dir`` may be written (see :func:`write_evaluation`).

    Raises
    ------
    OutputDirError
        If ``out_dir`` is a file, is non-empty without ``force``, or its parent does not
        exist.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputDirError(f"--out {out} is not empty; use --force to replace it")
    parent = out.resolve().parent
    if not parent.is_dir():
        raise OutputDirError(f"the parent folder of --out {out} does not exist: {parent}")
    return out


def write_evaluation(result: EvaluationResult, out_dir: str | Path, *, force: bool = False) -> Path:
    """Write the evaluation's tables, plot and metadata into ``out_dir``.

    Parameters
    ----------
    result : EvaluationResult
    out_dir : str or Path
        Target folder; created if absent. Its parent must exist.
    force : bool, default False
        Replace a non-empty ``out_dir``.

    Returns
    -------
    Path
        ``out_dir``.

    Raises
    ------
    OutputDirError
        If ``out_dir`` is a file, is non-empty without ``force``, or its parent does not
        exist.
    """
    out = check_output_dir(out_dir, force=force)
    parent = out.resolve().parent
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        mask = os.umask(0o022)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # mkdtemp makes it private; give it normal rights
        _write_all(result, tmp)
        if out.is_dir():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=parent))
            os.rmdir(old)
            os.rename(out, old)
            os.rename(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
