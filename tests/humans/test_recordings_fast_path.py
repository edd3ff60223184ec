"""The bulk parser of ETH/UCY files against the line-by-line one it short-cuts.

``load_eth_ucy`` reads a plain, well-formed text in bulk (``_fast_rows``) and everything
else line by line (``_checked_rows``), which names the line and field of a problem. On
every text both must give the same tracks, or the same error.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import DataError
from uascollab.humans import load_eth_ucy
from uascollab.humans import recordings as recordings_module

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"

integers = st.one_of(
    st.integers(-50, 50).map(str),
    st.sampled_from(["+3", "-0", "007", "1e3", "2E1", "1.", "4.0", "5e-0", "10.0e1",
                     str(2**53 - 1), str(2**53), str(2**53 + 1), "-" + str(2**53 + 1),
                     "1.5", "1e400", "nan", "inf", "1_000", "0x10", "\uff13"]),
)  # fmt: skip
reals = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False).map(repr),
    st.floats(-1e6, 1e6, allow_nan=False).map(lambda v: f"{v:.17e}"),
    st.sampled_from([".5", "-.25", "3.", "+1e-3", "1E+2", "12345678901234567890.5",
                     "0.1000000000000000055511151231257827", "nan", "-inf", "1e999", "1,5",
                     "", "x"]),
)  # fmt: skip
separators = st.sampled_from([" ", "\t", "  ", " \t ", "\x0b", "\xa0"])
line_ends = st.sampled_from(["\n", "\r\n", "\r", "\x1c", "\x85", "\u2028"])


@st.composite
def lines(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["row"] * 6 + ["comment", "blank", "short", "long"]))
    if kind == "comment":
        return draw(st.sampled_from(["#", "  # c", "#1 2 3 4", "# é"]))
    if kind == "blank":
        return draw(st.sampled_from(["", "  ", "\t"]))
    tokens = [draw(integers), draw(integers), draw(reals), draw(reals)]
    if kind == "short":
        tokens = tokens[:3]
    if kind == "long":
        tokens.append("1")
    sep = draw(separators)
    return draw(st.sampled_from(["", " "])) + sep.join(tokens) + draw(st.sampled_from(["", " "]))


@st.composite
def texts(draw: st.DrawFn) -> str:
    body = draw(st.lists(lines(), min_size=0, max_size=12))
    if body and draw(st.booleans()):  # the same pedestrian twice in a frame
        body.append(body[draw(st.integers(0, len(body) - 1))])
    end = draw(line_ends) if draw(st.integers(0, 9)) == 0 else "\n"
    return end.join(body) + draw(st.sampled_from(["", "\n"]))


def _load(text: str, fast: bool) -> object:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.txt"
        path.write_text(text, encoding="utf-8")
        saved = recordings_module._fast_rows
        if not fast:
            recordings_module._fast_rows = lambda text: None  # type: ignore[assignment]
        try:
            rec = load_eth_ucy(path)
        except DataError as exc:
            return ("error", str(exc).replace(str(path), "FILE"))
        finally:
            recordings_module._fast_rows = saved
    return {pid: (tr.frames.tolist(), tr.xy.tolist()) for pid, tr in rec.items()}


@settings(max_examples=400, deadline=None)
@given(texts())
def test_bulk_and_line_by_line_agree(text: str) -> None:
    assert _load(text, fast=True) == _load(text, fast=False)


def test_a_plain_recording_takes_the_bulk_path() -> None:
    text = "0 1 1.5 2.5\n0 2 -1 3e-1\n# comment\n\n10\t1\t1.75\t2.5\r\n10 2 -0.5 .25\n"
    fast = recordings_module._fast_rows(text)
    assert fast is not None
    frames, pids, xy = fast
    assert frames.tolist() == [0, 10, 0, 10] and pids.tolist() == [1, 1, 2, 2]
    assert xy.tolist() == [[1.5, 2.5], [1.75, 2.5], [-1.0, 0.3], [-0.5, 0.25]]


@pytest.mark.parametrize("bad", ["0 1 nan 2\n", "0 1 1e999 2\n", "0.5 1 1 2\n",
                                 f"{2**53} 1 1 2\n", "0 1 1 2\n0 1 3 4\n", "0 1 1\n",
                                 "0 1 1 2 # c\n", "0\x0b1 1 2\n", "# only\n", ""])
def test_anything_doubtful_goes_line_by_line(bad: str) -> None:
    assert recordings_module._fast_rows(bad) is None


@pytest.mark.skipif(not (DATA / "crowds_zara01.txt").is_file(), reason="no shared data")
@pytest.mark.parametrize("name", ["biwi_hotel.txt", "crowds_zara01.txt"])
def test_the_shared_recordings_read_the_same_both_ways(name: str) -> None:
    text = (DATA / name).read_text()
    assert recordings_module._fast_rows(text) is not None
    assert _load(text, fast=True) == _load(text, fast=False)


def test_a_long_malformed_line_fails_in_linear_time() -> None:
    """The row pattern matches digits one way only: with the ambiguous
    ``[0-9]+\\.?[0-9]*`` these lines take quadratic time (1.7 s at 8,000 digits, some 40
    minutes at this length)."""
    for text in ("1" * 300_000, "1 1 1 " + " " * 300_000 + "x", "1\t1\t1\t" + "1" * 300_000 + "x"):
        assert recordings_module._fast_rows(text) is None


@pytest.mark.parametrize("brk", ["\x0c", "\x85", "\u2028", "\x1c", "\x0b"])
def test_a_comment_holding_another_line_break_stays_one_comment(brk: str) -> None:
    """``str.splitlines`` broke a comment at a form feed, U+0085 or U+2028: a valid file
    was refused and a real error reported on the wrong line (an audit)."""
    text = f"# made by a tool{brk}version 2\n0 1 0.0 0.0\n10 1 0.5 0.5\n"
    rec = _load(text, fast=False)
    assert rec == {1: ([0, 10], [[0.0, 0.0], [0.5, 0.5]])}
    bad = f"# a{brk}b\n0 1 0.0 0.0\n10 1 0.5\n"
    assert _load(bad, fast=False) == ("error", "FILE:3: expected 4 fields 'frame id x y', got 3")


@pytest.mark.parametrize("sep", ["\xa0", "\x0c", "\u2003"])
def test_fields_are_separated_by_spaces_and_tabs_only(sep: str) -> None:
    """A no-break space between fields was accepted although the files are ASCII."""
    got = _load(f"0{sep}1 0.0 0.0\n", fast=True)
    assert isinstance(got, tuple) and got[0] == "error" and "FILE:1:" in got[1]
