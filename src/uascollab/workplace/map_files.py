"""Reading and writing occupancy-map files: ROS ``map_server`` YAML (PGM/PNG) and Moving
AI ``.map``, as :class:`PixelMap` (the format rules are in :mod:`uascollab.workplace.maps`).
"""

from __future__ import annotations

import io
import math
import os
import stat
import struct
import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ResourceError, ScenarioError, short_repr
from uascollab.inputs import read_bytes_file, read_text_file
from uascollab.resources import check_memory
from uascollab.yamlsafe import (
    MAX_NESTING,
    RecursiveAliasError,
    SafeYamlLoader,
    duplicate_keys,
    expanded_nodes,
    nesting_depth,
    yaml_error_where,
)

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

#: Largest side of a map image, pixels, checked from the image header before any pixel
#: is decoded; the same bound as a scenario grid's side
#: (``uascollab.scenario.schema.MAX_CELLS_PER_AXIS``).
MAX_PIXELS_PER_AXIS = 10_000

#: Most nodes a ROS map YAML may have once its aliases are expanded (a real one has
#: about a dozen); a guard against "billion laughs" documents.
MAX_MAP_YAML_NODES = 10_000

#: Longest value quoted in a message, characters (as for scenario files).
MAX_QUOTED_CHARS = 80

#: Working memory per image pixel while a ROS map is read, bytes (the decoded image,
#: its colour and alpha as float64, the occupancy, the masks), for the memory check.
_BYTES_PER_PIXEL = 48

