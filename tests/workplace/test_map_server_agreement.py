"""The ROS map reader against ``map_server``'s rules on what other tools write.

Findings of running real ROS map files (navigation2, turtlebot3, husky, tiago, aws
worlds) and Moving AI files through the reader, each reproduced here on a tiny image
written by the test. Expected values are worked out by hand from ``map_server``'s
rules (ROS 1 ``image_loader.cpp`` and nav2 ``map_io.cpp``): the brightness is the mean
of R, G, B *and alpha* in trinary mode when the image has an alpha channel; a PNG
``tRNS`` colour key is an alpha channel; raw mode rounds the value to an integer; a
resolution that went through a float32 aggregates as its decimal value.
"""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uascollab.workplace.maps import aggregate, load_grid_map, pixels_per_cell, read_ros_map

FIELDS = "origin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def _yaml(folder: Path, image: str, mode: str | None = None, resolution: str = "0.05") -> Path:
    text = f"image: {image}\nresolution: {resolution}\n{FIELDS}"
    if mode is not None:
        text += f"mode: {mode}\n"
    path = folder / "m.yaml"
    path.write_text(text)
    return path


def _row(path: Path) -> list[int]:
    """Blocked flags of a one-row map, left to right."""
    blocked = read_ros_map(path).blocked  # [ix, iy], iy = 0 the bottom row
    return [int(v) for v in blocked[:, 0]]


def test_trinary_averages_alpha_in(tmp_path: Path) -> None:
    # Grey + alpha pixels (grey, alpha): brightness (3 grey + alpha) / 4, p = (255 - b)/255
    #   (254, 255): 254.25 -> p 0.003 free;  (254, 0): 190.5 -> p 0.253 unknown (blocked);
    #   (205, 255): 217.5 -> p 0.147 free;   (0, 255): 63.75 -> p 0.75 occupied.
    pixels = np.array([[[254, 255], [254, 0], [205, 255], [0, 255]]], dtype=np.uint8)
    Image.fromarray(pixels, mode="LA").save(tmp_path / "m.png")
    assert _row(_yaml(tmp_path, "m.png")) == [0, 1, 0, 1]
    # The same pixels as RGBA (R = G = B = grey) read the same.
    rgba = np.concatenate([np.repeat(pixels[..., :1], 3, axis=2), pixels[..., 1:]], axis=2)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "m.png")
    assert _row(_yaml(tmp_path, "m.png")) == [0, 1, 0, 1]
    # Without an alpha channel 205 is p = 0.196, not below free_thresh: blocked.
    Image.fromarray(pixels[..., 0], mode="L").save(tmp_path / "m.png")
    assert _row(_yaml(tmp_path, "m.png")) == [0, 0, 1, 1]


@pytest.mark.parametrize("colour", ["L", "RGB"])
def test_trns_colour_key_is_transparency(tmp_path: Path, colour: str) -> None:
    grey = np.array([[254, 254, 0, 205]], dtype=np.uint8)
    img = Image.fromarray(grey, mode="L")
    key: int | tuple[int, int, int] = 254
    if colour == "RGB":
        img, key = img.convert("RGB"), (254, 254, 254)
    img.save(tmp_path / "m.png", transparency=key)
    with Image.open(tmp_path / "m.png") as check:  # the file really carries the key
        assert "transparency" in check.info
    # scale: any pixel with alpha < 255 is unknown, so the two keyed pixels are blocked.
    assert _row(_yaml(tmp_path, "m.png", mode="scale")) == [1, 1, 1, 1]
    # trinary: keyed 254 -> (3 * 254 + 0) / 4 = 190.5, unknown; 205 opaque -> 217.5, free.
    assert _row(_yaml(tmp_path, "m.png")) == [1, 1, 1, 0]


