"""Hostile inputs to the features of two sessions (2026-12-25): recordings read at a
frame rate, pm4py's ``<finalmarkings>``, the sweep journal's ``__non_finite__`` and
the portable CSV writer. Each test is one input that was mishandled before."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from uascollab.errors import SweepError
from uascollab.sweep.runner import run_sweep
from uascollab.sweep.store import read_results
from uascollab.sweep.worker import RunSpec


def metric_named_extra_metrics(spec: RunSpec) -> dict[str, Any]:
    """A run function whose metric is named as the schema's own ``extra_metrics``."""
    return {"status": "ok", "min_separation_m": 1.0, "extra_metrics": spec.seed + 10}


def test_a_metric_named_extra_metrics_keeps_the_results_readable(tmp_path: Path) -> None:
    # the part got two 'extra_metrics' columns: the sweep exited 0, then every reader
    # refused the folder ("Can't unify schema with duplicate field names")
    out = tmp_path / "sweep"
    run_sweep("paper", out, runs=2, run_fn=metric_named_extra_metrics, workers=1)
    names = pq.read_schema(next((out / "results").glob("part-*.parquet"))).names
    assert len(names) == len(set(names))
    table = read_results(out)
    assert table["metrics.extra_metrics"].to_pylist() == [10, 11]  # seeds 0 and 1


def _journal_only_sweep(tmp_path: Path, line: dict[str, Any]) -> Path:
    """A sweep folder of 2 runs whose one finished run is only in the journal."""
    out = tmp_path / "sweep"
    run_sweep("paper", out, runs=2, run_fn=metric_named_extra_metrics, workers=1)
    for part in (out / "results").glob("part-*.parquet"):
        part.unlink()
    (out / ".sweep.lock").unlink(missing_ok=True)
    (out / "journal.jsonl").write_text(json.dumps(line) + "\n", encoding="utf-8")
    return out


_ROW = {"run_index": 0, "seed": 0, "planner": "mdp", "error": None, "traceback": None,
        "wall_s": 0.1, "worker": "w", "attempts": 1, "status": "ok",
        "min_separation_m": None}


@pytest.mark.parametrize("word", [["nan"], {"a": 1}])
def test_journal_non_finite_word_of_the_wrong_type_is_refused(
    tmp_path: Path, word: object
) -> None:
    # an unhashable word was a TypeError (exit 3) in read_results, sweep and sweep-report
    out = _journal_only_sweep(tmp_path, {**_ROW, "__non_finite__": {"min_separation_m": word}})
    with pytest.raises(SweepError, match=r"journal.jsonl' line 1: field '__non_finite__' "
                                         r"gives 'min_separation_m' the value"):
        read_results(out)


def test_journal_seed_beyond_int64_is_refused_naming_the_line(tmp_path: Path) -> None:
    # passed the journal check, then "result row 0: column 'seed' needs an integer"
    # (no file, no line) on resume, and read_results typed the seed column as text
    out = _journal_only_sweep(tmp_path, {**_ROW, "seed": 2**64})
    with pytest.raises(SweepError, match=r"journal.jsonl' line 1: field 'seed' is "
                                         r"18446744073709551616, expected a 64-bit integer"):
        read_results(out)
    before = (out / "journal.jsonl").read_bytes()
    with pytest.raises(SweepError, match="line 1: field 'seed'"):
        run_sweep("paper", out, runs=2, run_fn=metric_named_extra_metrics, workers=1)
    assert (out / "journal.jsonl").read_bytes() == before


def test_journal_line_holding_extra_metrics_resumes_to_a_readable_folder(
    tmp_path: Path,
) -> None:
    # a journal line with the schema's own column made a second 'extra_metrics' column
    out = _journal_only_sweep(tmp_path, {**_ROW, "extra_metrics": '{"a": 1}',
                                         "__non_finite__": {"min_separation_m": "nan"}})
    run_sweep("paper", out, runs=2, run_fn=metric_named_extra_metrics, workers=1)
    table = read_results(out)
    assert table.num_rows == 2
    assert math.isnan(table["min_separation_m"][0].as_py())


# ------------------------------------------------------------------- recordings


def _walkers(origin: int) -> str:
    """Two walkers, frames every 10 from ``origin`` (0.4 s at 25 frames/s), 1 m/s."""
    rows = [f"{origin + 10 * k}\t{pid}\t{0.4 * k}\t{float(pid)}"
            for k in range(30) for pid in (1, 2)]
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("origin", [2**52, -(2**52), 2**53 - 400])
def test_frames_near_2_53_keep_their_time_steps(tmp_path: Path, origin: int) -> None:
    # t = frames / fps rounded 2**52 / 25 s to a multiple of 1/32 s: the 0.4 s steps
    # were 0.375 or 0.40625 s, and the resampled walk moved unevenly
    from uascollab.humans.recordings import load_eth_ucy, resample_track

    shifted = tmp_path / "shifted.txt"
    shifted.write_text(_walkers(origin), encoding="ascii")
    rec = load_eth_ucy(shifted)
    for pid in (1, 2):
        assert rec[pid].t.tolist() == [10 * k / 25 for k in range(30)]  # by hand
        _, xy = resample_track(rec[pid], 0.4)
        assert xy[:, 0] == pytest.approx([0.4 * k for k in range(30)], abs=1e-12)