#: Longest ``image`` file name accepted, characters (Linux ``PATH_MAX``).
_MAX_PATH_CHARS = 4096

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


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
    image : str or None
        The image file a ROS map names (``None`` for Moving AI).
    first_row_line : int or None
        Moving AI: the 1-based file line of the top map row (the header may have 3 or
        4 lines); ``None`` for ROS.
    """

    blocked: NDArray[np.bool_]
    resolution: float | None
    origin: tuple[float, float, float]
    source: str
    kind: Literal["ros", "movingai"]
    image: str | None = None
    first_row_line: int | None = None

    @property
    def width(self) -> int:
        """Pixels (characters) along x."""
        return int(self.blocked.shape[0])

    @property
    def height(self) -> int:
        """Pixels (characters) along y."""
        return int(self.blocked.shape[1])


# --------------------------------------------------------------------------- helpers


def short_value(value: object, limit: int = MAX_QUOTED_CHARS) -> str:
    """A bounded ``repr`` of a value for error messages (:func:`uascollab.errors.short_repr`)."""
    return short_repr(value, limit)


def load_map_yaml(text: str, path: PathLike) -> object:
    """Parse the text of a ROS map YAML file safely.

    The document is composed first and refused, without being built, when it is nested
    too deeply, has a recursive alias, or has more than :data:`MAX_MAP_YAML_NODES`
    nodes once its aliases are expanded (a "billion laughs" document); values that
    cannot be built (an integer past Python's digit limit) are refused too.

    Parameters
    ----------
    text : str
        The file's text.
    path : str or os.PathLike
        The file, for messages.

    Returns
    -------
    object
        The document (``None`` when empty).

    Raises
    ------
    MapError
        Naming the file (and the line where known), never quoting it.
    """
    p = Path(path)
    try:  # the guards of every YAML input (uascollab.yamlsafe)
        if nesting_depth(text) > MAX_NESTING:
            raise MapError(f"{p}: not a readable YAML file: nested too deeply (more than "
                           f"{MAX_NESTING} levels)")
        loader = SafeYamlLoader(text)
        try:
            root = loader.get_single_node()
            if root is None:
                return None
            if expanded_nodes(root, MAX_MAP_YAML_NODES) > MAX_MAP_YAML_NODES:
                raise MapError(f"{p}: not a readable YAML file: more than "
                               f"{MAX_MAP_YAML_NODES:,} nodes once its aliases are expanded "
                               "(a ROS map has about 12)")
            duplicates = duplicate_keys(root, str(p))
            if duplicates:
                raise MapError(duplicates[0])
            return loader.construct_document(root)
        finally:
            loader.dispose()
    except MapError:
        raise
    except RecursiveAliasError as exc:
        raise MapError(f"{p}:{exc.line}: not a readable YAML file: a recursive alias (a node "
                       "that contains itself)") from None
    except RecursionError:
        raise MapError(f"{p}: not a readable YAML file: nested too deeply") from None
    except yaml.YAMLError as exc:  # the line and the problem, no text of the file
        line_no, problem = yaml_error_where(exc, text)
        line = f":{line_no}" if line_no is not None else ""
        raise MapError(f"{p}{line}: not a readable YAML file: "
                       f"{short_value(str(problem), 200)[1:-1]}") from None
    except (ValueError, OverflowError, TypeError) as exc:  # int digit limit, bad date, ...
        raise MapError(f"{p}: not a readable YAML file: a value cannot be read "
                       f"({short_value(str(exc), 120)[1:-1]})") from None


def map_yaml_top_keys(text: str) -> list[str]:
    """The top-level keys of a YAML document that are plain strings, read from the
    parser's events (no document is built: aliases and huge numbers cost nothing).
    Keys up to the first syntax error, or up to nesting 64 levels deep, are returned.

    Parameters
    ----------
    text : str
        YAML text.

    Returns
    -------
    list of str
        In file order; empty if the document is not a mapping.
    """
    keys: list[str] = []
    depth = 0
    items = 0  # nodes begun directly inside the root mapping (key, value, key, ...)
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(ev, yaml.DocumentEndEvent):
                break
            begins = isinstance(ev, yaml.ScalarEvent | yaml.AliasEvent
                                | yaml.CollectionStartEvent)
            if depth == 0 and isinstance(ev, yaml.CollectionStartEvent):
                if not isinstance(ev, yaml.MappingStartEvent):
                    return []
            elif depth == 1 and begins:
                if items % 2 == 0 and isinstance(ev, yaml.ScalarEvent) and ev.value:
                    keys.append(ev.value)
                items += 1
            if isinstance(ev, yaml.CollectionStartEvent):
                depth += 1
                if depth > 64:  # far deeper than any map; the scanner slows down
                    break
            elif isinstance(ev, yaml.CollectionEndEvent):
                depth -= 1
                if depth == 0:
                    break
    except (yaml.YAMLError, RecursionError):
        pass
    return keys


# ---------------------------------------------------------------------------- images


def _too_large(path: Path, width: int, height: int, what: str = "image") -> None:
    """Refuse an image (or a Moving AI map, ``what="map"``) over
    :data:`MAX_PIXELS_PER_AXIS` or the memory limit, from its header size, before any
    pixel is decoded."""
    unit = "pixels" if what == "image" else "characters"
    if width > MAX_PIXELS_PER_AXIS or height > MAX_PIXELS_PER_AXIS:
        raise MapError(f"{path}: the {what} is {width}x{height} {unit}; at most "
                       f"{MAX_PIXELS_PER_AXIS} {unit} per axis are supported "
                       "(downsample the map, see docs/maps.md)")
    try:
        check_memory(float(width) * float(height) * _BYTES_PER_PIXEL,
                     f"reading the {width}x{height}-{unit[:-1]} map {what}")
    except ResourceError as exc:
        raise MapError(f"{path}: {exc}") from None


def _pgm_int(token: bytes) -> int | None:
    """A PGM header or pixel token as a non-negative integer (ASCII digits only)."""
    if not token.isdigit() or len(token) > 18:
        return None
    return int(token)


def _read_pnm(path: Path, data: bytes) -> tuple[NDArray[np.float64], float]:
    """A PGM (P2 text or P5 binary) image as its values (floats 0..maxval), shape (rows,
    cols), and maxval."""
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
        raise MapError(f"{path}: not a greyscale PGM (magic {short_value(magic, 20)}, "
                       "expected P2 or P5)")
    numbers = [_pgm_int(t) for t in tokens[1:]]
    if any(v is None for v in numbers):
        shown = ", ".join(short_value(t.decode("latin-1"), 20) for t in tokens[1:4])
        raise MapError(f"{path}: PGM header's width, height and maxval must be "
                       f"non-negative integers, got {shown}")
    width, height, maxval = (int(v) for v in numbers if v is not None)
    if width < 1 or height < 1 or not 0 < maxval < 65536:
        raise MapError(f"{path}: PGM size {width}x{height} or maxval {maxval} out of range")
    _too_large(path, width, height)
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
        ints = [_pgm_int(w) for w in words[:n]]
        bad_at = next((i for i, v in enumerate(ints) if v is None), None)
        if bad_at is not None:
            word = short_value(words[bad_at].decode("ascii", "replace"), 30)
            raise MapError(f"{path}: PGM pixel (image row {bad_at // width}, column "
                           f"{bad_at % width}) is {word}, not a non-negative integer")
        values = np.array(ints, dtype=np.float64)
    img = values.reshape(height, width)
    bad = np.argwhere(img > maxval)
    if len(bad):
        r, c = (int(v) for v in bad[0])
        raise MapError(f"{path}: pixel (image row {r}, column {c}) is {int(img[r, c])}, "
                       f"above maxval {maxval}")
    return img, float(maxval)


def _png_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG's IHDR chunk, ``None`` if ``data`` is not a PNG."""
    if len(data) < 24 or data[:8] != _PNG_SIGNATURE or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


#: Samples per pixel of each PNG colour type (grey, RGB, palette, grey + alpha, RGBA).
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
#: Adam7 passes: first column, first row, column step, row step.
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4),
          (1, 0, 2, 2), (0, 1, 1, 2))


