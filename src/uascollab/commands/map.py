"""``uascollab map show FILE``: draw a map file or a scenario's workplace.

The PNG is written atomically (a temporary file in the target's folder, then
``os.replace``), never onto one of the command's inputs (the map YAML, its image, the
scenario file, the scenario's map), and never onto a folder, a device or a symbolic link
to one: those are refused with exit code 2 before anything is drawn.
"""

from __future__ import annotations

import argparse
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uascollab.errors import UascollabError
from uascollab.workplace.map_files import short_value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {short_value(text)}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {short_value(text)}")
    return value


def register(sub: Any) -> None:
    p = sub.add_parser("map", help="draw occupancy maps and scenario workplaces")
    msub = p.add_subparsers(dest="map_command", metavar="SUBCOMMAND", required=True,
                            parser_class=type(p))
    show = msub.add_parser(
        "show", help="draw a map file (ROS .yaml, Moving AI .map) or a scenario's workplace",
        description="Draw a ROS map_server YAML or a Moving AI .map file, or the workplace "
                    "of a scenario (file or embedded name) with its workstation ids, "
                    "as a PNG. The PNG is never written onto one of the inputs.")
    show.add_argument("file", help="map file, scenario file or embedded scenario name")
    show.add_argument("-o", "--out", default=None,
                      help="PNG to write (default: FILE's stem + '.png' in the current "
                           "folder; refused if that is one of the inputs, e.g. the map's "
                           "own image)")
    show.add_argument("--force", action="store_true",
                      help="replace an existing PNG (otherwise an existing file is refused)")
    show.add_argument("--cell-size", type=_positive_float, default=None,
                      help="cell edge in metres for a map file (default: its resolution; "
                           "a coarser cell aggregates pixels conservatively)")
    show.set_defaults(func=run_show)


#: Image files a ROS map YAML names; given alone they are not a map.
_IMAGE_SUFFIXES = (".pgm", ".png", ".pbm", ".ppm", ".bmp", ".jpg", ".jpeg", ".tif", ".tiff")


def _is_map_file(path: Path) -> bool:
    """Whether ``path`` is a map file rather than a scenario: a ``.map``, or a YAML file
    whose top-level keys are mostly ROS map fields (read without building the document,
    so a broken map is still reported as a map, by the map reader)."""
    if path.suffix.lower() == ".map":
        return True
    if path.suffix.lower() not in (".yaml", ".yml"):
        return False
    from uascollab.inputs import read_bytes_file
    from uascollab.scenario.schema import Scenario
    from uascollab.workplace.map_files import ROS_FIELDS, map_yaml_top_keys

    try:
        data = read_bytes_file(path, what="map file")
    except UascollabError:
        return False  # missing, a folder, too large...: the scenario loader says which
    # Undecodable bytes are replaced here only to recognise the keys; the map reader
    # then reports the encoding error itself, as a map file's.
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16: recognise the keys in it
        try:
            keys = set(map_yaml_top_keys(data.decode("utf-16", errors="replace")))
        except UnicodeError:  # pragma: no cover - errors="replace" does not raise
            keys = set()
    else:
        keys = set(map_yaml_top_keys(data.decode("utf-8", errors="replace")))
    n_map = len(keys & set(ROS_FIELDS))
    n_scenario = len(keys & set(Scenario.model_fields))
    return n_map > n_scenario


