"""intent-eval (issue 14): baseline rows, NLL/Brier/ECE, split, fixed k, leave-one-scene-out."""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from figure_checks import texts_inside
from uascollab.errors import DataError
from uascollab.evaluation import (
    NLL_FLOOR,
    brier_scores,
    cluster_endpoints,
    evaluate_intentions,
    expected_calibration_error,
    fit_on_recordings,
    nll_scores,
    reliability,
    write_evaluation,
)
from uascollab.humans import load_eth_ucy, resample_track

CORNERS = np.array([[0.0, 0.0], [12.0, 0.0], [12.0, 12.0], [0.0, 12.0]])


def _scene(path: Path, seed: int = 0, copies: int = 2) -> Path:
    """Walkers between corner regions with a wobble, 1.25 m/s at 2.5 Hz."""
    rng = np.random.default_rng(seed)
    lines = []
    pid = 0
    for a in range(4):
        for b in range(4):
            if a == b:
                continue
            for _ in range(copies):
                pid += 1
                p0 = CORNERS[a] + rng.uniform(-0.5, 0.5, 2)
                p1 = CORNERS[b] + rng.uniform(-0.5, 0.5, 2)
                n = int(np.hypot(*(p1 - p0)) / 0.5) + 1
                f0 = 10 * int(rng.integers(0, 50))
                for j in range(n + 1):
                    s = j / n
                    x, y = p0 + s * (p1 - p0) + rng.normal(0, 0.15, 2) * (0 < j < n)
                    lines.append(f"{f0 + 10 * j}\t{pid}\t{x:.4f}\t{y:.4f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _hand_baselines(obs: np.ndarray, goals: np.ndarray) -> tuple[list[float], list[float]]:
    """CV heading and extrapolation choices transcribed with plain floats and math."""
    n = len(goals)
    if len(obs) < 2 or (obs[-1] == obs[-2]).all():
        return [1 / n] * n, [1 / n] * n
    (x, y), (px, py) = obs[-1], obs[-2]
    ux, uy = x - px, y - py
    nu = math.hypot(ux, uy)
    cos, dist = [], []
    for gx, gy in goals:
        dx, dy = gx - x, gy - y
        d = math.hypot(dx, dy)
        cos.append((dx * ux + dy * uy) / (d * nu) if d > 0 else 0.0)
        s = max(0.0, (dx * ux + dy * uy) / nu)
        dist.append(math.hypot(dx - s * ux / nu, dy - s * uy / nu))

    def hard(score: list[float]) -> list[float]:
        top = max(score)
        hits = [1.0 if v >= top - 1e-12 else 0.0 for v in score]
        return [h / sum(hits) for h in hits]

    return hard(cos), hard([-d for d in dist])


def test_baseline_rows_match_a_hand_transcription(tmp_path: Path) -> None:
    scene = _scene(tmp_path / "s.txt")
    res = evaluate_intentions(scene, models=("heading",), fractions=(0.1, 0.5, 0.9))
    rec = load_eth_ucy(scene)
    t = res.table
    checked = 0
    for i in np.flatnonzero(np.isin(t["model"], ["cv-heading", "extrapolation"])):
        pid = int(t["pedestrian"][i])
        _, xy = resample_track(rec[pid], res.dt)
        cells = res.mapping.to_cell_units(xy)
        s, g = int(t["start_region"][i]), int(t["goal_region"][i])
        cand = [r for r in range(res.regions.k) if r != s]
        obs = cells[: int(t["n_observed"][i])]
        cv, ex = _hand_baselines(obs, res.region_cells[cand].astype(float))
        p = cv if t["model"][i] == "cv-heading" else ex
        true = cand.index(g)
        top = max(p)
        ties = [q for q in p if q == top]
        assert t["p_true"][i] == pytest.approx(p[true])
        assert t["top1"][i] == pytest.approx(1 / len(ties) if p[true] == top else 0.0)
        assert t["nll"][i] == pytest.approx(-math.log(max(p[true], NLL_FLOOR)))
        hit = [1.0 if j == true else 0.0 for j in range(len(p))]
        brier = sum((a - b) ** 2 for a, b in zip(p, hit, strict=True))
        assert t["brier"][i] == pytest.approx(brier)
        checked += 1
    assert checked == 2 * 3 * res.n_evaluated
    # The same pedestrians, prefixes and candidates for every model and baseline.
    for name in ("heading", "cv-heading", "extrapolation", "uniform"):
        sel = t["model"] == name
        assert t["pedestrian"][sel].tolist() == t["pedestrian"][t["model"] == "heading"].tolist()
        assert t["n_observed"][sel].tolist() == t["n_observed"][t["model"] == "heading"].tolist()


def test_metrics_by_hand() -> None:
    p = np.array([[0.7, 0.2, 0.1], [0.0, 0.5, 0.5]])
    np.testing.assert_allclose(brier_scores(p, 0), [0.09 + 0.04 + 0.01, 1.0 + 0.25 + 0.25])
    np.testing.assert_allclose(nll_scores(p, 0), [-math.log(0.7), math.log(1e4)])
    mean_p, freq, count = reliability([0.05, 0.15, 0.95, 0.92], [0, 1, 1, 1])
    assert count.tolist() == [1, 1, 0, 0, 0, 0, 0, 0, 0, 2]
    np.testing.assert_allclose(mean_p[[0, 1, 9]], [0.05, 0.15, 0.935])
    np.testing.assert_allclose(freq[[0, 1, 9]], [0.0, 1.0, 1.0])
    ece = expected_calibration_error([0.05, 0.15, 0.95, 0.92], [0, 1, 1, 1])
    assert ece == pytest.approx((0.05 + 0.85 + 2 * 0.065) / 4)


def test_uniform_line_scores_log_n_and_one_minus_one_over_n(tmp_path: Path) -> None:
    res = evaluate_intentions(_scene(tmp_path / "s.txt"), models=("paper",), fractions=(0.5,))
    assert res.regions.k == 4  # 3 candidates per walker
    np.testing.assert_allclose(res.nll("uniform"), math.log(3))
    np.testing.assert_allclose(res.brier("uniform"), 2 / 3)
    np.testing.assert_allclose(res.accuracy("uniform"), 1 / 3)


def test_split_scores_only_the_held_out_half(tmp_path: Path) -> None:
    scene = _scene(tmp_path / "s.txt", copies=4)
    res = evaluate_intentions(scene, models=("logit",), split=True, seed=5, fractions=(0.5,))
    pids = np.array(sorted(load_eth_ucy(scene)))
    perm = np.random.default_rng(5).permutation(pids)
    train, test = set(perm[: len(perm) // 2].tolist()), set(perm[len(perm) // 2 :].tolist())
    scored = set(res.table["pedestrian"].tolist())
    assert scored <= test and not scored & train
    # Regions: k-means on the training half's end points only (recomputed here).
    rec = load_eth_ucy(scene)
    tr = sorted(train)
    starts = np.array([rec[p].xy[0] for p in tr])
    ends = np.array([rec[p].xy[-1] for p in tr])
    ref = cluster_endpoints(starts, ends, k_range=(3, 8), seed=5)
    np.testing.assert_allclose(np.sort(res.regions.centres, axis=0),
                               np.sort(ref.centres, axis=0), atol=1e-6)  # fmt: skip
    assert "training half" in res.protocol and "held-out half" in res.protocol
    assert "logit fitted on" in res.protocol
    assert len(res.fitted["logit"]["weights"]) > 0


def test_fixed_k_and_its_silhouette(tmp_path: Path) -> None:
    res = evaluate_intentions(_scene(tmp_path / "s.txt"), models=("paper",), k=5, fractions=(0.5,))
    assert res.regions.k == 5
    assert set(res.regions.silhouette) == {5}
    assert "k = 5 (fixed)" in res.protocol
    with pytest.raises(DataError, match=r"k \(--k\) must be 3 or more"):
        evaluate_intentions(_scene(tmp_path / "s.txt"), k=2)


def test_fitted_model_needs_training_data_and_fit_on_is_used(tmp_path: Path) -> None:
    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    res = evaluate_intentions(a, models=("logit",), fit_on=b, fractions=(0.2, 0.8))
    assert "leave-one-scene-out" in res.protocol and "b.txt" in res.protocol
    # Fitting on the other scene gives other weights than fitting on the scored one.
    own = evaluate_intentions(a, models=("logit",), fit_on=a, fractions=(0.2, 0.8))
    assert res.fitted["logit"]["weights"] != own.fitted["logit"]["weights"]
    # Given weights are used as they are, without any fit.
    w = [1.0] + [0.0] * (len(res.fitted["logit"]["weights"]) - 1)
    given = evaluate_intentions(a, models=("logit",), model_params={"logit": {"weights": w}})
    assert given.fitted == {}
    assert given.params["model_params"]["logit"]["weights"] == w
    out = write_evaluation(res, tmp_path / "out")
    meta = json.loads((out / "meta.json").read_text())
    assert meta["protocol"] == res.protocol and meta["fitted"] == res.fitted
    assert meta["k_silhouette"] == pytest.approx(res.regions.silhouette[res.regions.k])


def test_logit_time_is_fitted_on_the_other_scene_only(tmp_path: Path) -> None:
    from uascollab.evaluation import fit_on_recordings

    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    res = evaluate_intentions(a, models=("logit-time",), fit_on=b, fractions=(0.2, 0.8))
    fit = res.fitted["logit-time"]
    assert set(fit) == {"weights", "center", "scale", "l2"}
    # exactly what fitting on b alone gives (its own regions), nothing from a
    alone = fit_on_recordings([b], models=("logit-time",), fractions=(0.2, 0.8))["logit-time"]
    assert fit == alone


def test_cli_split_fit_on_and_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from uascollab.commands import intent_eval

    parser = argparse.ArgumentParser()
    intent_eval.register(parser.add_subparsers())
    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    args = parser.parse_args(
        ["intent-eval", str(a), "--fit-on", str(b), "--k", "4", "--out", str(tmp_path / "o")]
    )
    assert args.func(args) == 0
    out = capsys.readouterr().out
    for word in ("logit", "logit-time", "cv-heading", "extrapolation", "uniform", "NLL", "Brier",
                 "protocol:", "leave-one-scene-out", "best calibrated",
                 "best model vs best baseline"):  # fmt: skip
        assert word in out


def test_progress_is_reported_per_scored_pedestrian(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    res = evaluate_intentions(
        _scene(tmp_path / "s.txt"), models=("paper",), fractions=(0.5,),
        progress=lambda done, total: calls.append((done, total)),
    )  # fmt: skip
    n = res.n_evaluated
    assert calls == [(i, n) for i in range(1, n + 1)]


def test_best_vs_baselines_from_the_table_rows(tmp_path: Path) -> None:
    from uascollab.evaluation import best_vs_baselines

    res = evaluate_intentions(_scene(tmp_path / "s.txt"), models=("paper", "heading"),
                              fractions=(0.1, 0.9))  # fmt: skip
    t = res.table
    claims = best_vs_baselines(res)
    assert [c["fraction"] for c in claims] == [0.1, 0.9]
    for c in claims:
        at = np.isclose(t["fraction"], c["fraction"])
        acc = {m: float(np.mean(t["top1"][at & (t["model"] == m)]))
               for m in ("paper", "heading", "cv-heading", "extrapolation")}  # fmt: skip
        n = int(np.count_nonzero(at & (t["model"] == "paper")))
        best_m = max(acc["paper"], acc["heading"])
        best_b = max(acc["cv-heading"], acc["extrapolation"])
        assert c["model_accuracy"] == pytest.approx(best_m)
        assert c["baseline_accuracy"] == pytest.approx(best_b)
        wrong = min(sum(1.0 - v for v in t["top1"][at & (t["model"] == b)])
                    for b in ("cv-heading", "extrapolation"))  # fmt: skip
        assert c["baseline_misses"] == pytest.approx(wrong)
        assert c["model"].split(", ")[0] in ("paper", "heading")
        assert acc[c["model"].split(", ")[0]] == pytest.approx(best_m)
        assert c["beats"] == (best_m > best_b + 1e-12)
        # paired counts, by a loop over the pedestrians, and the exact sign test by hand
        m0 = c["model"].split(", ")[0]
        b0 = c["baseline"].split(", ")[0]
        score = {(int(p), str(m)): float(v) for p, m, v, a in
                 zip(t["pedestrian"], t["model"], t["top1"], at, strict=True) if a}  # fmt: skip
        peds = sorted({p for p, _ in score})
        better = sum(score[(p, m0)] > score[(p, b0)] for p in peds)
        worse = sum(score[(p, m0)] < score[(p, b0)] for p in peds)
        assert (c["better"], c["worse"]) == (better, worse)
        k, n_d = min(better, worse), better + worse
        p_hand = min(1.0, 2 * sum(math.comb(n_d, i) for i in range(k + 1)) / 2**n_d) if n_d else 1.0
        assert c["p_value"] == pytest.approx(p_hand)
        assert c["walkers"] == pytest.approx((best_m - best_b) * n)


# ------------------------------------------------ fitting on several recordings


def test_fit_on_several_recordings_fits_on_all_of_them_together(tmp_path: Path) -> None:
    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    c = _scene(tmp_path / "c.txt", seed=3, copies=3)
    fr = (0.2, 0.8)
    res = evaluate_intentions(a, models=("logit",), fit_on=[b, c], fractions=fr)
    # exactly the fit on b and c together (each with its own regions), nothing from a
    both = fit_on_recordings([b, c], models=("logit",), fractions=fr)["logit"]
    assert res.fitted["logit"] == both
    alone = fit_on_recordings([b], models=("logit",), fractions=fr)["logit"]
    assert res.fitted["logit"] != alone  # c's walkers changed the fit
    assert "b.txt" in res.protocol and "c.txt" in res.protocol
    assert "leave-one-scene-out" in res.protocol and "NOT held out" not in res.protocol
    assert res.params["fit_on"] == [str(b), str(c)]


def test_fitting_on_the_scored_recording_is_said_not_held_out(tmp_path: Path) -> None:
    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    copy = tmp_path / "copy-of-a.txt"
    shutil.copyfile(a, copy)  # same bytes under another name is the same recording
    for fit_on in (a, [b, a], copy):
        res = evaluate_intentions(a, models=("logit",), fit_on=fit_on, fractions=(0.5,))
        assert "NOT held out" in res.protocol
        assert "leave-one-scene-out" not in res.protocol


def test_missing_or_empty_training_recordings_are_clear_errors(tmp_path: Path) -> None:
    a = _scene(tmp_path / "a.txt", seed=1)
    with pytest.raises(DataError, match=r"nope\.txt: training recording \(--fit-on\) not found"):
        evaluate_intentions(a, models=("logit",), fit_on=[tmp_path / "nope.txt"])
    with pytest.raises(DataError, match="names no recording"):
        evaluate_intentions(a, models=("logit",), fit_on=[])
    with pytest.raises(DataError, match=r"zero: training recording .* not a regular file"):
        evaluate_intentions(a, models=("logit",), fit_on=["/dev/zero"])


def test_cli_fit_on_takes_several_files_and_exits_2_on_a_missing_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from uascollab.cli import main

    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    c = _scene(tmp_path / "c.txt", seed=3)
    out = tmp_path / "o"
    code = main(["intent-eval", str(a), "--models", "logit,ray-voronoi-near", "--k", "4",
                 "--fit-on", str(b), str(c), "--out", str(out)])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "b.txt" in text and "c.txt" in text and "ray-voronoi-near" in text
    meta = json.loads((out / "meta.json").read_text())
    assert meta["fit_on"] == [str(b), str(c)]
    bad = tmp_path / "o2"
    assert main(["intent-eval", str(a), "--models", "logit", "--fit-on",
                 str(tmp_path / "missing.txt"), "--out", str(bad)]) == 2  # fmt: skip
    assert "missing.txt" in capsys.readouterr().err
    assert not bad.exists()


# ------------------------------------------------------ leave-one-scene-out over N


def test_leave_one_out_fits_each_scene_on_all_the_others(tmp_path: Path) -> None:
    from uascollab.evaluation.loso import claim_rows, evaluate_leave_one_out

    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    c = _scene(tmp_path / "c.txt", seed=3)
    fr = (0.2, 0.8)
    res = evaluate_leave_one_out([a, b, c], models=("heading", "logit"), fractions=fr, k=4)
    assert list(res) == ["a", "b", "c"]
    for scene, others in (("a", [b, c]), ("b", [a, c]), ("c", [a, b])):
        alone = evaluate_intentions(tmp_path / f"{scene}.txt", models=("heading", "logit"),
                                    fit_on=others, fractions=fr, k=4)  # fmt: skip
        assert res[scene].fitted == alone.fitted
        np.testing.assert_array_equal(res[scene].accuracy("logit"), alone.accuracy("logit"))
        assert "NOT held out" not in res[scene].protocol
    claims = claim_rows(res)
    assert list(claims["scene"]) == ["a", "a", "b", "b", "c", "c"]
    np.testing.assert_allclose(claims["fraction"], [0.2, 0.8] * 3)
    for i, scene in enumerate(claims["scene"]):
        j = i % 2
        best = max(res[scene].accuracy(m)[j] for m in ("heading", "logit"))
        base = max(res[scene].accuracy(m)[j] for m in ("cv-heading", "extrapolation"))
        assert claims["model_accuracy"][i] == pytest.approx(best)
        assert claims["beats"][i] == (best > base + 1e-12)


def test_leave_one_out_loads_and_featurises_each_recording_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uascollab.evaluation import intentions
    from uascollab.evaluation.loso import evaluate_leave_one_out

    files = [_scene(tmp_path / f"{n}.txt", seed=s) for n, s in (("a", 1), ("b", 2), ("c", 3))]
    loads: list[str] = []
    featurised: list[tuple[tuple[str, ...], int]] = []
    real_load, real_samples = intentions._load_scene, intentions._leg_samples

    def counting_load(path: Path, *a: Any, **k: Any) -> Any:
        loads.append(Path(path).name)
        return real_load(path, *a, **k)

    def counting_samples(names: Any, grid: Any, legs: Any, fractions: Any) -> Any:
        featurised.append((tuple(names), len(legs)))
        return real_samples(names, grid, legs, fractions)

    monkeypatch.setattr(intentions, "_load_scene", counting_load)
    monkeypatch.setattr(intentions, "_leg_samples", counting_samples)
    models = ("logit", "logit-time")
    res = evaluate_leave_one_out(files, models=models, fractions=(0.3, 0.7), k=4)
    assert sorted(loads) == ["a.txt", "b.txt", "c.txt"]  # not 3 x 3
    # each recording once, for both fitted models together (their features are shared)
    assert len(featurised) == 3 and all(n == models for n, _ in featurised)
    monkeypatch.setattr(intentions, "_leg_samples", real_samples)
    for f in files:  # the same numbers without the cache, logit-time's groups included
        alone = evaluate_intentions(f, models=models, fit_on=[g for g in files if g != f],
                                    fractions=(0.3, 0.7), k=4)  # fmt: skip
        assert res[f.stem].fitted == alone.fitted
    # A recording changed between calls is loaded again (size and time are in the key).
    cache: intentions.RecordingCache = {}
    loads.clear()
    evaluate_intentions(files[0], models=("heading",), k=4, cache=cache)
    evaluate_intentions(files[0], models=("heading",), k=4, cache=cache)
    assert loads == ["a.txt"]
    _scene(files[0], seed=9, copies=3)
    changed = evaluate_intentions(files[0], models=("heading",), k=4, cache=cache)
    assert loads == ["a.txt", "a.txt"]
    fresh = evaluate_intentions(files[0], models=("heading",), k=4)
    assert changed.n_evaluated == fresh.n_evaluated


def test_fitting_both_logits_featurises_each_training_walker_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--fit-on`` with ``logit`` and ``logit-time`` (and ``split``): the training
    walkers' features are computed once each, not once per fitted model (logit-time's
    are logit's and the lateness), and the fit is the one of each model alone."""
    from uascollab.evaluation import intentions
    from uascollab.perception import logit

    train, scored = _scene(tmp_path / "train.txt", seed=4), _scene(tmp_path / "s.txt", seed=5)
    computed: list[bytes] = []
    real = logit._features_with_late

    def counting(grid: Any, track: Any, origin: Any, goals: Any, *a: Any) -> Any:
        computed.append(track.tobytes() + origin.tobytes() + goals.tobytes())
        return real(grid, track, origin, goals, *a)

    monkeypatch.setattr(logit, "_features_with_late", counting)
    models = ("logit", "logit-time")
    both = evaluate_intentions(scored, models=models, fit_on=train, fractions=(0.5,), k=4)
    n_train = len(intentions._recording(train, None, 0.5, 0.4, 5, 2, (4, 4), 0).legs)
    assert len(computed) == n_train + both.n_evaluated  # training once, then scoring once
    assert len(set(computed)) == len(computed)
    computed.clear()
    split = evaluate_intentions(scored, models=models, split=True, fractions=(0.5,), k=4)
    assert len(set(computed)) == len(computed) > split.n_evaluated  # the halves, once each
    monkeypatch.setattr(logit, "_features_with_late", real)
    for name in models:
        alone = evaluate_intentions(scored, models=(name,), fit_on=train, fractions=(0.5,), k=4)
        assert alone.fitted[name] == both.fitted[name]
        alone = evaluate_intentions(scored, models=(name,), split=True, fractions=(0.5,), k=4)
        assert alone.fitted[name] == split.fitted[name]


def _loso_cli(tmp_path: Path) -> tuple[Path, Path, Path]:
    """Two synthetic recordings a, b and an ``intent-loso`` run over them (out folder)."""
    from uascollab.cli import main

    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    out = tmp_path / "loso"
    assert main(["intent-loso", str(a), str(b), "--models", "heading,logit", "--k", "4",
                 "--out", str(out)]) == 0  # fmt: skip
    return a, b, out
    return a, b, out


def test_cli_intent_loso_writes_claims_and_refuses_bad_sets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from uascollab.cli import main

    a, b, out = _loso_cli(tmp_path)
    text = capsys.readouterr().out
    assert "the claim holds in" in text and "sign test" in text
    assert (out / "a" / "summary.csv").is_file() and (out / "b" / "meta.json").is_file()
    rows = (out / "claims.csv").read_text().splitlines()
    assert rows[0].split(",")[:3] == ['"scene"', '"n"', '"fraction"']
    assert len(rows) == 1 + 2 * 9
    sub = tmp_path / "sub"
    sub.mkdir()
    twin = sub / "a.txt"
    shutil.copyfile(b, twin)
    bcopy = shutil.copyfile(b, tmp_path / "b-copy.txt")
    for bad, why in (([a], "2 or more recordings"), ([a, twin], "two recordings named 'a'"),
                     ([a, tmp_path / "gone.txt"], "gone.txt"),
                     ([a, tmp_path / "a.txt"], "same recording"),
                     ([b, bcopy], "same recording")):  # fmt: skip
        target = tmp_path / "bad"
        code = main(["intent-loso", *map(str, bad), "--out", str(target)])
        assert code == 2, why
        err = capsys.readouterr().err
        assert why in err
        if why == "2 or more recordings":  # names what it was given and found
            assert f"from {a}" in err and f"(found: {a})" in err
        assert not target.exists()


def test_claims_figure_shows_the_claims_and_the_softened_nll_margins(tmp_path: Path) -> None:
    from matplotlib.patches import Rectangle

    from uascollab.evaluation.loso import claim_rows, evaluate_leave_one_out, plot_claims

    a, b, out = _loso_cli(tmp_path)
    assert (out / "claims.png").stat().st_size > 10_000
    res = evaluate_leave_one_out([a, b], models=("heading", "logit"), k=4)
    fig = plot_claims(res)
    rows_csv = (out / "claims.csv").read_text().splitlines()
    assert rows_csv[0].endswith('"nll_model","nll_baseline","baseline_eps"')
    top1, nll = (ax.images[0].get_array() for ax in fig.axes[:2])
    claims = claim_rows(res)
    np.testing.assert_allclose(np.asarray(top1).ravel(), claims["walkers"])
    eps_grid = np.linspace(0.0, 1.0, 20001)
    for i, scene in enumerate(("a", "b")):  # NLL margins from the CLI's csv files, by hand
        with open(out / scene / "summary.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        with open(out / scene / "intentions.csv", newline="") as fh:
            walkers = list(csv.DictReader(fh))
        for j, f in enumerate(sorted({float(r["fraction"]) for r in rows})):
            at = {r["model"]: float(r["nll"]) for r in rows if float(r["fraction"]) == f}
            soft = []
            for base in ("cv-heading", "extrapolation"):  # softened by a grid over eps
                w = [r for r in walkers if r["model"] == base and float(r["fraction"]) == f]
                p = np.array([float(r["p_true"]) for r in w])[:, None]
                n = np.array([float(r["n_goals"]) for r in w])[:, None]
                mix = (1 - eps_grid) * p + eps_grid / n
                soft.append(np.min(np.mean(-np.log(np.maximum(mix, 1e-4)), axis=0)))
            want = min(soft) - min(at["heading"], at["logit"])
            assert float(np.asarray(nll)[i, j]) == pytest.approx(want, abs=1e-6)
            assert claims["nll_baseline"][i * 9 + j] == pytest.approx(min(soft), abs=1e-6)
    outlined = [p for p in fig.axes[0].patches if isinstance(p, Rectangle)]
    assert len(outlined) == int(np.count_nonzero(~claims["beats"]))
    assert f"holds in {int(np.count_nonzero(claims['beats']))} of 18" in fig.texts[0].get_text()
    labels = [float(t.get_text().rstrip("*")) for t in fig.axes[0].texts]
    np.testing.assert_allclose(labels, claims["walkers"], atol=0.051)  # -0.5 is not "-0"
    texts_inside(fig)


def test_docs_tables_script_reads_the_numbers_of_the_folders(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib.util

    from uascollab.cli import main

    a = _scene(tmp_path / "a.txt", seed=1)
    b = _scene(tmp_path / "b.txt", seed=2)
    out = tmp_path / "loso"
    assert main(["intent-loso", str(a), str(b), "--models", "heading,logit", "--k", "4",
                 "--out", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    path = Path(__file__).resolve().parents[2] / "docs" / "intent_eval_tables.py"
    spec = importlib.util.spec_from_file_location("intent_eval_tables", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main([str(out)]) == 0
    text = capsys.readouterr().out
    with (out / "claims.csv").open(newline="") as fh:
        claims = list(csv.DictReader(fh))
    wanted = [r for r in claims if r["fraction"] in ("0.1", "0.5", "0.9")]
    assert len(wanted) == 6
    for r in wanted:  # every selected claim row appears with its numbers
        line = next(x for x in text.splitlines()
                    if x.startswith(f"| {r['scene']} | {100 * float(r['fraction']):.0f}% |"))
        assert f"{r['model']} {float(r['model_accuracy']):.3f}" in line
        assert f"{r['baseline']} {float(r['baseline_accuracy']):.3f}" in line
        assert f"{r['better']} / {r['worse']}" in line
    with (out / "a" / "summary.csv").open(newline="") as fh:
        row = next(csv.DictReader(fh))
    assert f"| {row['model']} | {float(row['accuracy']):.3f} |" in text
    # its own recomputation from intentions.csv agrees with claims.csv (two implementations)
    again = mod.folder_claims(out / "a")
    mine = [r for r in claims if r["scene"] == "a"]
    assert len(again) == len(mine) == 9
    for x, y in zip(again, mine, strict=True):
        assert (x["model"], x["baseline"], x["better"], x["worse"]) == (
            y["model"], y["baseline"], y["better"], y["worse"])
        assert float(x["p_value"]) == pytest.approx(float(y["p_value"]))
        assert float(x["baseline_misses"]) == pytest.approx(float(y["baseline_misses"]))
        assert x["beats"].lower() == y["beats"].lower()
    assert mod.main([str(tmp_path / "a.txt")]) == 2


# ------------------------------------------- built-in weights on held-out recordings


def test_builtin_weights_are_used_only_where_they_are_held_out(tmp_path: Path) -> None:
    from _pedestrian_data import pedestrian_data

    from uascollab.evaluation import builtin_weights_apply
    from uascollab.perception.logit import DEFAULT_TRAINING, DEFAULT_WEIGHTS

    a = _scene(tmp_path / "a.txt", seed=1)
    assert builtin_weights_apply(a)
    fr = (0.2, 0.8)
    res = evaluate_intentions(a, models=("logit", "logit-time"), fractions=fr)
    assert res.fitted == {} and "built-in weights" in res.protocol
    assert res.params["builtin_weights"] == ["logit", "logit-time"]
    # exactly the model with its default weights given explicitly
    given = evaluate_intentions(a, models=("logit",), fractions=fr,
                                model_params={"logit": {"weights": list(DEFAULT_WEIGHTS)}})
    np.testing.assert_array_equal(res.accuracy("logit"), given.accuracy("logit"))
    # refused on the recordings they were fitted on, under any name
    data = pedestrian_data()
    hotel = data / "biwi_hotel.txt"
    if not hotel.is_file():
        pytest.skip(f"shared recordings not found at {data}")
    assert hashlib_sha256(hotel) == DEFAULT_TRAINING["biwi_hotel.txt"]["sha256"]
    renamed = shutil.copyfile(hotel, tmp_path / "renamed.txt")
    # a re-formatted copy (other number format, lines in reverse order): other bytes,
    # same content
    lines = [ln.split() for ln in hotel.read_text().splitlines() if ln.strip()]
    reformatted = tmp_path / "reformatted.txt"
    reformatted.write_text("".join(f"{float(f):.1f}\t{float(p):.1f}\t{float(x):.4f}\t"
                                   f"{float(y):.4f}\n" for f, p, x, y in reversed(lines)))
    assert hashlib_sha256(reformatted) != hashlib_sha256(hotel)
    for path in (hotel, renamed, reformatted):
        assert not builtin_weights_apply(path)
        with pytest.raises(DataError, match="built-in weights were fitted on"):
            evaluate_intentions(path, models=("logit",), fractions=(0.5,))
    assert not builtin_weights_apply(tmp_path / "missing.txt")


def hashlib_sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_cli_default_models_include_the_logits_only_when_honest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from _pedestrian_data import pedestrian_data

    from uascollab.cli import main

    a = _scene(tmp_path / "a.txt", seed=1)
    assert main(["intent-eval", str(a), "--k", "4", "--out", str(tmp_path / "o1")]) == 0
    text = capsys.readouterr().out
    assert "logit-time" in text and "built-in weights" in text
    hotel = pedestrian_data() / "biwi_hotel.txt"
    if not hotel.is_file():
        pytest.skip("shared recordings not found")
    copy = shutil.copyfile(hotel, tmp_path / "h.txt")
    assert main(["intent-eval", str(copy), "--out", str(tmp_path / "o2")]) == 0
    text = capsys.readouterr().out
    assert "parameters: none fitted" in text and "logit" not in text.split("protocol:")[0]


def test_intent_loso_takes_a_folder_of_recordings(tmp_path: Path) -> None:
    from uascollab.evaluation.loso import check_scenes

    folder = tmp_path / "recordings"
    folder.mkdir()
    b = _scene(folder / "b.txt", seed=2)
    a = _scene(folder / "a.txt", seed=1)
    (folder / "notes.md").write_text("not a recording")
    assert check_scenes([folder]) == [a, b]
    c = _scene(tmp_path / "c.txt", seed=3)
    assert check_scenes([folder, c]) == [a, b, c]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DataError, match="holds no recording"):
        check_scenes([empty, c])



def test_best_uniform_mixture_matches_a_grid_search_and_its_ends() -> None:
    from uascollab.evaluation import best_uniform_mixture

    rng = np.random.default_rng(4)
    grid = np.linspace(0.0, 1.0, 100001)
    for _ in range(20):
        m = int(rng.integers(1, 40))
        p = rng.choice([0.0, 0.5, 1.0], size=m, p=[0.3, 0.1, 0.6])
        n = rng.integers(2, 5, size=m).astype(float)
        eps, nll = best_uniform_mixture(p, n)
        curve = np.mean(-np.log(np.maximum((1 - grid)[None] * p[:, None] + grid / n[:, None],
                                           1e-4)), axis=0)  # fmt: skip
        assert nll == pytest.approx(curve.min(), abs=1e-7)
        assert 0.0 <= eps <= 1.0
    assert best_uniform_mixture([1.0, 1.0], [3, 3]) == (0.0, pytest.approx(0.0))  # never wrong
    eps, nll = best_uniform_mixture([0.0, 0.0], [4, 4])  # always wrong: all uniform
    assert eps == 1.0 and nll == pytest.approx(np.log(4))
    eps, nll = best_uniform_mixture([1.0, 0.0], [2, 2])  # (1-e)+e/2 and e/2: e* = 1
    assert eps == pytest.approx(1.0, abs=1e-6) and nll == pytest.approx(np.log(2), abs=1e-9)
    with pytest.raises(DataError):
        best_uniform_mixture([1.2], [2])
    with pytest.raises(DataError):
        best_uniform_mixture([], [])


def test_claims_caption_names_the_cells_no_model_can_win(tmp_path: Path) -> None:
    """A cell lost with the best baseline right on every walker is named as such; a cell
    lost with room left is not; the docs' table marks the first."""
    import importlib.util

    from uascollab.commands.intent_eval import claims_table

    claims = {
        "scene": np.array(["a", "a", "b"], dtype=object), "fraction": np.array([0.5, 0.9, 0.9]),
        "model": np.array(["m"] * 3, dtype=object), "model_accuracy": np.array([0.9, 1.0, 0.8]),
        "baseline": np.array(["cv-heading"] * 3, dtype=object),
        "baseline_accuracy": np.array([0.8, 1.0, 0.9]), "beats": np.array([True, False, False]),
        "walkers": np.array([2.0, 0.0, -2.0]), "better": np.array([2, 0, 0]),
        "worse": np.array([0, 0, 2]), "baseline_misses": np.array([4.0, 0.0, 2.0]),
        "p_value": np.array([0.5, 1.0, 0.5]), "nll_model": np.array([0.1, 0.1, 0.1]),
        "nll_baseline": np.array([0.2, 0.2, 0.2]), "n": np.array([20, 20, 20]),
    }  # fmt: skip
    caption = str(claims_table(claims).caption)
    assert "holds in 1 of 3 cells" in caption
    assert "1 of the other cells cannot be won" in caption and caption.endswith(": a 90%")
    path = Path(__file__).resolve().parents[2] / "docs" / "intent_eval_tables.py"
    spec = importlib.util.spec_from_file_location("intent_eval_tables", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cols = ["scene", "n", "fraction", "model", "model_accuracy", "baseline",
            "baseline_accuracy", "beats", "walkers", "better", "worse", "baseline_misses",
            "p_value"]  # fmt: skip
    with (tmp_path / "claims.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i in range(3):
            w.writerow([claims[c][i] for c in cols])
    lines = mod.claim_table(tmp_path, (0.5, 0.9)).splitlines()
    assert "| yes |" in lines[2]
    assert "| **no** (baseline at 1.000) |" in lines[3]
    assert "| **no** |" in lines[4]


# ------------------------------------------------------------------ label margins


def test_label_margin_is_how_far_an_end_point_is_from_another_label() -> None:
    """Moving an end point by less than its margin, in any direction, keeps its label;
    moving it just past the margin towards the nearest bisector changes it."""
    from uascollab.evaluation.intentions import label_margins

    rng = np.random.default_rng(3)
    for _ in range(30):
        centres = rng.uniform(-5, 5, size=(int(rng.integers(2, 6)), 2))
        ends = rng.uniform(-6, 6, size=(20, 2))
        margins = label_margins(ends, centres)
        label = np.argmin(np.linalg.norm(ends[:, None] - centres[None], axis=-1), axis=1)
        for x, m, g in zip(ends, margins, label, strict=True):
            assert m >= 0.0
            ang = rng.uniform(0, 2 * np.pi, 64)
            inside = x + 0.999 * m * np.column_stack([np.cos(ang), np.sin(ang)])
            near = np.argmin(np.linalg.norm(inside[:, None] - centres[None], axis=-1), axis=1)
            assert np.all(near == g)
            # the nearest bisector, found by brute force over the other centres
            best = min((r for r in range(len(centres)) if r != g),
                       key=lambda r: abs(np.dot(x - (centres[r] + centres[g]) / 2,
                                                centres[r] - centres[g]))
                       / np.linalg.norm(centres[r] - centres[g]))  # fmt: skip
            n = (centres[best] - centres[g]) / np.linalg.norm(centres[best] - centres[g])
            past = x + 1.001 * m * n
            assert np.argmin(np.linalg.norm(centres - past, axis=1)) != g


def test_intentions_table_carries_each_walkers_label_margin(tmp_path: Path) -> None:
    from uascollab.evaluation.intentions import label_margins
    from uascollab.humans import resampled_cells

    res = evaluate_intentions(_scene(tmp_path / "s.txt"), models=("heading",),
                              fractions=(0.5, 0.9))  # fmt: skip
    t = res.table
    rec = load_eth_ucy(tmp_path / "s.txt")
    for pid in np.unique(t["pedestrian"]):
        values = t["label_margin_m"][t["pedestrian"] == pid]
        assert np.all(values == values[0])
        track = res.mapping.to_world(resampled_cells(rec, res.mapping, res.dt)[int(pid)])
        want = label_margins(track[-1:], res.regions.centres)[0]
        assert values[0] == pytest.approx(want, rel=1e-12)


def test_evaluation_figure_keeps_every_text_inside(tmp_path: Path) -> None:
    """intent_eval.png: the four panels' titles, labels and the scene title all drawn."""
    from uascollab.evaluation.output import plot_evaluation

    res = evaluate_intentions(_scene(tmp_path / "s.txt"), models=("heading", "ray-voronoi"))
    fig = plot_evaluation(res)
    assert len(fig.axes) == 4 and "s.txt" in fig.texts[0].get_text()
    texts_inside(fig)


def test_figure_label_keeps_the_start_and_the_end() -> None:
    from uascollab.labels import FIGURE_LABEL_CHARS, figure_label

    assert figure_label("biwi_hotel") == "biwi_hotel"
    name = "a_very_long_recording_file_name_from_some_lab_camera_03_session_7"
    short = figure_label(name)
    assert len(short) == FIGURE_LABEL_CHARS and short.startswith("a_very_long_r")
    assert short.endswith("_session_7") and "…" in short
    assert figure_label("x" * FIGURE_LABEL_CHARS) == "x" * FIGURE_LABEL_CHARS


def test_claims_figure_with_long_recording_names_stays_inside(tmp_path: Path) -> None:
    """A 70-character recording name as a tick label pushed the constrained layout out of
    the figure: the title over the panels' titles, the name across its own row."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from uascollab.evaluation.loso import evaluate_leave_one_out, plot_claims

    long_a = tmp_path / ("a_very_long_recording_file_name_from_some_lab_camera_03_" + "a.txt")
    long_b = tmp_path / ("a_very_long_recording_file_name_from_some_lab_camera_03_" + "b.txt")
    res = evaluate_leave_one_out([_scene(long_a, seed=0), _scene(long_b, seed=1)],
                                 models=("heading",), k=4)  # fmt: skip
    fig = plot_claims(res)
    texts_inside(fig)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    labels = [t for t in fig.axes[0].get_yticklabels() if t.get_text()]
    assert [t.get_text()[-5:] for t in labels] == ["_03_a", "_03_b"]
    for t in labels:
        assert t.get_window_extent(renderer).x0 >= 0, t.get_text()


def test_frames_numbered_unlike_eth_ucy_are_said(tmp_path: Path) -> None:
    """A copy numbered frame by frame read as walkers ten times faster, silently, and one
    at step 2 kept no walker with a message that did not say why (an audit)."""
    import warnings as _w

    from uascollab.humans.recordings import RecordingWarning

    def said(path: Path) -> str:
        with _w.catch_warnings(record=True) as caught:
            _w.simplefilter("always")
            try:
                evaluate_intentions(path)
                error = ""
            except DataError as exc:
                error = str(exc)
        return error + " ".join(str(w.message) for w in caught
                                if issubclass(w.category, RecordingWarning))

    eth = _scene(tmp_path / "eth.txt")
    assert "frame step" not in said(eth)  # 10 frames = 0.4 s: nothing to say
    rows = [line.split("\t") for line in eth.read_text().splitlines()]
    for name, frame, step in (("step1", lambda f: f // 10, "1"), ("step2", lambda f: f // 5, "2"),
                              ("step100", lambda f: f * 10, "100")):
        path = tmp_path / f"{name}.txt"
        path.write_text("".join(f"{frame(int(f))}\t{p}\t{x}\t{y}\n" for f, p, x, y in rows))
        assert f"a median frame step of {step} at 25 frames/s" in said(path), name
        assert "--fps" in said(path), name  # the note says how to give the rate


def test_fps_reads_another_frame_numbering_as_the_eth_ucy_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A recording numbered at step 2 frames of 5 frames/s is the same 0.4 s sampling as
    ETH/UCY's step 10 of 25 frames/s: with ``fps=5`` it scores exactly as the original,
    through the API, leave-one-scene-out and the CLI; a bad ``--fps`` exits 2 early."""
    import warnings as _w

    from uascollab.cli import main
    from uascollab.evaluation.loso import evaluate_leave_one_out
    from uascollab.humans.recordings import RecordingWarning

    eth = _scene(tmp_path / "eth.txt")
    other = _scene(tmp_path / "other.txt", seed=3)
    rows = [line.split("\t") for line in eth.read_text().splitlines()]
    step2 = tmp_path / "step2.txt"
    step2.write_text("".join(f"{int(f) // 5}\t{q}\t{x}\t{y}\n" for f, q, x, y in rows))
    other2 = tmp_path / "other2.txt"  # one rate for every recording of a run
    other2.write_text("".join(f"{int(f) // 5}\t{q}\t{x}\t{y}\n" for f, q, x, y in
                              (line.split("\t") for line in other.read_text().splitlines())))
    models = ("heading", "ray-voronoi", "logit")
    want = evaluate_intentions(eth, models=models, k=4, fit_on=other)
    with _w.catch_warnings():
        _w.simplefilter("error", RecordingWarning)  # no frame-step note at the right rate
        got = evaluate_intentions(step2, models=models, k=4, fit_on=other2, fps=5)
    for key in ("p_true", "top1", "n_observed"):
        np.testing.assert_array_equal(got.table[key], want.table[key])
    assert got.params["fps"] == 5.0 and want.params["fps"] == 25.0
    with pytest.warns(RecordingWarning, match="--fps"):  # read at 25: five times too fast
        fast = evaluate_intentions(step2, models=models, k=4, fit_on=other)
    assert len(fast.table["p_true"]) != len(want.table["p_true"]) or not np.array_equal(
        fast.table["n_observed"], want.table["n_observed"])
    for bad in (0, -1.0, float("nan"), float("inf"), 1e7, True, "5"):
        with pytest.raises(DataError, match=r"fps \(--fps\)"):
            evaluate_intentions(eth, models=models, k=4, fit_on=other, fps=bad)  # type: ignore[arg-type]
    loso = evaluate_leave_one_out([step2, other2], models=("heading",), k=4, fps=5)
    assert loso["step2"].params["fps"] == 5.0
    np.testing.assert_array_equal(
        loso["step2"].table["p_true"],
        evaluate_intentions(eth, models=("heading",), k=4, fit_on=other).table["p_true"])
    out = tmp_path / "cli"
    assert main(["intent-eval", str(step2), "--models", "heading", "--k", "4", "--fps", "5",
                 "--out", str(out)]) == 0
    assert json.loads((out / "meta.json").read_text())["fps"] == 5.0
    capsys.readouterr()
    for bad in ("0", "nan", "-5", "1e7", "x"):
        for cmd in (["intent-eval", str(step2)], ["intent-loso", str(step2), str(other)]):
            target = tmp_path / f"never-{bad}"
            assert main([*cmd, "--fps", bad, "--out", str(target)]) == 2
            assert "--fps" in capsys.readouterr().err
            assert not target.exists()