@dataclass(frozen=True)
class _PngLayout:
    """What a PNG's chunks say, read without Pillow."""

    bit_depth: int
    colour_type: int
    grey_key: int | None  # the tRNS grey colour key (colour type 0), raw sample value


def _png_layout(path: Path, data: bytes, yaml_path: Path) -> _PngLayout:
    """Check that the PNG's image data holds every pixel its header promises.

    Pillow fills missing rows with zeros without a word when the compressed data ends
    early but the file ends properly (an audit: 1,500 pixels of a ``negate: 1`` map read
    as free); the data is decompressed here in bounded pieces and its length compared
    with the header's (non-interlaced and Adam7).

    Raises
    ------
    MapError
        Naming the image and where its data ends.
    """
    shown = short_value(path.name)
    width, height = struct.unpack(">II", data[16:24])
    bit_depth, colour_type, interlace = data[24], data[25], data[28]
    channels = _PNG_CHANNELS.get(colour_type)
    if channels is None:
        raise MapError(f"{yaml_path}: image: {shown}: unknown PNG colour type {colour_type}")
    bits = channels * bit_depth

    def row_bytes(w: int) -> int:
        return 1 + (w * bits + 7) // 8  # the filter byte and the packed samples

    if interlace:
        passes = [(-(-(height - y0) // dy), -(-(width - x0) // dx))
                  for x0, y0, dx, dy in _ADAM7]
        expected = sum(h * row_bytes(w) for h, w in passes if h > 0 and w > 0)
    else:
        expected = height * row_bytes(width)
    if width == 0 or height == 0:
        raise MapError(f"{yaml_path}: image: {shown}: the PNG header gives a {width}x{height} "
                       "image; a map needs at least one pixel")
    pos, idat, grey_key = 8, bytearray(), None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        crc = data[pos + 8 + length:pos + 12 + length]
        if len(crc) == 4 and zlib.crc32(kind + body) != struct.unpack(">I", crc)[0]:
            name = kind.decode("latin-1") if kind.isalpha() else repr(kind)
            raise MapError(f"{yaml_path}: image: {shown}: the PNG chunk {name} at byte {pos} "
                           "has a wrong checksum; the file is damaged")
        if kind == b"IDAT":
            idat += body
        elif kind == b"tRNS" and colour_type == 0 and len(body) >= 2:
            (grey_key,) = struct.unpack(">H", body[:2])
        elif kind == b"IEND":
            break
        pos += 12 + length
    got = 0
    try:
        inflate = zlib.decompressobj()
        chunk = inflate.decompress(bytes(idat), 1 << 20)
        while chunk:
            got += len(chunk)
            if got > expected:
                break
            chunk = inflate.decompress(inflate.unconsumed_tail, 1 << 20)
    except zlib.error as exc:
        raise MapError(f"{yaml_path}: image: {shown} cannot be read as a PNG: its compressed "
                       f"pixel data is corrupt ({exc})") from None
    if got < expected:
        where = (f"within image row {got // row_bytes(width)} of {height}" if not interlace
                 else f"after {got} of {expected} bytes (interlaced)")
        raise MapError(f"{yaml_path}: image: {shown}: the PNG's pixel data ends early, "
                       f"{where}; the file is truncated or damaged")
    return _PngLayout(int(bit_depth), int(colour_type), grey_key)


def _read_png(path: Path, data: bytes, yaml_path: Path
              ) -> tuple[NDArray[np.float64], float, NDArray[np.float64] | None]:
    """Colour average (0..full scale), the full scale (255, or 65535 for 16-bit grey) and
    alpha (0..255) of a PNG's bytes, shapes (rows, cols).

    The alpha is ``None`` when the image has no alpha channel (grey, RGB or palette
    without a ``tRNS`` transparency); a ``tRNS`` colour key or palette transparency is
    an alpha channel, as for ``map_server``'s image libraries.
    """
    size = _png_size(data)
    if size is None:
        raise MapError(f"{yaml_path}: image: {short_value(path.name)} is not a PNG file "
                       "(no PNG signature and header)")
    _too_large(path, *size)
    layout = _png_layout(path, data, yaml_path)
    if layout.bit_depth == 16 and layout.colour_type in (2, 4, 6):
        kind = {2: "RGB", 4: "grey + alpha", 6: "RGBA"}[layout.colour_type]
        raise MapError(
            f"{yaml_path}: image: {short_value(path.name)} is a 16-bit {kind} PNG, which "
            "the image library here reads at 8 bits per sample while nav2's map_server "
            "uses all 16 (ROS 1's uses 8), so pixels near a threshold could be read "
            "either way; save it as an 8-bit image or as 16-bit grey without alpha")
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            # the size is checked above, against a lower limit than Pillow's
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data), formats=["PNG"]) as im:
                im.load()
                mode = im.mode
                if mode in ("I;16", "I;16B", "I;16L", "I"):
                    arr = np.asarray(im, dtype=np.float64)
                    # Pillow 10.0 opens 16-bit grey as mode "I" (newer ones as I;16): the file's
                    # bit depth, not the mode, gives the full scale
                    sixteen = mode.startswith("I;16") or layout.bit_depth == 16
                    top = 65535.0 if sixteen else float(max(arr.max(), 1.0))
                    key = im.info.get("transparency")
                    if isinstance(key, int):  # a 16-bit grey tRNS colour key
                        return arr, top, np.where(arr == key, 0.0, 255.0)
                    return arr, top, None
                if layout.grey_key is not None and layout.bit_depth < 8:
                    # a 1-, 2- or 4-bit grey tRNS key: Pillow gives the pixels as 0..255
                    # and the key as a raw sample (2, 4 bits) or not at all (1 bit)
                    grey = np.asarray(im.convert("L"), dtype=np.float64)
                    key = layout.grey_key * 255 // ((1 << layout.bit_depth) - 1)
                    return grey, 255.0, np.where(grey == key, 0.0, 255.0)
                if mode == "1":  # bilevel: 0/1 as black/white, not 0/1 out of 255
                    conv = im.convert("L")
                elif mode in ("L", "RGB") and "transparency" in im.info:
                    conv = im.convert("RGBA")  # a tRNS colour key: that colour is transparent
                elif mode in ("L", "LA", "RGB", "RGBA"):
                    conv = im
                elif "transparency" in im.info or mode.endswith("A"):
                    conv = im.convert("RGBA")  # palette (P, PA) with transparency
                else:  # palette without transparency and anything else: via RGB
                    conv = im.convert("RGB")
                mode = conv.mode
                arr8 = np.asarray(conv)
    except (Image.DecompressionBombError, UnidentifiedImageError, OSError, ValueError,
            SyntaxError, EOFError, struct.error, zlib.error) as exc:
        raise MapError(f"{yaml_path}: image: {short_value(path.name)} cannot be read as a "
                       f"PNG: {short_value(str(exc), 120)[1:-1]}") from None
    if arr8.ndim == 2:
        return arr8.astype(np.float64), 255.0, None
    if mode == "LA":  # grey + alpha: as map_server sees it, R = G = B = grey
        arr8 = np.stack([arr8[..., 0]] * 3 + [arr8[..., 1]], axis=-1)
        mode = "RGBA"
    has_alpha = mode == "RGBA"
    colour = arr8[..., :-1] if has_alpha else arr8
    if not has_alpha:
        return colour.mean(axis=-1, dtype=np.float64), 255.0, None
    return colour.mean(axis=-1, dtype=np.float64), 255.0, arr8[..., -1].astype(np.float64)