def _grey16_png(samples: list[int], key: int | None = None) -> bytes:
    """A one-row 16-bit grey PNG, written byte by byte (Pillow 10.0 cannot save a
    16-bit image with a ``transparency`` key: 'cannot use transparency for this mode')."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body)))

    row = b"\x00" + b"".join(struct.pack(">H", v) for v in samples)
    trns = b"" if key is None else chunk(b"tRNS", struct.pack(">H", key))
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", len(samples), 1, 16, 0, 0, 0, 0))
            + trns + chunk(b"IDAT", zlib.compress(row)) + chunk(b"IEND", b""))


def test_sixteen_bit_grey_trns_key(tmp_path: Path) -> None:
    grey = [65535, 65535, 0, 65000]
    (tmp_path / "m.png").write_bytes(_grey16_png(grey, key=65535))
    # 65000 -> 252.9 of 255, p = 0.008 free; the keyed 65535 pixels are transparent:
    # unknown in scale mode, (3 * 255 + 0) / 4 = 191.25 (p = 0.25, unknown) in trinary.
    assert _row(_yaml(tmp_path, "m.png", mode="scale")) == [1, 1, 1, 0]
    assert _row(_yaml(tmp_path, "m.png")) == [1, 1, 1, 0]
    (tmp_path / "m.png").write_bytes(_grey16_png(grey))  # no key: white is free
    assert _row(_yaml(tmp_path, "m.png", mode="scale")) == [0, 0, 1, 0]


def test_palette_without_transparency_has_no_alpha(tmp_path: Path) -> None:
    grey = np.array([[254, 205, 0]], dtype=np.uint8)
    Image.fromarray(grey, mode="L").convert("P").save(tmp_path / "m.png")
    # no alpha channel: 205 is p = 0.196, not free (as the grey image)
    assert _row(_yaml(tmp_path, "m.png")) == [0, 1, 1]


def test_raw_mode_rounds_sixteen_bit_values(tmp_path: Path) -> None:
    # 5024 / 65535 * 255 = 19.55 -> 20 (nav2's std::round): 0.20 is not below 0.196.
    (tmp_path / "m.pgm").write_text("P2\n3 1\n65535\n0 5024 25700\n")
    assert _row(_yaml(tmp_path, "m.pgm", mode="raw")) == [0, 1, 1]
    # 8-bit values are integers already: 19 -> 0.19 free, 20 -> 0.20 not.
    (tmp_path / "m.pgm").write_text("P2\n3 1\n255\n19 20 101\n")
    assert _row(_yaml(tmp_path, "m.pgm", mode="raw")) == [0, 1, 1]


def test_a_float32_resolution_aggregates_as_its_decimal_value(tmp_path: Path) -> None:
    rows = ["255 255 255 255"] * 4
    rows[0] = "0 255 255 255"  # image row 0 (top), column 0: the top-left pixel blocked
    (tmp_path / "m.pgm").write_text("P2\n4 4\n255\n" + "\n".join(rows) + "\n")
    f32 = repr(float(np.float32(0.05)))
    assert f32 == "0.05000000074505806"
    for res in ("0.05", f32):
        grid = load_grid_map(_yaml(tmp_path, "m.pgm", resolution=res), cell_size=0.1)
        assert grid.shape == (2, 2) and int(grid.blocked.sum()) == 1 and grid.blocked[0, 1]
    # a cell size a hair below the resolution is the resolution: 4 x 4 cells, 1 blocked
    grid = load_grid_map(_yaml(tmp_path, "m.pgm"), cell_size=0.049999999999)
    assert grid.shape == (4, 4) and int(grid.blocked.sum()) == 1


def test_pixels_per_cell_snaps_only_near_whole_numbers() -> None:
    assert pixels_per_cell(0.1, float(np.float32(0.05))) == 2.0
    assert pixels_per_cell(0.125, 0.05) == 2.5
    assert pixels_per_cell(0.1001, 0.05) == pytest.approx(2.002)
    b = np.zeros((6, 6), dtype=bool)
    b[5, 5] = True
    # 2.0000001 pixels per cell is 2: 3 x 3 cells, only the corner blocked
    cells = aggregate(b, 2.0000001)
    assert cells.shape == (3, 3) and cells.sum() == 1 and cells[2, 2]


def test_map_show_into_a_closed_pipe_is_not_an_internal_error(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_text("P2\n4 1\n255\n254 254 0 205\n")
    yaml_path = _yaml(tmp_path, "m.pgm")
    cmd = [sys.executable, "-m", "uascollab", "map", "show", str(yaml_path), "-o",
           str(tmp_path / "o.png"), "--force"]  # fmt: skip (three times: replaced)
    for _ in range(3):
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()  # the reader leaves before anything is written
        err = proc.stderr.read().decode()
        code = proc.wait(timeout=120)
        assert code in (0, 141), (code, err)
        assert "internal error" not in err and "Traceback" not in err
        assert (tmp_path / "o.png").is_file()


# ------------------------------------------------------------------ Moving AI .map files
ROWS = "..@\n.T.\n"  # top row first: (0, 1), (1, 1) free, (2, 1) blocked; (1, 0) a tree


def _movingai(tmp_path: Path, text: str) -> np.ndarray:
    from uascollab.workplace.maps import read_movingai

    path = tmp_path / "m.map"
    path.write_bytes(text.encode("utf-8"))
    return np.asarray(read_movingai(path).blocked)


@pytest.mark.parametrize(
    "text",
    [
        "type octile\nheight 2\nwidth 3\nmap\n" + ROWS,
        "height 2\nwidth 3\nmap\n" + ROWS,  # no type line, as in several MAPF collections
        "\ufefftype octile\nheight 2\nwidth 3\nmap\n" + ROWS,  # a byte-order mark
        "type octile\nheight 2\nwidth 3\nmap\n..@  \n.T.\t\n",  # blanks after a row
        "type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n..@\r\n.T.\r\n",  # CRLF
    ],
    ids=["standard", "no-type", "bom", "trailing-blanks", "crlf"],
)
def test_movingai_variants_read_alike(tmp_path: Path, text: str) -> None:
    blocked = _movingai(tmp_path, text)  # [ix, iy], iy = 0 the bottom row
    expected = np.array([[False, False], [True, False], [False, True]])
    np.testing.assert_array_equal(blocked, expected)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("height 2\nheight 3\nwidth 3\nmap\n" + ROWS, "a second 'height' line"),
        ("type octile\nheight 2\nwidth 3\n" + ROWS, "line 4: expected 'type'"),
        ("type octile\nheight 2\nwidth 3\n", "'map' line that starts the rows is missing"),
        ("type hex\nheight 2\nwidth 3\nmap\n" + ROWS, "only 'octile'"),
        ("type octile\nwidth 3\nmap\n" + ROWS, "height missing"),
    ],
    ids=["repeated", "no-map-line", "header-only", "type", "no-height"],
)
def test_movingai_header_errors_name_the_line(tmp_path: Path, text: str, needle: str) -> None:
    from uascollab.workplace.maps import MapError

    with pytest.raises(MapError, match=needle):
        _movingai(tmp_path, text)
