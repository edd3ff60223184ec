"""Map readers (ROS map_server YAML with PGM/PNG, Moving AI .map) against files written
here byte by byte from known grids, the writers' round trip, and scenarios on maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from uascollab.errors import ScenarioError
from uascollab.scenario import load_embedded, load_scenario
from uascollab.scenario.loader import dump_yaml
from uascollab.workplace.maps import (
    MapError,
    aggregate,
    load_grid_map,
    read_map,
    read_movingai,
    read_ros_map,
    write_movingai,
    write_ros_map,
)

# A known 5 x 3 picture, top row first, as a person reads it: '#' blocked.
PICTURE = ["#....", "..#..", "....#"]
# The same as [ix, iy] with iy = 0 the bottom row.
KNOWN = np.array([[c == "#" for c in row] for row in PICTURE[::-1]]).T


def _ros_yaml(path: Path, image: str, **fields: object) -> Path:
    doc = {"image": image, "resolution": 0.5, "origin": [1.0, -2.0, 0.0],
           "occupied_thresh": 0.65, "free_thresh": 0.196, "negate": 0}
    doc.update(fields)
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _pgm_bytes(rows: list[list[int]], maxval: int = 255) -> bytes:
    h, w = len(rows), len(rows[0])
    body = bytes(v for row in rows for v in row)
    return f"P5\n# made by the test\n{w} {h}\n{maxval}\n".encode() + body


def test_movingai_reader_against_a_hand_written_file(tmp_path: Path) -> None:
    text = "type octile\nheight 3\nwidth 5\nmap\n" + "\n".join(
        row.replace("#", "@") for row in PICTURE) + "\n"
    (tmp_path / "m.map").write_text(text.replace("@....", "T.G.S", 1))
    px = read_movingai(tmp_path / "m.map")
    assert px.blocked.shape == (5, 3)
    np.testing.assert_array_equal(px.blocked, KNOWN)  # T blocked, G and S free
    assert px.resolution is None


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("type octile\nheight 2\nwidth 3\nmap\n...\n.X.\n", "line 6 (map row 2), column 2"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n....\n", "line 6 (map row 2) has 4"),
        ("type octile\nheight 3\nwidth 3\nmap\n...\n...\n", "2 map rows, height says 3"),
        ("type grid\nheight 1\nwidth 1\nmap\n.\n", "type: only 'octile'"),
        ("type octile\nwidth 1\nmap\n.\n", "height missing"),
    ],
)
def test_movingai_errors_name_the_row(tmp_path: Path, text: str, needle: str) -> None:
    (tmp_path / "bad.map").write_text(text)
    with pytest.raises(MapError, match=r"bad\.map") as err:
        read_movingai(tmp_path / "bad.map")
    assert needle in str(err.value)


def test_ros_pgm_trinary_with_unknown_and_negate(tmp_path: Path) -> None:
    # 254 free, 0 occupied, 205 unknown (p = 0.196..., between the thresholds): blocked.
    rows = [[0, 254, 254, 254, 205], [254, 254, 0, 254, 254], [254, 254, 254, 254, 0]]
    (tmp_path / "a.pgm").write_bytes(_pgm_bytes(rows))
    px = read_ros_map(_ros_yaml(tmp_path / "a.yaml", "a.pgm"))
    want = KNOWN.copy()
    want[4, 2] = True  # the unknown pixel, top-right
    np.testing.assert_array_equal(px.blocked, want)
    assert px.resolution == 0.5 and px.origin == (1.0, -2.0, 0.0)
    # negate: white is occupied; the same picture inverted gives the same map.
    inv = [[255 - v for v in row] for row in rows]
    (tmp_path / "n.pgm").write_bytes(_pgm_bytes(inv))
    px_n = read_ros_map(_ros_yaml(tmp_path / "n.yaml", "n.pgm", negate=1))
    np.testing.assert_array_equal(px_n.blocked, want)


def test_ros_ascii_pgm_with_16_bit_maxval(tmp_path: Path) -> None:
    rows = [[0 if c == "#" else 65000 for c in row] for row in PICTURE]
    text = "P2\n5 3\n# comment\n65535\n" + "\n".join(" ".join(map(str, r)) for r in rows)
    (tmp_path / "t.pgm").write_text(text)
    np.testing.assert_array_equal(read_ros_map(_ros_yaml(tmp_path / "t.yaml", "t.pgm")).blocked,
                                  KNOWN)


def test_ros_png_rgba_scale_mode_alpha_is_unknown(tmp_path: Path) -> None:
    rgba = np.zeros((3, 5, 4), dtype=np.uint8)
    for r, row in enumerate(PICTURE):
        for c, ch in enumerate(row):
            rgba[r, c] = (0, 0, 0, 255) if ch == "#" else (250, 252, 254, 255)
    rgba[1, 0, 3] = 128  # half transparent, otherwise free: unknown in scale mode
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "c.png")
    want = KNOWN.copy()
    np.testing.assert_array_equal(
        read_ros_map(_ros_yaml(tmp_path / "c.yaml", "c.png", mode="trinary")).blocked, want)
    want[0, 1] = True
    np.testing.assert_array_equal(
        read_ros_map(_ros_yaml(tmp_path / "s.yaml", "c.png", mode="scale")).blocked, want)


def test_ros_raw_mode_reads_occupancy_values(tmp_path: Path) -> None:
    # raw: value = occupancy 0..100, above 100 unknown; negate is not applied.
    rows = [[100, 0, 0, 0, 0], [0, 10, 50, 0, 0], [0, 0, 0, 0, 255]]
    (tmp_path / "r.pgm").write_bytes(_pgm_bytes(rows))
    px = read_ros_map(_ros_yaml(tmp_path / "r.yaml", "r.pgm", mode="raw", negate=1))
    np.testing.assert_array_equal(px.blocked, KNOWN)  # 10 % < free_thresh: free


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"resolution": -1}, "resolution: must be > 0"),
        ({"occupied_thresh": 1.5}, "occupied_thresh: must lie in [0, 1]"),
        ({"free_thresh": 0.9}, "free_thresh: 0.9 is above occupied_thresh"),
        ({"mode": "fancy"}, "mode: expected one of"),
        ({"origin": [0, 0, 0.3]}, "origin: a rotated map"),
        ({"negate": 2}, "negate: expected 0 or 1"),
        # a YAML boolean is not a number (True == 1 passed); map_server refuses it too
        ({"negate": True}, "negate: expected 0 or 1 (got True)"),
        ({"negate": False}, "negate: expected 0 or 1 (got False)"),
        ({"colour": 1}, "colour: unknown field"),
        ({"image": "missing.pgm"}, "image: no such file"),
    ],
)
def test_ros_field_errors_name_the_field(tmp_path: Path, fields: dict[str, object],
                                         needle: str) -> None:
    (tmp_path / "a.pgm").write_bytes(_pgm_bytes([[0, 254]]))
    image = str(fields.pop("image", "a.pgm"))
    path = _ros_yaml(tmp_path / "bad.yaml", image, **fields)
    with pytest.raises(MapError, match=r"bad\.yaml") as err:
        read_ros_map(path)
    assert needle in str(err.value)


def test_pgm_errors_name_the_pixel(tmp_path: Path) -> None:
    (tmp_path / "a.pgm").write_bytes(_pgm_bytes([[0, 254, 254], [254, 254]], maxval=255)[:-1])
    with pytest.raises(MapError, match=r"ends at pixel 4 \(image row 1, column 1\)"):
        read_ros_map(_ros_yaml(tmp_path / "a.yaml", "a.pgm"))
    (tmp_path / "b.pgm").write_text("P2\n2 1\n100\n0 101\n")
    with pytest.raises(MapError, match=r"pixel \(image row 0, column 1\) is 101"):
        read_ros_map(_ros_yaml(tmp_path / "b.yaml", "b.pgm"))


@pytest.mark.parametrize("fmt", ["pgm", "png"])
def test_writers_round_trip(tmp_path: Path, fmt: str) -> None:
    rng = np.random.default_rng(4)
    blocked = rng.random((17, 9)) < 0.3
    y, _ = write_ros_map(tmp_path / "w.yaml", blocked, 0.05, origin=(2.0, 3.0, 0.0),
                         image_format=fmt)  # type: ignore[arg-type]
    px = read_map(y)
    np.testing.assert_array_equal(px.blocked, blocked)
    assert (px.resolution, px.origin) == (0.05, (2.0, 3.0, 0.0))
    np.testing.assert_array_equal(read_map(write_movingai(tmp_path / "w.map", blocked)).blocked,
                                  blocked)


def test_conservative_aggregation_against_a_loop() -> None:
    rng = np.random.default_rng(1)
    px = rng.random((23, 14)) < 0.04
    for factor in (1.0, 2.0, 3.0, 2.5):
        cells = aggregate(px, factor)
        nx, ny = int(np.ceil(23 / factor)), int(np.ceil(14 / factor))
        assert cells.shape == (nx, ny)
        for i in range(nx):
            for j in range(ny):
                # Pixels whose square [p, p+1) overlaps the cell [i f, (i+1) f).
                xs = [p for p in range(23) if p + 1 > i * factor and p < (i + 1) * factor]
                ys = [q for q in range(14) if q + 1 > j * factor and q < (j + 1) * factor]
                beyond = (i + 1) * factor > 23 or (j + 1) * factor > 14
                want = beyond or bool(px[np.ix_(xs, ys)].any())
                assert cells[i, j] == want, (factor, i, j)


def test_coarse_cell_and_finer_cell_error(tmp_path: Path) -> None:
    blocked = np.zeros((8, 6), dtype=bool)
    blocked[5, 1] = True  # one occupied pixel
    y, _ = write_ros_map(tmp_path / "m.yaml", blocked, 0.25)
    gm = load_grid_map(y)
    assert gm.cell_size == 0.25 and gm.shape == (8, 6)
    gm2 = load_grid_map(y, 0.5)
    assert gm2.shape == (4, 3)
    assert np.argwhere(gm2.blocked).tolist() == [[2, 0]]
    assert gm2.cell_pixels((2, 0)) == (range(4, 6), range(4, 6))
    np.testing.assert_allclose(gm2.cell_to_map_frame([2, 0]), [1.25, 0.25])
    with pytest.raises(MapError, match="finer than the map's resolution"):
        load_grid_map(y, 0.1)


def _scenario_on(tmp_path: Path, grid: dict[str, object], ws: list[list[int]]) -> Path:
    doc = yaml.safe_load(dump_yaml(load_embedded("warehouse")))
    doc["grid"] = grid
    for w, cell in zip(doc["workstations"], ws, strict=False):
        w["cell"] = cell
    path = tmp_path / "scen" / "s.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_scenario_on_a_movingai_map_relative_path_and_hand_obstacles(tmp_path: Path) -> None:
    base = load_embedded("warehouse")
    blocked = base.build_grid().obstacles
    assert not blocked[9, 1]
    (tmp_path / "scen").mkdir()
    write_movingai(tmp_path / "scen" / "hall.map", blocked)
    path = _scenario_on(tmp_path, {"map": "hall.map"}, [])
    doc = yaml.safe_load(path.read_text())
    doc["obstacles"] = {"cells": [[10, 2]]}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    s = load_scenario(path)
    assert (s.grid.n_x, s.grid.n_y, s.grid.cell_size) == (30, 24, 1.0)
    want = blocked.copy()
    want[9, 1] = True  # the hand-given cell [10, 2] on top of the map
    np.testing.assert_array_equal(s.build_grid().obstacles, want)
    # The document written back loads again (n_x/n_y come from the map).
    (tmp_path / "again.yaml").write_text(dump_yaml(s))
    assert load_scenario(tmp_path / "again.yaml").grid == s.grid


def test_scenario_map_errors(tmp_path: Path) -> None:
    write_movingai(tmp_path / "hall.map", np.zeros((30, 24), dtype=bool))
    path = _scenario_on(tmp_path, {"map": "../hall.map", "n_x": 31}, [])
    with pytest.raises(ScenarioError, match=r"s.yaml:\d+: grid: n_x: 31 disagrees with the map"):
        load_scenario(path)
    path = _scenario_on(tmp_path, {"map": "nowhere.yaml"}, [])
    with pytest.raises(ScenarioError, match=r"nowhere\.yaml: no such file"):
        load_scenario(path)
    blocked = np.zeros((30, 24), dtype=bool)
    blocked[2, 3] = True
    write_movingai(tmp_path / "hall.map", blocked)
    path = _scenario_on(tmp_path, {"map": "../hall.map"}, [[3, 4]])
    # cell (2, 3) 0-based is map row 24 - 3 = 21 (1-based), file line 21 + 4
    with pytest.raises(ScenarioError, match=r"workstation 1 is inside an obstacle "
                       r"\(map hall\.map: line 25 \(map row 21\), column 3\)"):
        load_scenario(path)
    px = np.zeros((60, 48), dtype=bool)  # 0.5 m pixels, 1 m cells
    px[5, 6] = True  # image row 48 - 1 - 6 = 41, column 5: cell (2, 3)
    write_ros_map(tmp_path / "hall.yaml", px, 0.5)
    path = _scenario_on(tmp_path, {"map": "../hall.yaml", "cell_size": 1.0}, [[3, 4]])
    with pytest.raises(ScenarioError, match=r"\(map hall\.yaml: blocked pixels in image "
                       r"rows 41\.\.41, columns 5\.\.5\)"):
        load_scenario(path)


def test_embedded_warehouse_map() -> None:
    s = load_embedded("warehouse")
    g = s.build_grid()
    assert g.shape == (30, 24)
    assert g.obstacles[0, :].all() and g.obstacles[:, -1].all()  # walls
    # Rack cells x 8..15 at y = 7 (1-based), from pixels 28..59 x 24..27.
    assert g.obstacles[7:15, 6].all() and not g.obstacles[15:17, 6].any()


def test_exported_warehouse_loads_from_another_folder(tmp_path: Path) -> None:
    from uascollab.scenario import embedded_text

    text = embedded_text("warehouse")
    assert "# A small warehouse" in text  # comments kept
    (tmp_path / "w.yaml").write_text(text)
    s = load_scenario(tmp_path / "w.yaml")
    np.testing.assert_array_equal(s.build_grid().obstacles,
                                  load_embedded("warehouse").build_grid().obstacles)


def test_a_map_path_that_cannot_be_followed_is_not_called_missing(tmp_path: Path) -> None:
    """Every OSError of the map file's stat was "no such file": a link to itself (or a
    file where a folder should be) sent the user looking for a file that is there."""
    from uascollab.workplace.maps import load_grid_map

    loop = tmp_path / "loop.yaml"
    loop.symlink_to(loop.name)
    with pytest.raises(MapError) as info:
        load_grid_map(loop)
    assert "cannot read the map file" in str(info.value)
    assert "no such file" not in str(info.value)
    with pytest.raises(MapError, match=r"missing\.yaml: no such file"):
        load_grid_map(tmp_path / "missing.yaml")