@pytest.mark.parametrize("fps", [10**400, -(10**400), 10**5000],
                         ids=["1e400", "-1e400", "1e5000"])
def test_an_int_frame_rate_past_the_floats_is_a_data_error(tmp_path: Path, fps: int) -> None:
    # float(10**400) was an OverflowError out of load_eth_ucy and evaluate_intentions,
    # and 10**5000 could not even be shown (past Python's digit limit)
    from uascollab.errors import DataError
    from uascollab.humans.recordings import load_eth_ucy

    path = tmp_path / "r.txt"
    path.write_text(_walkers(0), encoding="ascii")
    with pytest.raises(DataError, match=r"fps must be a frame rate in 1e-06\.\.1e\+06"):
        load_eth_ucy(path, fps=fps)

# ------------------------------------------------------------ PNML <finalmarkings>


def _exported_net() -> str:
    """Our export of a 3-place net with final markings ``b: 2 human, c: 1 UAS`` and
    ``c: 1 human`` (totals in <finalmarkings>, the split in the uascollab block)."""
    from uascollab.petri.net import PetriNet
    from uascollab.petri.pnml import write_pnml

    net = PetriNet(["a", "b", "c"], ["t1", "t2"], [("a", "t1", 1), ("t1", "b", 1)],
                   [("b", "t2", 1), ("t2", "c", 1)], {"a": 2}, {"b": 1},
                   final_markings=[({"b": 2}, {"c": 1}), ({"c": 1}, {})])
    return write_pnml(net)


def _totals(text: str, new: str) -> str:
    start, end = text.index("<finalmarkings>"), text.index("</finalmarkings>")
    return text[:start] + new + text[end + len("</finalmarkings>"):]


_SECOND = '<marking><place idref="p2"><text>1</text></place></marking>'


@pytest.mark.parametrize(
    ("finalmarkings", "reason"),
    [
        # read as "no <finalmarkings>" although pm4py reads an empty final marking there
        ("<finalmarkings/>", "<finalmarkings> holds 0 marking(s) but the uascollab block 2"),
        # the last count was taken (pm4py: the last one above 0, so 2 then 0 read 2)
        ('<finalmarkings><marking><place idref="p1"><text>2</text></place><place idref="p2">'
         '<text>1</text></place><place idref="p1"><text>2</text></place></marking>'
         f"{_SECOND}</finalmarkings>", "place 'p1': the place is named twice in one <marking>"),
        # the first <text> was taken, pm4py takes the last
        ('<finalmarkings><marking><place idref="p1"><text>2</text><text>5</text></place>'
         f'<place idref="p2"><text>1</text></place></marking>{_SECOND}</finalmarkings>',
         "place 'p1' has 2 <text> elements"),
    ],
)
def test_ambiguous_or_empty_finalmarkings_are_refused(finalmarkings: str, reason: str) -> None:
    from uascollab.errors import PetriNetError
    from uascollab.petri.pnml_read import read_pnml_bytes

    text = _exported_net()
    assert len(read_pnml_bytes(text.encode()).final_markings) == 2  # as exported
    with pytest.raises(PetriNetError, match=re.escape(reason)):
        read_pnml_bytes(_totals(text, finalmarkings).encode())


def test_a_place_twice_in_our_final_marking_is_refused() -> None:
    from uascollab.errors import PetriNetError
    from uascollab.petri.pnml_read import read_pnml_bytes

    one = '<place idref="p2" human="0" uas="1" />'
    text = _exported_net().replace(one, one + '<place idref="p2" human="0" uas="1" />', 1)
    with pytest.raises(PetriNetError, match="named twice in one <finalMarking>"):
        read_pnml_bytes(text.encode())


# ------------------------------------------------------------- dumps_json keys


def test_dumps_json_takes_numpy_and_non_finite_keys() -> None:
    # a NumPy integer key was a TypeError, a NaN key a ValueError (allow_nan=False)
    import numpy as np

    from uascollab.jsontext import dumps_json

    ours = dumps_json({np.int64(3): 1, math.nan: 2, np.float32(1.5): 3,
                       np.float64(-math.inf): math.inf, np.bool_(True): 5})
    # the standard library's text of the same plain-Python keys (keys may be NaN there)
    assert ours == json.dumps({3: 1, math.nan: 2, 1.5: 3, -math.inf: None, True: 5})
    assert json.loads(ours, parse_constant=lambda c: pytest.fail(c)) == {
        "3": 1, "NaN": 2, "1.5": 3, "-Infinity": None, "true": 5}


