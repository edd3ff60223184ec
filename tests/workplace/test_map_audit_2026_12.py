"""Map files: findings of an outside audit against ROS map_server and Moving AI files.

The PNGs are built here byte by byte (chunks, zlib, CRC), independently of the reader
and of Pillow, so that their bit depth, colour key and data length are exactly the
case tested.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from uascollab.workplace.map_files import MAX_PIXELS_PER_AXIS, read_map, read_movingai
from uascollab.workplace.maps import MapError, blocked_cell_source, read_ros_map


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(
        ">I", zlib.crc32(kind + body))


def _png(samples: np.ndarray, bit_depth: int, colour_type: int, *, trns: bytes | None = None,
         keep_rows: int | None = None, bad_crc: bool = False) -> bytes:
    """A PNG of ``samples`` (rows, cols[, channels]) at ``bit_depth`` (filter 0 rows)."""
    rows = samples.shape[0]
    cols = samples.shape[1]
    flat = samples.reshape(rows, -1).astype(np.int64)
    raw = b""
    for r in range(rows if keep_rows is None else keep_rows):
        if bit_depth == 16:
            line = b"".join(struct.pack(">H", int(v)) for v in flat[r])
        elif bit_depth == 8:
            line = bytes(int(v) for v in flat[r])
        else:  # pack 1/2/4-bit samples, most significant first
            per = 8 // bit_depth
            vals = list(flat[r]) + [0] * (-len(flat[r]) % per)
            line = bytes(sum(int(v) << (8 - bit_depth * (j + 1)) for j, v in
                             enumerate(vals[i:i + per])) for i in range(0, len(vals), per))
        raw += b"\x00" + line
    ihdr = struct.pack(">IIBBBBB", cols, rows, bit_depth, colour_type, 0, 0, 0)
    out = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr)
    if bad_crc:
        out = out[:-1] + bytes([out[-1] ^ 0xFF])
    if trns is not None:
        out += _chunk(b"tRNS", trns)
    return out + _chunk(b"IDAT", zlib.compress(raw)) + _chunk(b"IEND", b"")


def _ros(tmp_path: Path, png: bytes | None = None, *, pgm: bytes | None = None,
         negate: int = 0, free: float = 0.196, occupied: float = 0.65,
         mode: str = "trinary", extra: str = "") -> Path:
    name = "m.png" if png is not None else "m.pgm"
    (tmp_path / name).write_bytes(png if png is not None else pgm or b"")
    y = tmp_path / "m.yaml"
    y.write_text(f"image: {name}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: {negate}\n"
                 f"occupied_thresh: {occupied}\nfree_thresh: {free}\nmode: {mode}\n{extra}")
    return y


@pytest.mark.parametrize("bit_depth", [1, 2, 4, 8])
def test_a_grey_colour_key_is_transparent_at_every_bit_depth(tmp_path: Path,
                                                              bit_depth: int) -> None:
    """White is the tRNS key: a transparent pixel averages to 0.25 occupancy in trinary
    mode (unknown: blocked). At 1, 2 and 4 bits the key was ignored: all 12 read free."""
    top = (1 << bit_depth) - 1
    white = np.full((3, 4), top)
    y = _ros(tmp_path, _png(white, bit_depth, 0, trns=struct.pack(">H", top)))
    assert read_ros_map(y).blocked.sum() == 12
    y = _ros(tmp_path, _png(white, bit_depth, 0))  # no key: white is free
    assert read_ros_map(y).blocked.sum() == 0


def test_a_png_whose_pixel_data_ends_early_is_refused(tmp_path: Path) -> None:
    """A valid file with 1 of 3 rows of data read the 8 missing pixels as 0, free under
    negate: 1."""
    y = _ros(tmp_path, _png(np.full((3, 4), 255), 8, 0, keep_rows=1), negate=1)
    with pytest.raises(MapError, match=r"pixel data ends early, within image row 1 of 3"):
        read_ros_map(y)


@pytest.mark.parametrize(("colour_type", "channels", "kind"),
                         [(2, 3, "RGB"), (4, 2, "grey \\+ alpha"), (6, 4, "RGBA")])
def test_sixteen_bit_colour_pngs_are_refused(tmp_path: Path, colour_type: int, channels: int,
                                             kind: str) -> None:
    """Read at 8 bits (nav2 uses 16): 6554/65535 under negate: 1 read free as RGB and
    blocked as 16-bit grey."""
    y = _ros(tmp_path, _png(np.full((3, 4, channels), 6554), 16, colour_type), negate=1)
    with pytest.raises(MapError, match=f"is a 16-bit {kind} PNG"):
        read_ros_map(y)


def test_sixteen_bit_grey_reads_all_sixteen_bits(tmp_path: Path) -> None:
    """6554/65535 = 0.100006 and 6553/65535 = 0.099992 sit on either side of 0.1."""
    y = _ros(tmp_path, _png(np.array([[6554, 6553]]), 16, 0), negate=1, free=0.1,
             occupied=0.65)
    assert read_ros_map(y).blocked[:, 0].tolist() == [True, False]


def test_sixteen_bit_grey_opened_as_mode_i_reads_all_sixteen_bits(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Pillow 10.0 opens 16-bit grey as mode "I" (newer ones as "I;16"): the full scale
    was then the brightest pixel (6554), so 6553 read as 0.99985 (blocked), not 0.099992.
    Here every Pillow opens the file as mode "I"."""
    from PIL import Image

    opened = Image.open

    def open_as_i(*args: object, **kwargs: object) -> Image.Image:
        with opened(*args, **kwargs) as im:  # type: ignore[arg-type]
            return im.convert("I")

    monkeypatch.setattr(Image, "open", open_as_i)
    y = _ros(tmp_path, _png(np.array([[6554, 6553, 0]]), 16, 0), negate=1,
             free=0.1, occupied=0.65)
    # negate 1: occupancy = value / 65535: 0.100006 is not free, 0.099992 and 0 are
    assert read_ros_map(y).blocked[:, 0].tolist() == [True, False, False]


