"""Reading and writing occupancy-map files: ROS ``map_server`` YAML (PGM/PNG) and Moving
AI ``.map``, as :class:`PixelMap` (the format rules are in :mod:`uascollab.workplace.maps`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ScenarioError
from uascollab.inputs import read_bytes_file, read_text_file

PathLike = str | os.PathLike[str]

#: Moving AI terrain characters and whether each is free.
MOVINGAI_FREE: dict[str, bool] = {
    ".": True, "G": True, "S": True, "@": False, "O": False, "T": False, "W": False,
}

#: Fields of a ROS map YAML and whether each is required.
ROS_FIELDS: dict[str, bool] = {
    "image": True, "resolution": True, "origin": True, "occupied_thresh": True,
    "free_thresh": True, "negate": True, "mode": False,
}

ROS_MODES = ("trinary", "scale", "raw")


class MapError(ScenarioError):
    """A map file that cannot be read; the message names the file and the field,
    row or pixel at fault."""

    def __init__(self, message: str) -> None:
        super().__init__([message])


@dataclass(frozen=True, eq=False)
class PixelMap:
    """An occupancy map at its own resolution.

    Attributes
    ----------
    blocked : ndarray of bool, shape (width, height)
        ``True`` where the pixel (or Moving AI character) is not free; ``[ix, iy]`` with
        ``iy = 0`` the bottom row.
    resolution : float or None
        Metres per pixel (ROS); ``None`` for Moving AI (one character is one cell).
    origin : tuple of float
        ``(x, y, yaw)`` of the lower-left corner in the map frame, metres and radians.
    source : str
        The file read.
    kind : {"ros", "movingai"}
    """

    blocked: NDArray[np.bool_]
    resolution: float | None
    origin: tuple[float, float, float]
    source: str
    kind: Literal["ros", "movingai"]

    @property
    def width(self) -> int:
        """Pixels (characters) along x."""
        return int(self.blocked.shape[0])

    @property
    def height(self) -> int:
        """Pixels (characters) along y."""
        return int(self.blocked.shape[1])


# ---------------------------------------------------------------------------- images


def _read_pnm(path: Path) -> NDArray[np.float64]:
    """A PGM (P2 text or P5 binary) image as floats 0..255, shape (rows, cols)."""
    data = read_bytes_file(path, what="map image", error=MapError)
    tokens: list[bytes] = []
    pos = 0
    # Header: magic, width, height, maxval, separated by whitespace, with # comments.
    while len(tokens) < 4:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if pos < len(data) and data[pos : pos + 1] == b"#":
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace() and data[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapError(f"{path}: truncated PGM header")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P2", b"P5"):
        raise MapError(f"{path}: not a greyscale PGM (magic {magic!r}, expected P2 or P5)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapError(f"{path}: PGM header has a non-integer size or maxval") from None
    if width < 1 or height < 1 or not 0 < maxval < 65536:
        raise MapError(f"{path}: PGM size {width}x{height} or maxval {maxval} out of range")
    n = width * height
    if magic == b"P5":
        body = data[pos + 1 :]
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = n * dtype.itemsize
        if len(body) < need:
            got = len(body) // dtype.itemsize
            raise MapError(f"{path}: PGM data ends at pixel {got} "
                           f"(image row {got // width}, column {got % width}); "
                           f"{n} pixels expected")
        values = np.frombuffer(body[:need], dtype=dtype).astype(np.float64)
    else:
        words = data[pos:].split()
        if len(words) < n:
            raise MapError(f"{path}: PGM data ends at pixel {len(words)} "
                           f"(image row {len(words) // width}, column {len(words) % width}); "
                           f"{n} pixels expected")
        try:
            values = np.array([int(w) for w in words[:n]], dtype=np.float64)
        except ValueError:
            raise MapError(f"{path}: PGM pixel data is not all integers") from None
    img = values.reshape(height, width)
    bad = np.argwhere(img > maxval)
    if len(bad):
        r, c = (int(v) for v in bad[0])
        raise MapError(f"{path}: pixel (image row {r}, column {c}) is {int(img[r, c])}, "
                       f"above maxval {maxval}")
    return img * (255.0 / maxval)


def _read_image(path: Path, yaml_path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Colour average (0..255) and alpha (0..255) of an image, shapes (rows, cols)."""
    if not path.is_file():
        raise MapError(f"{yaml_path}: image: no such file {str(path)!r}")
    if path.suffix.lower() in (".pgm", ".pnm"):
        grey = _read_pnm(path)
        return grey, np.full_like(grey, 255.0)
    if path.suffix.lower() != ".png":
        raise MapError(f"{yaml_path}: image: {path.name!r} is neither PGM nor PNG")
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I"):
                arr = np.asarray(im, dtype=np.float64)
                top = 65535.0 if mode.startswith("I;16") else float(max(arr.max(), 1.0))
                grey = arr * (255.0 / top)
                return grey, np.full_like(grey, 255.0)
            if mode == "P":
                arr = np.asarray(im.convert("RGBA"), dtype=np.float64)
                mode = "RGBA"
            else:
                arr = np.asarray(im, dtype=np.float64)
    except (UnidentifiedImageError, OSError) as exc:
        raise MapError(f"{yaml_path}: image: {path.name!r} cannot be read: {exc}") from None
    if arr.ndim == 2:
        return arr, np.full_like(arr, 255.0)
    has_alpha = mode in ("LA", "RGBA", "PA")
    colour = arr[..., :-1] if has_alpha else arr
    alpha = arr[..., -1] if has_alpha else np.full(arr.shape[:2], 255.0)
    return colour.mean(axis=-1), alpha