def _read_image(path: Path, yaml_path: Path
                ) -> tuple[NDArray[np.float64], float, NDArray[np.float64] | None]:
    """Colour average (0..full scale), the full scale (255, a PGM's maxval, 65535) and
    alpha (0..255, ``None`` without an alpha channel) of an image, shapes (rows, cols)."""
    shown = short_value(str(path))
    suffix = path.suffix.lower()
    try:
        st = path.stat()
    except FileNotFoundError:
        raise MapError(f"{yaml_path}: image: no such file {shown}") from None
    except OSError as exc:
        raise MapError(f"{yaml_path}: image: cannot read {shown} "
                       f"({exc.strerror or type(exc).__name__})") from None
    if stat.S_ISDIR(st.st_mode):
        raise MapError(f"{yaml_path}: image: {shown} is a folder, not an image file")
    if not stat.S_ISREG(st.st_mode):
        raise MapError(f"{yaml_path}: image: {shown} is a device, pipe or socket, not an "
                       "image file")
    if suffix not in (".pgm", ".pnm", ".png"):
        raise MapError(f"{yaml_path}: image: {short_value(path.name)} is neither PGM nor PNG")
    try:
        data = read_bytes_file(path, what="map image", error=MapError)
    except MapError as exc:
        msg = exc.messages[0].removeprefix(f"{path}: ")
        raise MapError(f"{yaml_path}: image: {shown}: {msg}") from None
    if suffix == ".png":
        return _read_png(path, data, yaml_path)
    return (*_read_pnm(path, data), None)