@pytest.mark.parametrize(("maxval", "value", "negate", "free"),
                         [(100, 25, 1, 0.25), (1000, 804, 0, 0.196), (255, 50, 0, 205 / 255)])
def test_a_pixel_exactly_at_the_free_threshold_is_not_free(tmp_path: Path, maxval: int,
                                                           value: int, negate: int,
                                                           free: float) -> None:
    """Free means strictly below free_thresh; scaling to 0..255 first made 25 of 100 read
    0.24999999999999997 (free)."""
    pgm = f"P2\n2 1\n{maxval}\n{value} {maxval if negate == 0 else 0}\n".encode()
    y = _ros(tmp_path, pgm=pgm, negate=negate, free=free, occupied=max(0.65, free))
    assert read_ros_map(y).blocked[:, 0].tolist() == [True, False]


def test_damaged_pngs_get_a_clear_message(tmp_path: Path) -> None:
    y = _ros(tmp_path, _png(np.full((3, 4), 255), 8, 0, bad_crc=True))
    with pytest.raises(MapError, match="the PNG chunk IHDR at byte 8 has a wrong checksum"):
        read_ros_map(y)
    y = _ros(tmp_path, _png(np.zeros((3, 0)), 8, 0))
    with pytest.raises(MapError, match="gives a 0x3 image"):
        read_ros_map(y)


def test_duplicate_keys_in_a_map_yaml_are_refused(tmp_path: Path) -> None:
    """resolution 0.05 then 5.0 was read as 5 m per pixel, silently."""
    y = _ros(tmp_path, _png(np.full((3, 4), 255), 8, 0), extra="resolution: 5.0\n")
    with pytest.raises(MapError, match=r"m\.yaml:8: resolution: duplicate key \(first given "
                                       r"at line 2"):
        read_ros_map(y)


def test_a_utf16_map_yaml_and_a_folder_as_map_are_named(tmp_path: Path) -> None:
    y = tmp_path / "u.yaml"
    y.write_bytes("image: m.png\n".encode("utf-16"))
    with pytest.raises(MapError, match=r"the map file is not UTF-8 text .*it is UTF-16 text"):
        read_ros_map(y)
    (tmp_path / "d.map").mkdir()
    with pytest.raises(MapError, match=r"d\.map: is a folder"):
        read_map(tmp_path / "d.map")


def _mai(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.map"
    p.write_text(text)
    return p


def test_moving_ai_header_and_rows(tmp_path: Path) -> None:
    ok = read_movingai(_mai(tmp_path, "TYPE OCTILE\nheight 2\nwidth 3\nmap\n.@.\n...\n"))
    assert ok.blocked.sum() == 1  # header keys and the type's value in any case
    with pytest.raises(MapError, match=r"height: expected a whole number .* '1_1'"):
        read_movingai(_mai(tmp_path, "type octile\nheight 1_1\nwidth 1\nmap\n" + ".\n" * 11))
    with pytest.raises(MapError, match=r"line 6 \(map row 2\), column 2: unknown terrain "
                                       r"'\\x0b'"):
        read_movingai(_mai(tmp_path, "type octile\nheight 2\nwidth 3\nmap\n...\n.\x0b.\n"))
    wide = MAX_PIXELS_PER_AXIS + 1
    with pytest.raises(MapError, match=f"the map is {wide}x1 characters; at most"):
        read_movingai(_mai(tmp_path, f"type octile\nheight 1\nwidth {wide}\nmap\n"
                                     + "." * wide + "\n"))


def test_moving_ai_vectorised_rows_match_the_characters(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    chars = np.array(list(".GS@OTW"))
    grid = rng.choice(chars, size=(37, 53))
    rows = ["".join(r) for r in grid]
    m = read_movingai(_mai(tmp_path, "type octile\nheight 37\nwidth 53\nmap\n"
                                     + "\n".join(rows) + "\n"))
    expected = np.isin(grid, ["@", "O", "T", "W"])  # rows top first
    assert np.array_equal(m.blocked, expected[::-1, :].T)


def test_a_blocked_cell_names_its_line_with_a_three_line_header(tmp_path: Path) -> None:
    """The line was computed for a four-line header: one too many without 'type'."""
    p = _mai(tmp_path, "height 2\nwidth 3\nmap\n...\n.@.\n")
    assert blocked_cell_source(p, None, (1, 0)) == "map m.map: line 5 (map row 2), column 2"
    p = _mai(tmp_path, "type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    assert blocked_cell_source(p, None, (1, 0)) == "map m.map: line 6 (map row 2), column 2"
