"""A ROS map YAML named through a symbolic link: its relative image is the one beside the
link, for the loader, the scenario's files and its digest alike (the loader read the
link's target and the image beside it: another map, silently, and the output protection
guarded an image nobody read)."""

from __future__ import annotations

from pathlib import Path

from uascollab.scenario.inputs import referenced_files
from uascollab.workplace.maps import load_grid_map, read_map


def _pgm(path: Path, blocked: bool) -> None:
    value = 0 if blocked else 254
    rows = [" ".join([str(value if (blocked and j == 2) else 254) for j in range(6)])] * 6
    path.write_text("P2\n6 6\n255\n" + "\n".join(rows) + "\n")


def test_the_image_beside_the_link_is_read(tmp_path: Path) -> None:
    lib, site = tmp_path / "lib", tmp_path / "site" / "maps"
    lib.mkdir()
    site.mkdir(parents=True)
    (lib / "hall.yaml").write_text("image: hall.pgm\nresolution: 1.0\norigin: [0, 0, 0]\n"
                                   "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    _pgm(lib / "hall.pgm", blocked=False)   # beside the target: all free
    _pgm(site / "hall.pgm", blocked=True)   # beside the link: a wall in column 3
    (site / "hall.yaml").symlink_to(lib / "hall.yaml")
    link = site / "hall.yaml"
    direct = read_map(link)
    loaded = load_grid_map(link)
    assert Path(str(loaded.pixels.image)) == site / "hall.pgm" == Path(str(direct.image))
    assert int(loaded.blocked.sum()) == 6  # the wall column beside the link, not the free target


def test_the_scenario_lists_the_image_it_reads(tmp_path: Path) -> None:
    from uascollab.scenario import load_scenario

    lib, site = tmp_path / "lib", tmp_path / "site"
    lib.mkdir()
    (site / "maps").mkdir(parents=True)
    (lib / "hall.yaml").write_text("image: hall.pgm\nresolution: 1.0\norigin: [0, 0, 0]\n"
                                   "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    _pgm(site / "maps" / "hall.pgm", blocked=False)
    (site / "maps" / "hall.yaml").symlink_to(lib / "hall.yaml")
    (site / "s.yaml").write_text(
        "name: tiny\ngrid: {map: maps/hall.yaml}\n"
        "workstations: [{id: A, cell: [1, 1]}, {id: B, cell: [6, 6]}]\n"
        "petri: {transitions: [t], uas_arcs: [[A, t], [t, B]], marking: {uas: {A: 1}}}\n"
        "uas: {start: A, goal: B}\nhumans: []\n")
    s = load_scenario(site / "s.yaml")
    files = referenced_files(s)
    assert files == [site / "maps" / "hall.yaml", site / "maps" / "hall.pgm"]
    gm = load_grid_map(files[0])
    assert Path(str(gm.pixels.image)) == files[1]
