"""Markdown tables of docs/intent-eval.md, made from ``intent-eval`` / ``intent-loso`` folders.

    python docs/intent_eval_tables.py FOLDER [FOLDER ...]

A folder with ``claims.csv`` (``uascollab intent-loso``) gives the claim table and then
the model table of each recording's sub-folder; a folder with ``summary.csv``
(``uascollab intent-eval``) gives its claim table (recomputed from ``intentions.csv``)
and its model table. Nothing is typed by hand: every
number is read from those files (top-1, NLL and Brier at 10 / 50 / 90 % observed, mean
ECE over all fractions; 3 digits for top-1 so that ties show).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

FRACTIONS = (0.1, 0.5, 0.9)
BASELINES = ("cv-heading", "extrapolation", "uniform")


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def model_table(folder: Path) -> str:
    """The per-model table of one ``intent-eval`` folder."""
    rows = _rows(folder / "summary.csv")
    meta = json.loads((folder / "meta.json").read_text())
    models: list[str] = []
    for r in rows:
        if r["model"] not in models:
            models.append(r["model"])
    models = [m for m in models if m not in BASELINES] + [m for m in BASELINES if m in models]
    at = {(r["model"], round(float(r["fraction"]), 2)): r for r in rows}
    head = ("| model | top-1 10% | 50% | 90% | NLL 10% | 50% | 90% | Brier 10% | 50% | 90% "
            "| mean ECE |\n|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
    lines = [f"`{Path(meta['source']).name}`: {meta['protocol']}", "", head]
    for m in models:
        cells = [f"{float(at[(m, f)]['accuracy']):.3f}" for f in FRACTIONS]
        cells += [f"{float(at[(m, f)]['nll']):.2f}" for f in FRACTIONS]
        cells += [f"{float(at[(m, f)]['brier']):.3f}" for f in FRACTIONS]
        eces = [float(r["ece"]) for r in rows if r["model"] == m]
        cells.append(f"{sum(eces) / len(eces):.3f}")
        name = f"*{m}* (baseline)" if m in BASELINES else m
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def claim_table(folder: Path, fractions: tuple[float, ...] = FRACTIONS) -> str:
    """The claim table of one ``intent-loso`` folder (the fractions given)."""
    every = (_rows(folder / "claims.csv") if (folder / "claims.csv").is_file()
             else folder_claims(folder))  # fmt: skip
    rows = [r for r in every if round(float(r["fraction"]), 2) in fractions]
    lines = ["| scene | observed | best of our models | best baseline | beats | pedestrians "
             "| better / worse | sign test p |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        beats = r["beats"].lower() == "true"
        # the baseline right on every walker: nothing can beat it
        verdict = ("yes" if beats else "**no** (baseline at 1.000)"
                   if float(r["baseline_accuracy"]) >= 1.0 - 1e-12 else "**no**")
        lines.append(
            f"| {r['scene']} | {100 * float(r['fraction']):.0f}% | {r['model']} "
            f"{float(r['model_accuracy']):.3f} | {r['baseline']} "
            f"{float(r['baseline_accuracy']):.3f} | {verdict} | "
            f"{float(r['walkers']):+.1f} of {r['n']} | {r['better']} / {r['worse']} | "
            f"{float(r['p_value']):.2g} |"
        )
    n_yes = sum(r["beats"].lower() == "true" for r in rows)
    lines.append("")
    lines.append(f"The claim holds in {n_yes} of {len(rows)} cells.")
    return "\n".join(lines)


def folder_claims(folder: Path) -> list[dict[str, str]]:
    """The claim rows of one ``intent-eval`` folder, from its ``intentions.csv``.

    A second implementation of :func:`uascollab.evaluation.best_vs_baselines` (plain
    ``csv`` and :func:`math.comb`), in the columns of ``claims.csv``.
    """
    import math
    from collections import defaultdict

    score: dict[tuple[float, str], dict[int, float]] = defaultdict(dict)
    for r in _rows(folder / "intentions.csv"):
        score[(round(float(r["fraction"]), 2), r["model"])][int(r["pedestrian"])] = float(r["top1"])
    out = []
    for f in sorted({f for f, _ in score}):
        acc = {m: sum(v.values()) / len(v) for (g, m), v in score.items() if g == f}
        ours = [m for m in acc if m not in BASELINES]
        base = [m for m in acc if m in BASELINES and m != "uniform"]
        best_m, best_b = max(acc[m] for m in ours), max(acc[b] for b in base)
        m0 = next(m for m in ours if acc[m] == best_m)
        b0 = next(b for b in base if acc[b] == best_b)
        a, b = score[(f, m0)], score[(f, b0)]
        better = sum(a[p] > b[p] + 1e-12 for p in a)
        worse = sum(a[p] < b[p] - 1e-12 for p in a)
        k, n_d = min(better, worse), better + worse
        tail = sum(math.comb(n_d, i) for i in range(k + 1)) / 2**n_d
        p_value = min(1.0, 2 * tail) if n_d else 1.0
        out.append({
            "scene": Path(json.loads((folder / "meta.json").read_text())["source"]).stem,
            "n": str(len(a)), "fraction": str(f),
            "model": ", ".join(m for m in ours if acc[m] == best_m),
            "model_accuracy": str(best_m),
            "baseline": ", ".join(x for x in base if acc[x] == best_b),
            "baseline_accuracy": str(best_b), "beats": str(best_m > best_b + 1e-12),
            "walkers": str((best_m - best_b) * len(a)), "better": str(better),
            "worse": str(worse), "baseline_misses": str((1.0 - best_b) * len(a)),
            "p_value": str(p_value),
        })  # fmt: skip
    return out


def main(argv: list[str]) -> int:
    for arg in argv:
        folder = Path(arg)
        if (folder / "claims.csv").is_file():
            print(claim_table(folder), end="\n\n")
            for sub in sorted(p for p in folder.iterdir() if (p / "summary.csv").is_file()):
                print(model_table(sub), end="\n\n")
        elif (folder / "summary.csv").is_file():
            print(claim_table(folder), end="\n\n")
            print(model_table(folder), end="\n\n")
        else:
            print(f"{folder}: neither claims.csv nor summary.csv", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
