"""Regression tests of the fuzzing findings on the ROS occupancy-map input path
(``uascollab map show`` and every other user of the map reader): inputs are never
overwritten, bad input exits 2 with one short line naming the file and the field, and
images are checked from their header before they are decoded."""

from __future__ import annotations

import hashlib
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from uascollab.cli import main
from uascollab.errors import ScenarioError
from uascollab.scenario import load_embedded, load_scenario
from uascollab.scenario.loader import dump_yaml
from uascollab.workplace.map_files import MAX_PIXELS_PER_AXIS
from uascollab.workplace.maps import MapError, load_grid_map, read_ros_map

OK_FIELDS = ("resolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
             "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _grey_png(path: Path, rows: int = 10, cols: int = 20, black_row: int = 3) -> Path:
    img = np.full((rows, cols), 254, dtype=np.uint8)
    img[black_row, :] = 0
    Image.fromarray(img, mode="L").save(path)
    return path


def _map_dir(tmp_path: Path) -> Path:
    """``map.yaml`` beside ``map.png`` (the usual ROS naming), 20 x 10 with one black row."""
    d = tmp_path / "m"
    d.mkdir()
    _grey_png(d / "map.png")
    (d / "map.yaml").write_text("image: map.png\n" + OK_FIELDS)
    return d


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return (struct.pack(">I", len(body)) + kind + body
            + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))


