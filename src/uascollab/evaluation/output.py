"""Writing an :class:`~uascollab.evaluation.EvaluationResult` to a folder, atomically.

The folder gets:

- ``intentions.parquet`` and ``intentions.csv``: the per-(pedestrian, fraction, model)
  table (:attr:`EvaluationResult.table`);
- ``summary.csv``: accuracy, mean probability of the true goal, NLL, Brier score and
  ECE per model (and baseline: ``cv-heading``, ``extrapolation``, ``uniform``) and
  fraction;
- ``reliability.csv``: the reliability diagram per model (10 bins, fractions pooled);
- ``goals.csv``: the goal regions (centre in world metres and grid cell, 0-based);
- ``intent_eval.png``: top-1 accuracy, NLL and Brier score against the fraction
  observed (models and baselines) and the reliability diagram;
- ``meta.json``: the source file, parameters, protocol, fitted parameters and the
  silhouette of every ``k`` tried.

Everything is written into a fresh temporary folder next to the target, which is then
renamed into place, so an interrupted run never leaves a half-written folder. A
non-empty target is refused unless ``force``; with ``force`` the old folder is replaced
only once the new one is complete.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from uascollab import outdir
from uascollab.evaluation.intentions import UNIFORM, EvaluationResult
from uascollab.jsontext import dumps_json
from uascollab.labels import figure_label

#: Units of the intention table's columns that have one (field metadata ``unit``, as in
#: every Parquet file of ``docs/file-formats.md``); the others are counts, indices,
#: fractions or probabilities.
INTENTION_UNITS: dict[str, str] = {"nll": "nat", "label_margin_m": "m"}

#: Columns of ``reliability.csv``.
RELIABILITY_SCHEMA = pa.schema([("model", pa.string()), ("bin", pa.int64()),
                                ("mean_p", pa.float64()), ("frequency", pa.float64()),
                                ("n", pa.int64())])


def arrow_table(columns: Mapping[str, NDArray[Any]],
                units: Mapping[str, str] | None = None) -> pa.Table:
    """NumPy columns as a table typed from their dtypes, not from their values.

    A float array is ``float64`` even when every value is whole or the array is empty,
    an integer array ``int64`` and a boolean one ``bool`` (both without nulls, so
    declared ``nullable=False``), any other (object, text) ``string``: typed from the
    values (``pa.array(v.tolist())``) an empty table had ``null`` columns.

    Parameters
    ----------
    columns : mapping of str to ndarray
        Column name -> 1-D array, all of one length.
    units : mapping of str to str, optional
        Field metadata ``unit`` of the columns that have one.
    """
    from uascollab.metadata import numpy_column, text_column

    u = units or {}
    fields, arrays = [], []
    for k, v in columns.items():
        v = np.asarray(v)
        if v.dtype.kind == "f":
            a = numpy_column(v, pa.float64())
        elif v.dtype.kind in "iu":
            a = numpy_column(v, pa.int64())
        elif v.dtype.kind == "b":
            a = numpy_column(v, pa.bool_())
        else:
            a = text_column([None if x is None else str(x) for x in v.tolist()])
        required = pa.types.is_integer(a.type) or pa.types.is_boolean(a.type)
        fields.append(pa.field(k, a.type, nullable=not required,
                               metadata={"unit": u[k]} if k in u else None))
        arrays.append(a)
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_evaluation(result: EvaluationResult) -> Figure:
    """Figure of top-1 accuracy, NLL and Brier score vs fraction observed, and reliability.

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: top-1, NLL and Brier against the percentage observed (one line per
        model, dashed for the baselines ``cv-heading`` and ``extrapolation``, grey dashed
        for the uniform guess), and the reliability diagram of every model and baseline
        (all fractions pooled).
    """
    from matplotlib.figure import Figure  # lazily: the CLI imports this module

    from uascollab.evaluation.calibration import reliability

    fig = Figure(figsize=(16.0, 4.2), layout="constrained")
    axes = fig.subplots(1, 4)
    x = 100.0 * np.sort(result.fractions)
    for name in result.all_models:
        if name == UNIFORM:
            style: dict[str, Any] = {"color": "0.4", "linestyle": "--", "label": "uniform guess"}
        elif name in result.baselines:
            style = {"marker": "s", "linestyle": ":", "label": f"{name} (baseline)"}
        else:
            style = {"marker": "o", "label": name}
        axes[0].plot(x, result.accuracy(name), **style)
        axes[1].plot(x, result.nll(name), **style)
        axes[2].plot(x, result.brier(name), **style)
        if name != UNIFORM:
            sel = result.candidates["model"] == name
            cand = result.candidates
            mp, freq, count = reliability(cand["p"][sel], cand["hit"][sel])
            ok = count > 0
            axes[3].plot(mp[ok], freq[ok], **{**style, "label": name})
    axes[0].set_ylabel("top-1 accuracy")
    axes[0].set_ylim(0.0, 1.02)
    axes[1].set_ylabel("NLL of the true goal (nats)")
    axes[2].set_ylabel("Brier score")
    for ax in axes[:3]:
        ax.set_xlabel("path observed (%)")
        ax.grid(True, alpha=0.3)
    axes[3].plot([0, 1], [0, 1], color="0.6", linewidth=0.8)
    axes[3].set_xlabel("predicted probability")
    axes[3].set_ylabel("observed frequency")
    axes[3].set_title("reliability (10 bins, all fractions)", fontsize=9)
    axes[3].grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7)
    fig.suptitle(
        f"{figure_label(Path(result.source).name, 60)}: {result.n_evaluated} pedestrians, "
        f"{result.regions.k} goal regions, cell {result.mapping.cell_size:g} m, "
        f"Δt {result.dt:g} s"
    )
    return fig


def _write_all(result: EvaluationResult, folder: Path) -> None:
    table = arrow_table(result.table, INTENTION_UNITS)
    from uascollab.metadata import (
        numpy_column,
        provenance,
        text_column,
        with_metadata,
        write_portable_csv,
        write_portable_parquet,
    )

    prov = provenance(command=list(sys.argv), seed=result.params.get("seed"),
                      source=str(result.source))
    meta = with_metadata(table.schema, prov, "intention estimates, one row per "
                         "(pedestrian, fraction, model)").metadata
    write_portable_parquet(table.replace_schema_metadata(meta), folder / "intentions.parquet")
    write_portable_csv(table, folder / "intentions.csv")
    write_portable_csv(arrow_table(result.summary), folder / "summary.csv")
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
    write_portable_csv(arrow_table(goals), folder / "goals.csv")
    from uascollab.evaluation.calibration import reliability

    rel: dict[str, list[Any]] = {c: [] for c in ("model", "bin", "mean_p", "frequency", "n")}
    for name in result.all_models:
        sel = result.candidates["model"] == name
        mp, freq, count = reliability(result.candidates["p"][sel], result.candidates["hit"][sel])
        for b in range(len(count)):
            rel["model"].append(name)
            rel["bin"].append(b)
            rel["mean_p"].append(float(mp[b]))
            rel["frequency"].append(float(freq[b]))
            rel["n"].append(int(count[b]))
    rel_columns = [text_column(rel["model"]), numpy_column(np.array(rel["bin"]), pa.int64()),
                   numpy_column(np.array(rel["mean_p"]), pa.float64()),
                   numpy_column(np.array(rel["frequency"]), pa.float64()),
                   numpy_column(np.array(rel["n"]), pa.int64())]  # fmt: skip
    write_portable_csv(pa.Table.from_arrays(rel_columns, schema=RELIABILITY_SCHEMA),
                       folder / "reliability.csv")  # fmt: skip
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
        "k_silhouette": result.regions.silhouette[result.regions.k],
        "protocol": result.protocol,
        "fitted": result.fitted,
        "baselines": list(result.baselines),
        **result.params,
    }
    (folder / "meta.json").write_text(dumps_json(meta, indent=2) + "\n")


def check_output_dir(out_dir: str | Path, *, force: bool = False) -> Path:
    """Check that ``out_dir`` may be written (see :func:`write_evaluation`).

    The project's one rule for output folders,
    :func:`uascollab.outdir.check_output_dir`.

    Raises
    ------
    OutputDirError
        If ``out_dir`` is a symbolic link or a file, is non-empty without ``force``, its
        location cannot be written, it is a folder never to be replaced
        (:func:`uascollab.outdir.unsafe_output_reason`: the current folder, a folder
        above it, the home folder, the root) or an existing folder that cannot be
        replaced (:func:`uascollab.outdir.replace_blocker`).
    """
    out = Path(out_dir)
    outdir.check_output_dir(out, force)
    return out


def write_evaluation(result: EvaluationResult, out_dir: str | Path, *, force: bool = False,
                     late: bool = False) -> Path:
    """Write the evaluation's tables, plot and metadata into ``out_dir``.

    The folder is written into a temporary sibling that replaces ``out_dir`` only when
    everything is written (:func:`uascollab.outdir.atomic_output_dir`).

    Parameters
    ----------
    result : EvaluationResult
    out_dir : str or Path
        Target folder; created if absent.
    force : bool, default False
        Replace a non-empty ``out_dir``.
    late : bool, default False
        ``out_dir`` was checked before the evaluation: if it was filled since, the
        results go to ``NAME-2`` (:func:`uascollab.outdir.atomic_output_dir`).

    Returns
    -------
    Path
        ``out_dir``.

    Raises
    ------
    OutputDirError
        As :func:`check_output_dir`.
    """
    out = Path(out_dir)
    with outdir.atomic_output_dir(out, force=force, late=late) as tmp:
        _write_all(result, tmp)
    return out