# ------------------------------------------------------------------------------ ROS


def _ros_field_errors(doc: dict[str, object], path: Path) -> None:
    for key in doc:
        if key not in ROS_FIELDS:
            raise MapError(f"{path}: {key}: unknown field of a ROS map "
                           f"(known: {', '.join(ROS_FIELDS)})")
    for key, required in ROS_FIELDS.items():
        if required and key not in doc:
            raise MapError(f"{path}: {key}: required field missing")


def _number(doc: dict[str, object], key: str, path: Path) -> float:
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise MapError(f"{path}: {key}: expected a number (got {v!r})")
    return float(v)


def read_ros_map(path: PathLike) -> PixelMap:
    """Read a ROS ``map_server`` map: the YAML file and the PGM or PNG image it names.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file. A relative ``image`` is relative to the YAML file's folder.

    Returns
    -------
    PixelMap

    Raises
    ------
    MapError
        Unreadable files, a missing, unknown or out-of-range field, a rotated origin.
    """
    p = Path(path)
    text = read_text_file(p, what="map file", error=MapError)
    try:
        doc = yaml.safe_load(text)
    except RecursionError:
        raise MapError(f"{p}: not a readable YAML file: nested too deeply") from None
    except yaml.YAMLError as exc:  # the line and the problem, no text of the file
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise MapError(f"{p}{line}: not a readable YAML file: {problem}") from None
    if not isinstance(doc, dict):
        raise MapError(f"{p}: a ROS map YAML must be a mapping")
    _ros_field_errors(doc, p)
    res = _number(doc, "resolution", p)
    if res <= 0:
        raise MapError(f"{p}: resolution: must be > 0 metres per pixel (got {res!r})")
    occ = _number(doc, "occupied_thresh", p)
    free = _number(doc, "free_thresh", p)
    for key, v in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= v <= 1.0:
            raise MapError(f"{p}: {key}: must lie in [0, 1] (got {v!r})")
    if free > occ:
        raise MapError(f"{p}: free_thresh: {free} is above occupied_thresh {occ}")
    origin = doc["origin"]
    if (not isinstance(origin, list) or len(origin) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)):
        raise MapError(f"{p}: origin: expected [x, y, yaw] numbers (got {origin!r})")
    if float(origin[2]) != 0.0:
        raise MapError(f"{p}: origin: a rotated map (yaw {origin[2]}) is not supported; "
                       "rotate the image instead")
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{p}: negate: expected 0 or 1 (got {negate!r})")
    mode = doc.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise MapError(f"{p}: mode: expected one of {', '.join(ROS_MODES)} (got {mode!r})")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapError(f"{p}: image: expected a file name (got {image!r})")
    img_path = Path(image) if Path(image).is_absolute() else p.parent / image
    x, alpha = _read_image(img_path, p)
    if mode == "raw":
        free_px = (x <= 100.0) & (x / 100.0 < free)
    else:
        prob = x / 255.0 if negate else (255.0 - x) / 255.0
        free_px = prob < free
        if mode == "scale":
            free_px &= alpha >= 255.0
    blocked = ~free_px[::-1, :].T  # image rows top-down -> [ix, iy] bottom-up
    blocked = np.ascontiguousarray(blocked)
    blocked.setflags(write=False)
    return PixelMap(blocked, res, (float(origin[0]), float(origin[1]), 0.0), str(p), "ros")