def _png_header_only(width: int, height: int) -> bytes:
    """A tiny PNG whose IHDR claims ``width`` x ``height`` 8-bit grey pixels."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr)
            + _png_chunk(b"IDAT", zlib.compress(b"\x00" * 64)) + _png_chunk(b"IEND", b""))


# ------------------------------------------------------------------ C1: inputs kept


def test_default_output_never_overwrites_the_maps_own_image(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    d = _map_dir(tmp_path)
    monkeypatch.chdir(d)
    before = {p.name: _sha(p) for p in d.iterdir()}
    rc, _, err = _run(["map", "show", "map.yaml"], capsys)
    assert rc == 2
    assert "map.png" in err and "-o" in err and "internal error" not in err
    assert {p.name: _sha(p) for p in d.iterdir()} == before  # nothing written or changed
    with Image.open(d / "map.png") as im:
        assert im.size == (20, 10)  # still the map, not a 770 x 374 figure


@pytest.mark.parametrize("how", ["same", "dot", "yaml", "symlink", "hardlink"])
def test_an_explicit_out_that_is_an_input_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch, how: str) -> None:
    d = _map_dir(tmp_path)
    monkeypatch.chdir(d)
    out = {"same": "map.png", "dot": "./map.png", "yaml": "map.yaml",
           "symlink": "link.png", "hardlink": "hard.png"}[how]
    if how == "symlink":
        os.symlink("map.png", d / "link.png")
    if how == "hardlink":
        os.link(d / "map.png", d / "hard.png")
    before = {p.name: _sha(p) for p in d.iterdir()}
    rc, _, err = _run(["map", "show", "map.yaml", "-o", out], capsys)
    assert rc == 2 and "an input" in err and "internal error" not in err
    assert {p.name: _sha(p) for p in d.iterdir()} == before


def test_a_scenario_default_output_never_overwrites_its_map_image(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from uascollab.workplace.maps import write_ros_map

    blocked = load_embedded("warehouse").build_grid().obstacles
    write_ros_map(tmp_path / "hall.yaml", blocked, 1.0, image_format="png")
    doc = yaml.safe_load(dump_yaml(load_embedded("warehouse")))
    doc["grid"] = {"map": "hall_map.yaml"}
    (tmp_path / "hall_map.yaml").write_text((tmp_path / "hall.yaml").read_text())
    (tmp_path / "hall.yaml").unlink()
    (tmp_path / "hall.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    # scenario hall.yaml -> default output hall.png, which is the map's image
    assert yaml.safe_load((tmp_path / "hall_map.yaml").read_text())["image"] == "hall.png"
    monkeypatch.chdir(tmp_path)
    before = {p.name: _sha(p) for p in tmp_path.iterdir()}
    rc, _, err = _run(["map", "show", "hall.yaml"], capsys)
    assert rc == 2 and "map image" in err and "-o" in err
    assert {p.name: _sha(p) for p in tmp_path.iterdir()} == before
    rc, out, _ = _run(["map", "show", "hall.yaml", "-o", "drawn.png"], capsys)
    assert rc == 0 and "wrote drawn.png" in out
    with Image.open(tmp_path / "drawn.png") as im:
        assert im.format == "PNG"


# ------------------------------------------------------------ A2: the output target


@pytest.mark.parametrize("target", ["folder", "empty", "link-to-folder", "dangling",
                                    "/dev/null", "/proc/version", "/sys/x.png"])
def test_an_unusable_output_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    target: str) -> None:
    d = _map_dir(tmp_path)
    (tmp_path / "adir").mkdir()
    os.symlink("adir", tmp_path / "ldir")
    os.symlink("nowhere", tmp_path / "dang.png")
    out = {"folder": str(tmp_path / "adir"), "empty": "",
           "link-to-folder": str(tmp_path / "ldir"),
           "dangling": str(tmp_path / "dang.png")}.get(target, target)
    if target.startswith("/") and not Path(target).parent.exists():
        pytest.skip(f"{Path(target).parent} does not exist here")
    dev_before = os.stat("/dev/null").st_rdev
    before = sorted(os.listdir(tmp_path))
    rc, _, err = _run(["map", "show", str(d / "map.yaml"), "-o", out], capsys)
    assert rc == 2, err
    assert err.startswith("error: ") and "--out" in err and "internal error" not in err
    assert len(err.splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == before and os.listdir(tmp_path / "adir") == []
    assert os.stat("/dev/null").st_rdev == dev_before


def test_a_failed_write_leaves_no_half_written_png(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    import uascollab.report.figures as figures

    def full_disk(*args: object, path: Path | None = None, **kwargs: object) -> None:
        assert path is not None
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(figures, "workplace_figure", full_disk)
    d = _map_dir(tmp_path)
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "old.png").write_bytes(b"previous")
    rc, _, err = _run(["map", "show", str(d / "map.yaml"), "-o",
                       str(tmp_path / "o" / "old.png")], capsys)
    assert rc == 2 and "the file exists; pass --force to replace it" in err  # never unasked
    assert (tmp_path / "o" / "old.png").read_bytes() == b"previous"
    rc, _, err = _run(["map", "show", str(d / "map.yaml"), "-o",
                       str(tmp_path / "o" / "old.png"), "--force"], capsys)
    assert rc == 2 and "No space left on device" in err
    assert os.listdir(tmp_path / "o") == ["old.png"]
    assert (tmp_path / "o" / "old.png").read_bytes() == b"previous"
    # the same write without the failure: the whole PNG, no temporary file left, and a
    # symbolic link to a regular file is written through (the link kept)
    monkeypatch.undo()
    os.symlink("old.png", tmp_path / "o" / "link.png")
    rc, text, _ = _run(["map", "show", str(d / "map.yaml"), "-o",
                        str(tmp_path / "o" / "link.png"), "--force"], capsys)
    assert rc == 0 and "20 blocked" in text
    assert sorted(os.listdir(tmp_path / "o")) == ["link.png", "old.png"]
    assert (tmp_path / "o" / "link.png").is_symlink()
    with Image.open(tmp_path / "o" / "old.png") as im:
        im.load()
        assert im.format == "PNG" and im.size[0] > 100


# --------------------------------------------------------- A3, A4, A7, D2: the YAML


def _map_yaml(tmp_path: Path, body: str, name: str = "m.yaml") -> Path:
    _grey_png(tmp_path / "ok.png")
    p = tmp_path / name
    p.write_text(body)
    return p


def test_deeply_nested_origin_exits_2(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    p = _map_yaml(tmp_path, "image: ok.png\nresolution: 0.05\norigin: "
                  + "[" * 3000 + "]" * 3000 + "\nnegate: 0\noccupied_thresh: 0.65\n"
                  "free_thresh: 0.196\n")
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "m.yaml" in err and "nested too deeply" in err
    assert not (tmp_path / "o.png").exists()


def test_a_number_past_the_digit_limit_exits_2(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    p = _map_yaml(tmp_path, "image: ok.png\nresolution: " + "1" * 5001 + "\n"
                  "origin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "m.yaml" in err and "digits" in err and "internal error" not in err
    assert "1" * 100 not in err


def _alias_bomb(levels: int) -> str:
    """A flow list whose aliases expand to ``10 ** levels`` scalars."""
    parts = ["&a0 [x,x,x,x,x,x,x,x,x,x]"]
    parts += [f"&a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "[" + ", ".join(parts) + "]"


@pytest.mark.parametrize("field", ["origin", "image", "mode"])
def test_an_alias_bomb_is_refused_not_expanded(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               field: str) -> None:
    # 10**6 scalars: before the fix its repr made a multi-megabyte message
    doc = {"image": "ok.png", "resolution": "0.05", "origin": "[0, 0, 0]", "negate": "0",
           "occupied_thresh": "0.65", "free_thresh": "0.196", "mode": "trinary"}
    doc[field] = _alias_bomb(6)
    p = _map_yaml(tmp_path, "".join(f"{k}: {v}\n" for k, v in doc.items()))
    assert p.stat().st_size < 2000
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "m.yaml" in err and "aliases" in err
    assert len(err) < 300


@pytest.mark.parametrize("field", ["mode", "unknown key", "image"])
def test_a_huge_value_is_shortened_in_the_message(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  field: str) -> None:
    long = "x" * 1_000_000
    body = "image: ok.png\n" + OK_FIELDS
    if field == "mode":
        body += f"mode: {long}\n"
    elif field == "unknown key":
        body += f"? {long}\n: 1\n"  # an explicit key may be longer than 1024
    else:
        body = f"image: {long}.png\n" + OK_FIELDS
    p = _map_yaml(tmp_path, body)
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "m.yaml" in err and "internal error" not in err
    assert len(err) < 300
    assert ("mode:" in err) if field == "mode" else ("image:" in err or "unknown" in err)


# ----------------------------------------------------------- A5, A6: image size


def test_a_png_claiming_a_huge_size_is_refused_from_its_header(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bomb.png").write_bytes(_png_header_only(100_000, 100_000))
    p = _map_yaml(tmp_path, "image: bomb.png\n" + OK_FIELDS)
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2, err
    assert "100000x100000 pixels" in err and f"{MAX_PIXELS_PER_AXIS} pixels per axis" in err
    assert "Warning" not in err and "internal error" not in err


def test_the_pixel_limit_applies_to_real_pngs_and_pgms(tmp_path: Path) -> None:
    # one pixel over the limit along x: refused before decoding; at the limit: read
    n = MAX_PIXELS_PER_AXIS
    Image.fromarray(np.full((1, n + 1), 254, dtype=np.uint8), mode="L").save(tmp_path / "w.png")
    p = _map_yaml(tmp_path, "image: w.png\n" + OK_FIELDS, "w.yaml")
    with pytest.raises(MapError, match=rf"{n + 1}x1 pixels; at most {n} pixels per axis"):
        read_ros_map(p)
    (tmp_path / "w.pgm").write_bytes(f"P5\n1 {n + 1}\n255\n".encode() + b"\xfe" * (n + 1))
    p = _map_yaml(tmp_path, "image: w.pgm\n" + OK_FIELDS, "g.yaml")
    with pytest.raises(MapError, match=rf"1x{n + 1} pixels"):
        read_ros_map(p)
    Image.fromarray(np.full((1, n), 254, dtype=np.uint8), mode="L").save(tmp_path / "e.png")
    p = _map_yaml(tmp_path, "image: e.png\n" + OK_FIELDS, "e.yaml")
    assert read_ros_map(p).blocked.shape == (n, 1)


def test_a_scenario_on_a_too_large_map_is_a_scenario_error(tmp_path: Path) -> None:
    (tmp_path / "bomb.png").write_bytes(_png_header_only(12_000, 12_000))
    _map_yaml(tmp_path, "image: bomb.png\n" + OK_FIELDS, "hall.yaml")
    doc = yaml.safe_load(dump_yaml(load_embedded("warehouse")))
    doc["grid"] = {"map": "hall.yaml"}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ScenarioError, match=r"12000x12000 pixels"):
        load_scenario(tmp_path / "s.yaml")


# ------------------------------------------------------------- E1: bilevel PNG


def test_a_bilevel_png_reads_black_as_blocked_only(tmp_path: Path) -> None:
    img = np.ones((10, 20), dtype=bool)  # white
    img[3, :] = False  # one black row, image row 3
    Image.fromarray(img).convert("1").save(tmp_path / "b.png")
    with Image.open(tmp_path / "b.png") as im:
        assert im.mode == "1"
    want_blocked = int((~img).sum())  # 20
    px = read_ros_map(_map_yaml(tmp_path, "image: b.png\n" + OK_FIELDS))
    assert int(px.blocked.sum()) == want_blocked == 20
    assert px.blocked[:, 10 - 1 - 3].all()  # image row 3 is iy = 6


# ------------------------------------------------------ E6: values accepted before


def test_negative_ascii_pgm_pixels_are_refused(tmp_path: Path) -> None:
    (tmp_path / "n.pgm").write_text("P2\n2 2\n255\n-1 2\n3 4\n")
    with pytest.raises(MapError, match=r"n\.pgm: PGM pixel \(image row 0, column 0\) is '-1'"):
        read_ros_map(_map_yaml(tmp_path, "image: n.pgm\n" + OK_FIELDS))


@pytest.mark.parametrize(("origin", "field"), [
    ("[.inf, 0, 0]", "origin[0]"), ("[.nan, 0, 0]", "origin[0]"),
    ("[0, -.inf, 0]", "origin[1]"), ("[0, 0, .nan]", "origin[2]"),
    ("[0, 0, " + "9" * 400 + "]", "origin[2]"),
])
def test_a_non_finite_origin_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        origin: str, field: str) -> None:
    body = OK_FIELDS.replace("origin: [0.0, 0.0, 0.0]", f"origin: {origin}")
    p = _map_yaml(tmp_path, "image: ok.png\n" + body)
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and f"m.yaml: {field}: expected a finite number" in err
    assert len(err) < 250


def test_a_non_finite_cell_size_is_refused(tmp_path: Path) -> None:
    p = _map_yaml(tmp_path, "image: ok.png\n" + OK_FIELDS)
    with pytest.raises(MapError, match="cell size: expected a positive finite number"):
        load_grid_map(p, float("inf"))


# ------------------------------------------------------------ F1, F2: messages


@pytest.mark.parametrize("missing", ["image", "resolution"])
def test_a_map_missing_a_field_is_reported_as_a_map(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], missing: str) -> None:
    lines = ("image: ok.png\n" + OK_FIELDS).splitlines(keepends=True)
    p = _map_yaml(tmp_path, "".join(x for x in lines if not x.startswith(missing)))
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and f"m.yaml: {missing}: required field missing" in err
    assert "scenario" not in err


def test_a_latin1_map_is_reported_as_a_map_file(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "m.yaml"
    _grey_png(tmp_path / "ok.png")
    p.write_bytes(("image: ok.png\n" + OK_FIELDS + "# caf\xe9\n").encode("latin-1"))
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "the map file is not UTF-8" in err and "scenario" not in err


@pytest.mark.parametrize(("image", "needle"), [
    ("adir.png", "is a folder"), ("adir.pgm", "is a folder"),
    ("/dev/zero", "is a device"),
])
def test_an_image_that_is_not_a_file_says_what_it_is(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], image: str, needle: str) -> None:
    (tmp_path / image).mkdir() if not image.startswith("/") else None
    p = _map_yaml(tmp_path, f"image: {image}\n" + OK_FIELDS)
    rc, _, err = _run(["map", "show", str(p), "-o", str(tmp_path / "o.png")], capsys)
    assert rc == 2 and "m.yaml: image:" in err and needle in err and "no such file" not in err


def test_an_edited_image_behind_an_unchanged_yaml_is_read_again(tmp_path: Path) -> None:
    d = _map_dir(tmp_path)  # one black row (row 3 of 10): 20 blocked pixels
    first = load_grid_map(d / "map.yaml")
    assert int(first.blocked.sum()) == 20
    st = os.stat(d / "map.yaml")
    img = np.full((10, 20), 254, dtype=np.uint8)
    img[2:5, :] = 0  # three black rows now
    Image.fromarray(img, mode="L").save(d / "map.png")
    os.utime(d / "map.yaml", ns=(st.st_atime_ns, st.st_mtime_ns))  # the YAML unchanged
    assert int(load_grid_map(d / "map.yaml").blocked.sum()) == 60