def metric_with_numpy_keys(spec: RunSpec) -> dict[str, Any]:
    """A run function returning a histogram keyed by NumPy integers (np.unique)."""
    import numpy as np

    values, counts = np.unique(np.array([spec.seed, spec.seed, 7]), return_counts=True)
    return {"status": "ok", "min_separation_m": 1.0,
            "hist": dict(zip(values, counts.tolist(), strict=True))}


def test_a_metric_keyed_by_numpy_integers_is_recorded(tmp_path: Path) -> None:
    # every such run was recorded as raised ("TypeError: keys must be str, ...") by the
    # worker's own JSON text of the value, its metrics lost
    out = tmp_path / "sweep"
    run_sweep("paper", out, runs=2, run_fn=metric_with_numpy_keys, workers=1)
    table = read_results(out)
    assert table["error"].to_pylist() == [None, None]
    assert [json.loads(h) for h in table["hist"].to_pylist()] == [{"0": 2, "7": 1},
                                                                  {"1": 2, "7": 1}]


# ------------------------------------------------------------ portable CSV


def test_portable_csv_writes_dates_decimals_and_bytes_as_pyarrow(tmp_path: Path) -> None:
    # each of these columns was a TypeError ("... is not JSON serializable")
    import datetime
    import decimal

    import pyarrow as pa
    import pyarrow.csv as pcsv

    from uascollab.metadata import write_portable_csv

    table = pa.table({
        "dec": pa.array([decimal.Decimal("1.50"), None]),
        "day": pa.array([datetime.date(2020, 1, 1), None]),
        "ts": pa.array([datetime.datetime(2020, 1, 1, 12, 0, 0, 5), None]),
        "dur": pa.array([datetime.timedelta(seconds=1), None]),
        "raw": pa.array([b'a,"b', None]),
    })
    write_portable_csv(table, tmp_path / "ours.csv")
    pcsv.write_csv(table, tmp_path / "pyarrow.csv")
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "pyarrow.csv").read_bytes()


def test_portable_csv_refuses_bytes_that_are_not_text(tmp_path: Path) -> None:
    import pyarrow as pa

    from uascollab.errors import DataError
    from uascollab.metadata import write_portable_csv

    with pytest.raises(DataError, match="CSV column 'raw' holds bytes that are not UTF-8"):
        write_portable_csv(pa.table({"raw": pa.array([b"\xff"])}), tmp_path / "t.csv")
    assert not (tmp_path / "t.csv").exists()


def test_a_metric_named_non_finite_leaves_the_journal_readable(tmp_path: Path) -> None:
    # the journal line kept the metric under __non_finite__: after a kill the sweep's
    # own journal was refused ("field '__non_finite__' is 1.0") and the NaN was lost
    from uascollab.sweep.store import ResultStore
    from uascollab.sweep.worker import RunOutcome, make_row

    store = ResultStore(tmp_path / "sweep", batch_size=100)
    store.open()
    metrics = {"__non_finite__": 1.0, "tracking_rms_m": math.nan}
    store.append(make_row(RunSpec(0, 0, "mdp", "paper"),
                          RunOutcome(metrics, None, None, 0.1, "w"), 1))
    # no flush or close: the row is only in the journal, as after a kill
    row = read_results(tmp_path / "sweep").to_pylist()[0]
    assert row["metrics.__non_finite__"] == 1.0 and math.isnan(row["tracking_rms_m"])


def test_a_gap_from_a_wrong_frame_rate_names_the_rate(tmp_path: Path) -> None:
    # at fps 1e-6 a walk sampled every 10 frames has gaps of 1e7 s; the message only
    # suggested "an id used again for a later walk?" (the hostile-input audit)
    from uascollab.errors import DataError
    from uascollab.humans.recordings import check_gaps, load_eth_ucy

    path = tmp_path / "walk.txt"
    path.write_text("".join(f"{10 * k} 1 {0.5 * k} 0.0\n" for k in range(4)))
    track = load_eth_ucy(path, fps=1e-6)[1]
    with pytest.raises(DataError) as info:
        check_gaps(track, path)
    text = str(info.value)
    assert "is not seen for 1e+07 s, between frames 0 and 10" in text  # 10 / 1e-6 s
    assert "10 frames read at 1e-06 frames/s" in text and "--fps" in text
    check_gaps(load_eth_ucy(path, fps=25.0)[1], path)  # 0.4 s steps: no gap