def write_ros_map(
    path: PathLike,
    blocked: ArrayLike,
    resolution: float,
    *,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    image_format: Literal["pgm", "png"] = "pgm",
) -> tuple[Path, Path]:
    """Write a blocked map as a ROS ``map_server`` YAML and image (black = occupied).

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file; the image is written beside it with the same stem.
    blocked : array_like of bool, shape (width, height)
        ``[ix, iy]``, ``iy = 0`` the bottom row.
    resolution : float
        Metres per pixel.
    origin : tuple of float
        ``(x, y, yaw)``, yaw must be 0.
    image_format : {"pgm", "png"}

    Returns
    -------
    yaml_path, image_path : Path
    """
    p = Path(path)
    b = np.asarray(blocked, dtype=bool)
    img = np.where(b.T[::-1, :], 0, 254).astype(np.uint8)
    img_path = p.with_suffix(f".{image_format}")
    if image_format == "pgm":
        h, w = img.shape
        img_path.write_bytes(f"P5\n# uascollab\n{w} {h}\n255\n".encode() + img.tobytes())
    else:
        from PIL import Image

        Image.fromarray(img, mode="L").save(img_path)
    doc = {
        "image": img_path.name, "resolution": float(resolution),
        "origin": [float(v) for v in origin], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary",
    }
    p.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return p, img_path


# ------------------------------------------------------------------------ Moving AI


def read_movingai(path: PathLike) -> PixelMap:
    """Read a Moving AI benchmark ``.map`` file.

    Raises
    ------
    MapError
        A bad header, a row of the wrong length or an unknown character; the message
        names the file line and column (1-based).
    """
    p = Path(path)
    text = read_text_file(p, what="map file", error=MapError)
    if not text.isascii():
        at = next(i for i, ch in enumerate(text) if not ch.isascii())
        raise MapError(f"{p}: not an ASCII map file (a non-ASCII character at offset {at})")
    lines = text.splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) != 2 or parts[0].lower() not in ("type", "height", "width"):
            raise MapError(f"{p}: line {i + 1}: expected 'type', 'height', 'width' or 'map' "
                           f"(got {lines[i]!r})")
        header[parts[0].lower()] = parts[1]
        i += 1
    for key in ("type", "height", "width"):
        if key not in header:
            raise MapError(f"{p}: header: {key} missing")
    if header["type"] != "octile":
        raise MapError(f"{p}: type: only 'octile' maps exist (got {header['type']!r})")
    try:
        h, w = int(header["height"]), int(header["width"])
    except ValueError:
        raise MapError(f"{p}: height/width: not integers ({header})") from None
    if h < 1 or w < 1:
        raise MapError(f"{p}: height/width must be >= 1 (got {h} x {w})")
    rows = lines[i + 1 :]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != h:
        raise MapError(f"{p}: {len(rows)} map rows, height says {h}")
    free = np.zeros((h, w), dtype=bool)
    for r, row in enumerate(rows):
        line_no = i + 2 + r
        if len(row) != w:
            raise MapError(f"{p}: line {line_no} (map row {r + 1}) has {len(row)} "
                           f"characters, width says {w}")
        for c, ch in enumerate(row):
            if ch not in MOVINGAI_FREE:
                raise MapError(f"{p}: line {line_no} (map row {r + 1}), column {c + 1}: "
                               f"unknown terrain {ch!r} (known: {''.join(MOVINGAI_FREE)})")
        free[r] = [MOVINGAI_FREE[ch] for ch in row]
    blocked = np.ascontiguousarray(~free[::-1, :].T)
    blocked.setflags(write=False)
    return PixelMap(blocked, None, (0.0, 0.0, 0.0), str(p), "movingai")


def write_movingai(path: PathLike, blocked: ArrayLike) -> Path:
    """Write a blocked map (``[ix, iy]``, ``iy = 0`` bottom) as a Moving AI ``.map``
    (``.`` free, ``@`` blocked)."""
    p = Path(path)
    b = np.asarray(blocked, dtype=bool)
    w, h = b.shape
    rows = ["".join("@" if v else "." for v in row) for row in b.T[::-1, :]]
    p.write_text(f"type octile\nheight {h}\nwidth {w}\nmap\n" + "\n".join(rows) + "\n",
                 encoding="ascii")
    return p


# --------------------------------------------------------------------- aggregation


def read_map(path: PathLike) -> PixelMap:
    """Read a map by its suffix: ``.yaml``/``.yml`` (ROS) or ``.map`` (Moving AI)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_ros_map(p)
    if suffix == ".map":
        return read_movingai(p)
    raise MapError(f"{p}: unknown map format {suffix!r} (expected a ROS .yaml or a "
                   "Moving AI .map)")