def _identity(p: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(p)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are the same file (resolved path, or device and inode)."""
    try:
        if a.resolve() == b.resolve():
            return True
    except (OSError, RuntimeError):
        pass
    ia = _identity(a)
    return ia is not None and ia == _identity(b)


def _output_target(out: str | Path | None, src: Path) -> tuple[Path, bool]:
    """The PNG path to write and whether it is the default, after refusing an empty
    name, a folder, a device or a link to one (:class:`UascollabError`)."""
    default = out is None
    png = Path(f"{src.stem}.png") if out is None else Path(out)
    if not default and not str(out):
        raise UascollabError("--out: the file name is empty; give the PNG file to write")
    shown = short_value(str(png))
    try:
        st: os.stat_result | None = os.stat(png)  # follows a symbolic link
    except FileNotFoundError:
        if png.is_symlink():
            raise UascollabError(f"--out {shown}: is a symbolic link to nothing; give a "
                                 "regular file or a new name") from None
        st = None
    except OSError as exc:
        raise UascollabError(f"--out {shown}: cannot be used "
                             f"({exc.strerror or type(exc).__name__})") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "a device, pipe or socket"
        link = " (through a symbolic link)" if png.is_symlink() else ""
        raise UascollabError(f"--out {shown}: is {kind}{link}, not a file; give the PNG "
                             "file to write")
    target = Path(os.path.realpath(png))  # write through a link to a regular file
    if not target.parent.is_dir():
        raise UascollabError(f"--out {shown}: folder {short_value(str(png.parent))} "
                             "does not exist")
    return target, default


def _refuse_inputs(target: Path, png: Path, default: bool,
                   inputs: list[tuple[Path, str]]) -> None:
    """Refuse to write ``target`` when it is one of ``inputs`` (path, role)."""
    for path, role in inputs:
        if _same_file(target, path):
            shown = short_value(str(png))
            if default:
                raise UascollabError(
                    f"the default output {shown} is {role} {short_value(str(path))}, an "
                    "input; pass -o/--out to choose the PNG to write")
            raise UascollabError(f"--out {shown}: is {role} {short_value(str(path))}, an "
                                 "input; choose another file (inputs are never overwritten)")


def _write_atomically(target: Path, shown: str, draw: Callable[[Path], object]) -> None:
    """Call ``draw(tmp)`` to write a temporary file beside ``target``, then move it onto
    ``target`` (so a failure never leaves a half-written PNG)."""
    try:
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:60]}.",
                                        suffix=".tmp")
    except OSError as exc:
        raise UascollabError(f"--out {shown}: cannot write in folder "
                             f"{short_value(str(target.parent))} "
                             f"({exc.strerror or type(exc).__name__})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        mask = os.umask(0)  # mkstemp makes the file 0600; give it a plain open()'s mode
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        draw(tmp)
        os.replace(tmp, target)
    except OSError as exc:
        raise UascollabError(f"--out {shown}: cannot write the PNG "
                             f"({exc.strerror or type(exc).__name__})") from None
    finally:
        tmp.unlink(missing_ok=True)


def _refuse_existing(png: Path, default: bool, force: bool) -> None:
    """Refuse a name that is not a PNG's, and an existing file unless ``force``."""
    shown = short_value(str(png))
    if png.suffix and png.suffix.lower() != ".png":
        raise UascollabError(f"--out {shown}: map show writes a PNG; give a .png file name "
                             f"(not {short_value(png.suffix)})")
    from uascollab.outdir import refuse_existing

    refuse_existing(png, force, "the default output" if default else "--out")


def show_map(file: str, out: str | Path | None = None,
             cell_size: float | None = None, *, force: bool = False) -> tuple[Path, str]:
    """Draw ``file`` (map or scenario) to a PNG; returns the PNG's path and a summary line.

    Parameters
    ----------
    file : str
        A ROS map YAML, a Moving AI ``.map``, a scenario file or an embedded scenario name.
    out : str or Path, optional
        The PNG to write; default ``FILE``'s stem + ``.png`` in the current folder. It
        must not be one of the inputs, a folder, a device or a link to one.
    cell_size : float, optional
        Cell edge in metres for a map file.
    force : bool, default False
        Replace an existing PNG; otherwise an existing file is refused.

    Returns
    -------
    png : Path
        The PNG written.
    desc : str
        One summary line.

    Raises
    ------
    UascollabError
        The file cannot be read as a map or a scenario, the output is one of the inputs
        or not a file, or the PNG cannot be written. Nothing is written then.
    """
    from uascollab.report.figures import workplace_figure

    src = Path(file)
    target, default = _output_target(out, src)
    png = Path(f"{src.stem}.png") if out is None else Path(out)
    shown = short_value(str(png))
    if _is_map_file(src):
        from uascollab.scenario.inputs import map_image
        from uascollab.workplace.maps import load_grid_map

        # the output first, from the YAML alone: a 10000^2 map was decoded (4.6 s,
        # 1.9 GB) before -o was refused
        inputs = [(src, "the map file")]
        image = map_image(src)
        if image is not None:
            inputs.append((image, "the map's image"))
        _refuse_inputs(target, png, default, inputs)
        _refuse_existing(png, default, force)
        gm = load_grid_map(src, cell_size)
        n_x, n_y = gm.shape
        res = gm.pixels.resolution
        desc = (f"{src}: {gm.pixels.kind} map, {gm.pixels.width}x{gm.pixels.height} "
                + (f"pixels at {res} m" if res is not None else "characters")
                + f" -> {n_x}x{n_y} cells of {gm.cell_size} m, "
                f"{int(gm.blocked.sum())} blocked")
        title = f"{src.name}: {n_x} x {n_y} cells of {gm.cell_size:g} m"
        _write_atomically(target, shown, lambda tmp: workplace_figure(
            gm.blocked, {}, title=title, path=tmp))
        return png, desc
    if src.suffix.lower() in _IMAGE_SUFFIXES and src.is_file():
        raise UascollabError(f"{short_value(str(src))}: is an image; give the map's YAML "
                             "(ROS map_server), which names the image, its resolution and "
                             "origin, or a Moving AI .map")
    if cell_size is not None:
        if not src.exists() and src.suffix.lower() in (".yaml", ".yml", ".map"):
            # a missing map file is not a scenario given --cell-size (an audit)
            raise UascollabError(f"{short_value(str(src))}: no such file")
        raise UascollabError("--cell-size applies to a map file; set grid.cell_size in the "
                             "scenario instead")
    from uascollab.scenario import load_any, workstation_cells

    s = load_any(file)
    grid = s.build_grid()
    ws = workstation_cells(s)
    inputs = [(src, "the scenario file")] if src.is_file() else []
    if s.grid.map:
        from uascollab.workplace.maps import load_grid_map

        inputs.append((Path(s.grid.map), "the scenario's map file"))
        scenario_image = load_grid_map(s.grid.map, s.grid.cell_size).pixels.image
        if scenario_image is not None:
            inputs.append((Path(scenario_image), "the scenario's map image"))
    _refuse_inputs(target, png, default, inputs)
    _refuse_existing(png, default, force)
    where = f" from {Path(s.grid.map).name}" if s.grid.map else ""
    title = f"{s.name}: {grid.n_x} x {grid.n_y} cells{where}"
    _write_atomically(target, shown, lambda tmp: workplace_figure(
        grid.obstacles, ws, start=s.uas.start, goal=s.uas.goal, title=title, path=tmp))
    desc = (f"{file}: scenario {s.name!r}, {grid.n_x}x{grid.n_y} cells of {grid.cell_size} m"
            f"{where}, {int(grid.obstacles.sum())} blocked, {len(ws)} workstations")
    return png, desc


def run_show(args: argparse.Namespace) -> int:
    png, desc = show_map(args.file, args.out, args.cell_size,
                         force=getattr(args, "force", False))
    print(desc)
    print(f"wrote {png}")
    return 0
