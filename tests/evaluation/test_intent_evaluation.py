"""evaluate_intentions on a synthetic scene and a shared file; the output folder; the CLI."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from _pedestrian_data import pedestrian_data

from uascollab.errors import DataError, OutputDirError, UascollabError
from uascollab.evaluation import UNIFORM, evaluate_intentions, write_evaluation
from uascollab.evaluation import output as output_module
from uascollab.metadata import read_metadata

DATA = pedestrian_data()
needs_data = pytest.mark.skipif(
    not (DATA / "crowds_zara01.txt").is_file(),
    reason=f"shared pedestrian data not found at {DATA}",
)

CORNERS = np.array([[0.0, 0.0], [12.0, 0.0], [12.0, 12.0], [0.0, 12.0]])


def _straight_scene(path: Path, seed: int = 0) -> Path:
    """Walkers going straight from one corner region to another at 1.25 m/s, 2.5 Hz."""
    rng = np.random.default_rng(seed)
    lines = []
    pid = 0
    for a in range(4):
        for b in range(4):
            if a == b:
                continue
            for _ in range(2):
                pid += 1
                p0 = CORNERS[a] + rng.uniform(-0.3, 0.3, 2)
                p1 = CORNERS[b] + rng.uniform(-0.3, 0.3, 2)
                dist = float(np.hypot(*(p1 - p0)))
                n = int(dist / (1.25 * 0.4)) + 1
                f0 = 10 * int(rng.integers(0, 50))
                for j in range(n + 1):
                    s = min(1.0, j / n)
                    x, y = p0 + s * (p1 - p0)
                    lines.append(f"{f0 + 10 * j}\t{pid}\t{x:.4f}\t{y:.4f}")
    path.write_text("\n".join(lines) + "\n")
    return path


class _Uniform:
    def goal_probabilities(self, observed, origin, goals):
        return np.full(len(goals), 1.0 / len(goals))


def test_straight_walkers_accuracy_approaches_one(tmp_path: Path) -> None:
    scene = _straight_scene(tmp_path / "straight.txt")
    res = evaluate_intentions(
        scene,
        cell_size=0.5,
        models=("paper", "nearest", "boltzmann", ("flat", _Uniform())),
        fractions=(0.1, 0.5, 0.9),
    )
    assert res.regions.k == 4
    assert res.n_evaluated == 24  # every walker goes from one corner to another
    for name in ("paper", "nearest", "boltzmann"):
        acc = res.accuracy(name)
        assert acc[-1] >= 0.95, (name, acc)
        assert acc[-1] >= acc[0]
        assert res.mean_p_true(name)[-1] > 0.5
    # A uniform model scores exactly the uniform guess (ties are shared): 1/3 here.
    np.testing.assert_allclose(res.accuracy("flat"), 1.0 / 3.0)
    np.testing.assert_allclose(res.accuracy(UNIFORM), 1.0 / 3.0)
    np.testing.assert_allclose(res.mean_p_true(UNIFORM), 1.0 / 3.0)


def test_rows_agree_with_a_direct_model_call(tmp_path: Path) -> None:
    from uascollab.perception import make_intention_model

    scene = _straight_scene(tmp_path / "straight.txt", seed=1)
    res = evaluate_intentions(scene, models=("nearest",), fractions=(0.4,))
    t = res.table
    i = int(np.flatnonzero(t["model"] == "nearest")[5])
    pid = int(t["pedestrian"][i])
    # Rebuild the row independently: resample, cut at 40 %, call the model.
    from uascollab.humans import load_eth_ucy, resample_track

    _, xy = resample_track(load_eth_ucy(scene)[pid], res.dt)
    cells = res.mapping.to_cell_units(xy)
    n_obs = int(np.floor(0.4 * (len(cells) - 1) + 1e-9)) + 1
    assert t["n_observed"][i] == n_obs
    s, g = int(t["start_region"][i]), int(t["goal_region"][i])
    cand = [r for r in range(res.regions.k) if r != s]
    model = make_intention_model("nearest", res.mapping.grid)
    p = model.goal_probabilities(cells[:n_obs], res.region_cells[s], res.region_cells[cand])
    assert t["p_true"][i] == pytest.approx(p[cand.index(g)])


def test_table_and_ece_follow_each_walker_model_and_fraction(tmp_path: Path) -> None:
    """Every (walker, model, fraction) row once, in walker-major order, with its own
    top-1 / NLL / Brier; each summary ECE that of its own candidate rows (the scores
    are computed for all models of a walker at once, and ECE by grouping)."""
    from uascollab.evaluation.calibration import expected_calibration_error

    scene = _straight_scene(tmp_path / "straight.txt", seed=2)
    names = ("paper", "heading", ("flat", _Uniform()))
    fr = (0.2, 0.6)
    res = evaluate_intentions(scene, models=names, fractions=fr)
    t, models = res.table, ["paper", "heading", "flat", "cv-heading", "extrapolation",
                            UNIFORM]
    n = res.n_evaluated
    assert list(t["model"][: len(models) * 2]) == [m for m in models for _ in fr]
    assert list(t["fraction"][:4]) == [0.2, 0.6, 0.2, 0.6]
    assert len(np.unique(t["pedestrian"])) == n and len(t["model"]) == n * len(models) * 2
    c = res.candidates
    for m in models:
        for f in fr:
            rows = (t["model"] == m) & (t["fraction"] == f)
            assert rows.sum() == n
            p_true = t["p_true"][rows]
            np.testing.assert_allclose(t["nll"][rows], -np.log(np.maximum(p_true, 1e-4)))
            sel = (c["model"] == m) & (c["fraction"] == f)
            assert sel.sum() == n * 3 and c["hit"][sel].sum() == n  # 3 candidates each
            np.testing.assert_allclose(np.sort(c["p"][sel][c["hit"][sel] == 1]),
                                       np.sort(p_true))
            s = (res.summary["model"] == m) & (res.summary["fraction"] == f)
            assert res.summary["ece"][s][0] == pytest.approx(
                expected_calibration_error(c["p"][sel], c["hit"][sel]))
    # a hard baseline scores 1 where its posterior is 1 on the true goal, else 0 or a share
    cv = t["model"] == "cv-heading"
    assert set(np.round(t["top1"][cv], 6)) <= {0.0, 0.5, 1.0 / 3.0, 1.0}


def test_parameter_errors(tmp_path: Path) -> None:
    scene = _straight_scene(tmp_path / "straight.txt")
    with pytest.raises(DataError, match="k_range"):
        evaluate_intentions(scene, k_range=(2, 5))
    with pytest.raises(DataError, match="fractions"):
        evaluate_intentions(scene, fractions=(0.0, 0.5))
    with pytest.raises(DataError, match="model_params"):
        evaluate_intentions(scene, models=("nearest",), model_params={"paper": {"window": 3}})
    with pytest.raises(DataError, match="no such file"):
        evaluate_intentions(tmp_path / "absent.txt")


@needs_data
def test_shared_file_smoke() -> None:
    fr = (0.2, 0.8)
    res = evaluate_intentions(
        DATA / "crowds_zara01.txt", models=("paper", "nearest"), fractions=fr, k_range=(3, 5)
    )
    n_rows = res.n_evaluated * len(fr) * 5  # 2 models + cv-heading, extrapolation, uniform
    assert res.n_tracks == 148
    assert 0 < res.n_evaluated <= res.n_tracks
    for col in res.table.values():
        assert col.shape == (n_rows,)
    assert np.all((res.table["p_true"] >= 0) & (res.table["p_true"] <= 1))
    assert np.all((res.table["top1"] >= 0) & (res.table["top1"] <= 1))
    assert set(res.summary["model"]) == {"paper", "nearest", "cv-heading", "extrapolation",
                                         UNIFORM}  # fmt: skip
    assert res.summary["model"].shape == (5 * len(fr),)


def test_write_evaluation_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scene = _straight_scene(tmp_path / "straight.txt")
    res = evaluate_intentions(scene, models=("nearest",), fractions=(0.5, 0.9))
    out = tmp_path / "out"
    write_evaluation(res, out)
    names = {p.name for p in out.iterdir()}
    assert names == {
        "intentions.csv", "intentions.parquet", "summary.csv", "goals.csv", "reliability.csv",
        "intent_eval.png", "meta.json", ".uascollab-output",
    }  # fmt: skip
    schema = pq.read_schema(out / "intentions.parquet")
    assert schema.field("label_margin_m").metadata == {b"unit": b"m"}
    assert schema.field("nll").metadata == {b"unit": b"nat"}
    assert read_metadata(schema)["units"] == {"nll": "nat", "label_margin_m": "m"}
    # the k-means (and --split) seed is known: it was null (docs/file-formats.md:
    # null only when unknown)
    assert read_metadata(schema)["provenance"]["seed"] == 0
    back = pq.read_table(out / "intentions.parquet").to_pydict()
    np.testing.assert_allclose(back["p_true"], res.table["p_true"])
    csv = pacsv.read_csv(out / "intentions.csv").to_pydict()
    assert csv["model"] == list(res.table["model"])
    assert (out / "intent_eval.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OutputDirError, match="not empty"):
        write_evaluation(res, out)
    (out / "stale.txt").write_text("old")
    write_evaluation(res, out, force=True)
    assert not (out / "stale.txt").exists()

    # A failure while writing leaves neither the target nor a temporary folder.
    def boom(result, folder):
        (folder / "partial.csv").write_text("x")
        raise UascollabError("disk full")

    monkeypatch.setattr(output_module, "_write_all", boom)
    with pytest.raises(UascollabError, match="disk full"):
        write_evaluation(res, tmp_path / "never")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "straight.txt"]


def _parser() -> argparse.ArgumentParser:
    from uascollab.commands import intent_eval

    parser = argparse.ArgumentParser()
    intent_eval.register(parser.add_subparsers())
    return parser


def test_cli_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = _straight_scene(tmp_path / "straight.txt")
    out = tmp_path / "res"
    args = _parser().parse_args(
        ["intent-eval", str(scene), "--models", "paper,nearest", "--out", str(out)]
    )
    assert args.func(args) == 0
    assert "nearest" in capsys.readouterr().out
    assert (out / "summary.csv").is_file()
    args = _parser().parse_args(["intent-eval", str(scene), "--out", str(out)])
    with pytest.raises(OutputDirError):
        args.func(args)
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0.0 0.0\n10 1 zero 1.0\n")
    args = _parser().parse_args(["intent-eval", str(bad), "--out", str(tmp_path / "b")])
    with pytest.raises(DataError, match=r"bad\.txt:2: field 3 \(x\) is not a number"):
        args.func(args)
    assert not (tmp_path / "b").exists()


def test_cli_exit_code_2_for_a_missing_file(tmp_path: Path) -> None:
    from uascollab.cli import main

    assert main(["intent-eval", str(tmp_path / "absent.txt"), "--out", str(tmp_path / "o")]) == 2
