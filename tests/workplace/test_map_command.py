"""``uascollab map show``: a map file and a scenario drawn to PNG, bad input exits 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uascollab.cli import main
from uascollab.workplace.maps import write_movingai


def test_map_show_a_movingai_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocked = np.zeros((12, 7), dtype=bool)
    blocked[3:5, 2] = True
    write_movingai(tmp_path / "m.map", blocked)
    out = tmp_path / "m.png"
    assert main(["map", "show", str(tmp_path / "m.map"), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "12x7 cells of 1.0 m, 2 blocked" in text
    with Image.open(out) as im:
        assert im.size[0] > 200


def test_map_show_a_scenario_with_workstation_ids(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from uascollab.report.figures import workplace_figure
    from uascollab.scenario import load_embedded, workstation_cells

    assert main(["map", "show", "warehouse", "-o", str(tmp_path / "w.png")]) == 0
    assert "8 workstations" in capsys.readouterr().out
    s = load_embedded("warehouse")
    fig = workplace_figure(s.build_grid().obstacles, workstation_cells(s), start="7", goal="8")
    ax = fig.axes[0]
    assert {t.get_text() for t in ax.texts} == {str(i) for i in range(1, 9)}
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["obstacle", "workstation", "UAS start WS 7", "UAS goal WS 8"]


@pytest.mark.parametrize("shape", [(65, 81), (120, 30), (20, 20), (3000, 200), (200, 3000)])
def test_map_figure_keeps_its_legend_and_labels_inside(shape: tuple[int, int]) -> None:
    """On a tall map (den312d, 65 x 81) the legend beside the axes was cut at the
    figure's right edge (an audit)."""
    from figure_checks import texts_inside
    from uascollab.report.figures import workplace_figure

    obstacles = np.zeros(shape, dtype=bool)
    obstacles[:, 3] = True
    ws = {"1": np.array([1, 1]), "2": np.array([shape[0] - 2, shape[1] - 2])}
    fig = workplace_figure(obstacles, ws, start="1", goal="2", title="map")
    shown = texts_inside(fig)
    assert {"obstacle", "workstation", "UAS start WS 1", "UAS goal WS 2"} <= set(shown)
    assert min(fig.get_size_inches()) >= 3.2  # a 3000 x 200 map was 0.9 inch high


def test_a_huge_map_is_drawn_in_blocks() -> None:
    """A 10,000 x 10,000 map was drawn cell by cell (7.4 GB, 55 s); blocks of k x k cells
    are drawn, blocked when any cell is, so no obstacle disappears from the picture."""
    from uascollab.report._style import MAX_DRAWN_CELLS, display_cells

    obstacles = np.zeros((4001, 10), dtype=bool)
    obstacles[4000, 9] = True  # the last cell: in the last, partial block
    obstacles[17, 2] = True
    shown, k = display_cells(obstacles)
    assert k == 3 and shown.shape == (1334, 4) and max(shown.shape) <= MAX_DRAWN_CELLS
    assert shown.sum() == 2 and shown[1333, 3] == 1 and shown[5, 0] == 1
    small, k1 = display_cells(obstacles[:100])
    assert k1 == 1 and np.array_equal(small.astype(bool), obstacles[:100])


def test_map_show_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.map").write_text("type octile\nheight 1\nwidth 2\nmap\n.?\n")
    assert main(["map", "show", str(tmp_path / "bad.map")]) == 2
    assert "bad.map: line 5 (map row 1), column 2: unknown terrain '?'" in capsys.readouterr().err
    assert main(["map", "show", "warehouse", "--cell-size", "2"]) == 2


def test_map_show_never_replaces_a_file_unasked_and_writes_only_png(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "warehouse.png"  # the default output name of `map show warehouse`
    mine.write_bytes(b"my picture")
    for argv in (["map", "show", "warehouse"], ["map", "show", "warehouse", "-o", str(mine)]):
        assert main(argv) == 2
        assert "the file exists; pass --force" in capsys.readouterr().err
        assert mine.read_bytes() == b"my picture"
    assert main(["map", "show", "warehouse", "--force"]) == 0
    with Image.open(mine) as im:
        assert im.format == "PNG"
    assert main(["map", "show", "warehouse", "-o", str(tmp_path / "w.jpg")]) == 2
    assert "give a .png file name" in capsys.readouterr().err
    assert not (tmp_path / "w.jpg").exists()


def test_map_show_names_what_to_give(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "hall.pgm").write_bytes(b"P5\n2 2\n255\n\x00\xff\xff\x00")
    assert main(["map", "show", "hall.pgm"]) == 2
    assert "is an image; give the map's YAML" in capsys.readouterr().err
    assert main(["map", "show", "nosuchscenario"]) == 2
    err = capsys.readouterr().err
    assert "no such file, and no embedded scenario of that name" in err and "paper" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hall.pgm"]


def test_map_show_of_a_missing_file_with_cell_size_says_no_such_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``map show site.yaml --cell-size 0.5`` on a missing file said "--cell-size
    applies to a map file; set grid.cell_size in the scenario instead" (an audit)."""
    from uascollab.cli import main

    missing = tmp_path / "site.yaml"
    assert main(["map", "show", str(missing), "--cell-size", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "site.yaml" in err and "applies to" not in err
    assert main(["map", "show", "paper", "--cell-size", "0.5"]) == 2  # a scenario: as before
    assert "applies to a map file" in capsys.readouterr().err
