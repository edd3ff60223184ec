"""``uascollab map show FILE``: draw a map file or a scenario's workplace."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from uascollab.errors import UascollabError


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def register(sub: Any) -> None:
    p = sub.add_parser("map", help="draw occupancy maps and scenario workplaces")
    msub = p.add_subparsers(dest="map_command", metavar="SUBCOMMAND", required=True,
                            parser_class=type(p))
    show = msub.add_parser(
        "show", help="draw a map file (ROS .yaml, Moving AI .map) or a scenario's workplace",
        description="Draw a ROS map_server YAML or a Moving AI .map file, or the workplace "
                    "of a scenario (file or embedded name) with its workstation ids, "
                    "as a PNG.")
    show.add_argument("file", help="map file, scenario file or embedded scenario name")
    show.add_argument("-o", "--out", type=Path, default=None,
                      help="PNG to write (default: FILE's stem + '.png' in the current folder)")
    show.add_argument("--cell-size", type=_positive_float, default=None,
                      help="cell edge in metres for a map file (default: its resolution; "
                           "a coarser cell aggregates pixels conservatively)")
    show.set_defaults(func=run_show)


def _is_map_file(path: Path) -> bool:
    if path.suffix.lower() == ".map":
        return True
    if path.suffix.lower() not in (".yaml", ".yml") or not path.is_file():
        return False
    import yaml

    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(doc, dict) and "image" in doc and "resolution" in doc


def show_map(file: str, out: str | Path | None = None,
             cell_size: float | None = None) -> tuple[Path, str]:
    """Draw ``file`` (map or scenario) to a PNG; returns the PNG's path and a summary line.

    Raises
    ------
    UascollabError
        The file cannot be read as a map or a scenario, or the PNG cannot be written.
    """
    from uascollab.report.figures import workplace_figure

    src = Path(file)
    png = Path(out) if out is not None else Path(f"{src.stem}.png")
    if _is_map_file(src):
        from uascollab.workplace.maps import load_grid_map

        gm = load_grid_map(src, cell_size)
        n_x, n_y = gm.shape
        res = gm.pixels.resolution
        desc = (f"{src}: {gm.pixels.kind} map, {gm.pixels.width}x{gm.pixels.height} "
                + (f"pixels at {res} m" if res is not None else "characters")
                + f" -> {n_x}x{n_y} cells of {gm.cell_size} m, "
                f"{int(gm.blocked.sum())} blocked")
        workplace_figure(gm.blocked, {}, title=f"{src.name}: {n_x} x {n_y} cells of "
                                                f"{gm.cell_size:g} m", path=png)
        return png, desc
    if cell_size is not None:
        raise UascollabError("--cell-size applies to a map file; set grid.cell_size in the "
                             "scenario instead")
    from uascollab.scenario import load_any, workstation_cells

    s = load_any(file)
    grid = s.build_grid()
    ws = workstation_cells(s)
    where = f" from {Path(s.grid.map).name}" if s.grid.map else ""
    workplace_figure(grid.obstacles, ws, start=s.uas.start, goal=s.uas.goal,
                     title=f"{s.name}: {grid.n_x} x {grid.n_y} cells{where}", path=png)
    desc = (f"{file}: scenario {s.name!r}, {grid.n_x}x{grid.n_y} cells of {grid.cell_size} m"
            f"{where}, {int(grid.obstacles.sum())} blocked, {len(ws)} workstations")
    return png, desc


def run_show(args: argparse.Namespace) -> int:
    png, desc = show_map(args.file, args.out, args.cell_size)
    print(desc)
    print(f"wrote {png}")
    return 0