# ------------------------------------------------------------------------------ ROS


def _ros_field_errors(doc: dict[object, object], path: Path) -> None:
    for key in doc:
        if key not in ROS_FIELDS:
            raise MapError(f"{path}: {short_value(str(key))[1:-1]}: unknown field of a ROS map "
                           f"(known: {', '.join(ROS_FIELDS)})")
    for key, required in ROS_FIELDS.items():
        if required and key not in doc:
            raise MapError(f"{path}: {key}: required field missing (a ROS map YAML has "
                           f"{', '.join(k for k, req in ROS_FIELDS.items() if req)})")


def _finite(v: object, key: str, path: Path) -> float:
    """``v`` as a finite float, or a :class:`MapError` naming ``key``."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MapError(f"{path}: {key}: expected a number (got {short_value(v)})")
    try:
        f = float(v)
    except OverflowError:  # an int too large for a float
        f = math.inf
    if not math.isfinite(f):
        raise MapError(f"{path}: {key}: expected a finite number (got {short_value(v)})")
    return f


def _number(doc: dict[object, object], key: str, path: Path) -> float:
    return _finite(doc[key], key, path)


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
        Unreadable files, a missing, unknown or out-of-range field, a rotated origin,
        YAML that is nested too deeply or whose aliases expand too far, an image over
        :data:`MAX_PIXELS_PER_AXIS` pixels per axis (checked from its header).
    """
    p = Path(path)
    text = read_text_file(p, what="map file", error=MapError)
    doc = load_map_yaml(text, p)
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
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"{p}: origin: expected [x, y, yaw] numbers (got {short_value(origin)})")
    ox, oy, yaw = (_finite(v, f"origin[{i}]", p) for i, v in enumerate(origin))
    if yaw != 0.0:
        raise MapError(f"{p}: origin: a rotated map (yaw {yaw!r}) is not supported; "
                       "rotate the image instead")
    negate = doc["negate"]
    if isinstance(negate, bool | float) or negate not in (0, 1):  # True == 1: refused
        raise MapError(f"{p}: negate: expected 0 or 1 (got {short_value(negate)})")
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode not in ROS_MODES:
        raise MapError(f"{p}: mode: expected one of {', '.join(ROS_MODES)} "
                       f"(got {short_value(mode)})")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapError(f"{p}: image: expected a file name (got {short_value(image)})")
    if len(image) > _MAX_PATH_CHARS or "\x00" in image:
        raise MapError(f"{p}: image: not a usable file name ({len(image):,} characters"
                       f"{', with a NUL' if chr(0) in image else ''})")
    img_path = Path(image) if Path(image).is_absolute() else p.parent / image
    x, top, alpha = _read_image(img_path, p)
    if mode == "trinary" and alpha is not None:
        # map_server (ROS 1 and nav2) averages alpha in with R, G and B in trinary mode
        # whenever the image has an alpha channel, opaque pixels included
        x, top = (3.0 * (x * (255.0 / top)) + alpha) / 4.0, 255.0
    if mode == "raw":
        value = np.floor(x * (255.0 / top) + 0.5)  # nav2 rounds the value (0..255)
        free_px = (value <= 100.0) & (value / 100.0 < free)
    else:
        # one division of the pixel's integer value by the full scale: a value exactly
        # at a threshold (25 of maxval 100 against 0.25) compares equal; scaling to
        # 0..255 first read it as 0.25000000000000006 or 0.24999999999999997
        prob = x / top if negate else (top - x) / top
        free_px = prob < free
        if mode == "scale" and alpha is not None:
            free_px &= alpha >= 255.0
    blocked = ~free_px[::-1, :].T  # image rows top-down -> [ix, iy] bottom-up
    blocked = np.ascontiguousarray(blocked)
    blocked.setflags(write=False)
    return PixelMap(blocked, res, (ox, oy, 0.0), str(p), "ros", str(img_path))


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

    The header is ``type octile``, ``height H``, ``width W`` (any order) and ``map``;
    the ``type`` line may be left out (octile is the only type, and several MAPF
    collections omit it). A leading UTF-8 byte-order mark and blanks at the end of a
    row are skipped.

    Raises
    ------
    MapError
        A bad or repeated header line, a row of the wrong length or an unknown
        character; the message names the file line and column (1-based).
    """
    p = Path(path)
    text = read_text_file(p, what="map file", error=MapError).removeprefix("\ufeff")
    if not text.isascii():
        at = next(i for i, ch in enumerate(text) if not ch.isascii())
        raise MapError(f"{p}: not an ASCII map file (a non-ASCII character at offset {at})")
    # lines end at LF (CR LF too), not at the vertical tab, form feed or the other
    # characters str.splitlines() also splits at: those are unknown terrain in a row
    lines = [line.removesuffix("\r") for line in text.split("\n")]
    if lines and lines[-1] == "":
        lines.pop()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) != 2 or parts[0].lower() not in ("type", "height", "width"):
            raise MapError(f"{p}: line {i + 1}: expected 'type', 'height', 'width' or 'map' "
                           f"(got {short_value(lines[i], 60)})")
        if parts[0].lower() in header:
            raise MapError(f"{p}: line {i + 1}: a second {parts[0].lower()!r} line")
        header[parts[0].lower()] = parts[1]
        i += 1
    if i == len(lines):
        raise MapError(f"{p}: header: the 'map' line that starts the rows is missing")
    for key in ("height", "width"):
        if key not in header:
            raise MapError(f"{p}: header: {key} missing")
    header.setdefault("type", "octile")
    if header["type"].lower() != "octile":
        raise MapError(f"{p}: type: only 'octile' maps exist (got {header['type']!r})")
    for key in ("height", "width"):  # ASCII digits: int() also takes "1_1" and "٣"
        if not (header[key].isascii() and header[key].isdigit()) or len(header[key]) > 9:
            raise MapError(f"{p}: {key}: expected a whole number of characters (got "
                           f"{short_value(header[key], 30)})")
    h, w = int(header["height"]), int(header["width"])
    if h < 1 or w < 1:
        raise MapError(f"{p}: height/width must be >= 1 (got {h} x {w})")
    _too_large(p, w, h, what="map")
    rows = [row.rstrip(" \t") for row in lines[i + 1 :]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != h:
        raise MapError(f"{p}: {len(rows)} map rows, height says {h}")
    first_line = i + 2  # the 1-based file line of map row 1
    for r, row in enumerate(rows):
        if len(row) != w:
            raise MapError(f"{p}: line {first_line + r} (map row {r + 1}) has {len(row)} "
                           f"characters, width says {w}")
    # one table lookup over all characters (a per-character loop took 74 s on 8000 x 8000)
    lookup = np.full(128, -1, dtype=np.int8)
    for ch, is_free in MOVINGAI_FREE.items():
        lookup[ord(ch)] = int(is_free)
    codes = lookup[np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8)]
    if codes.size and codes.min() < 0:
        r, c = divmod(int(np.argmax(codes < 0)), w)
        raise MapError(f"{p}: line {first_line + r} (map row {r + 1}), column {c + 1}: "
                       f"unknown terrain {rows[r][c]!r} (known: {''.join(MOVINGAI_FREE)})")
    free = codes.reshape(h, w).astype(bool)
    blocked = np.ascontiguousarray(~free[::-1, :].T)
    blocked.setflags(write=False)
    return PixelMap(blocked, None, (0.0, 0.0, 0.0), str(p), "movingai",
                    first_row_line=first_line)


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
    if p.is_dir():
        raise MapError(f"{p}: is a folder; give a map file (a ROS .yaml or a Moving AI "
                       ".map)")
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_ros_map(p)
    if suffix == ".map":
        return read_movingai(p)
    raise MapError(f"{p}: unknown map format {suffix!r} (expected a ROS .yaml or a "
                   "Moving AI .map)")
