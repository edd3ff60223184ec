"""Reading input files safely: regular files only, with a size cap, UTF-8 text.

Every file the project reads on a user's behalf (scenario files, pedestrian recordings,
the ``intent-eval`` input, map files) goes through :func:`read_text_file` (or
:func:`read_bytes_file` for binary images), which

- refuses anything that is not a regular file (a folder, ``/dev/zero``,
  ``/dev/urandom``, a named pipe, a socket), so a device can never be read until memory
  runs out;
- reads at most the size cap (:data:`DEFAULT_MAX_INPUT_MB` MiB, or the
  ``UASCOLLAB_MAX_INPUT_MB`` environment variable) plus one byte, so a file that grows
  or whose size the system does not report (``/proc`` files) is still bounded;
- decodes UTF-8 and, when that fails, names the byte offset only: no part of a file
  that could not be read is ever quoted in a message.

How a scenario names another file is decided here once: :func:`scenario_path` is the
``grid.map`` rule (a relative path is relative to the scenario file's folder), and
:func:`beside_or_current` adds the fallback of the files that scenarios used to name
relative to the current folder (a vehicle ``params`` file, a recording's ``file``).
"""

from __future__ import annotations

import logging
import os
import stat
from pathlib import Path

from uascollab.errors import InputFileError, UascollabError
from uascollab.resources import env_mebibytes

log = logging.getLogger(__name__)

#: Default size cap of an input file, MiB (override: ``UASCOLLAB_MAX_INPUT_MB``).
DEFAULT_MAX_INPUT_MB: float = 64.0

#: Environment variable overriding :data:`DEFAULT_MAX_INPUT_MB`.
MAX_INPUT_ENV = "UASCOLLAB_MAX_INPUT_MB"


PathLike = str | os.PathLike[str]


def file_sha256(path: PathLike) -> str | None:
    """SHA-256 of a file's bytes, read in 1 MiB blocks; ``None`` if it cannot be read."""
    import hashlib

    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def scenario_path(path: PathLike, base_dir: PathLike | None) -> Path:
    """A file named in a scenario, made absolute: the ``grid.map`` rule.

    Parameters
    ----------
    path : str or os.PathLike
        The path as written (``~`` is expanded).
    base_dir : str or os.PathLike or None
        The scenario file's folder; ``None`` (a scenario that is not a file) leaves a
        relative path relative to the current folder.

    Returns
    -------
    pathlib.Path
        Absolute, its folder normalised (``Path.resolve``) but a symbolic link to a file
        kept as the link: an output folder holding the link is then refused as
        holding an input (the resolved target lay elsewhere, so ``run --force`` replaced
        the link), and a ROS map's ``image`` is looked for beside the link, as nav2's
        ``map_server`` does (the folder of the YAML path as given).

    Examples
    --------
    >>> str(scenario_path("maps/hall.yaml", "/site"))
    '/site/maps/hall.yaml'
    >>> str(scenario_path("/data/hall.yaml", "/site"))
    '/data/hall.yaml'
    """
    p = Path(path).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    if "\x00" in str(p):
        raise ValueError("embedded null byte")  # as the system would refuse it
    if p.name in ("", ".", ".."):
        return p.resolve()
    return p.parent.resolve() / p.name


def beside_or_current(path: str, base_dir: PathLike | None) -> str:
    """A relative file name of a scenario: beside the scenario when the file is there
    (:func:`scenario_path`, as ``grid.map``), else ``path`` unchanged (the current
    folder, as such files were read before).

    Parameters
    ----------
    path : str
        The path as written; an absolute one is returned unchanged.
    base_dir : str or os.PathLike or None
        The scenario file's folder (``None``: ``path`` is returned unchanged).

    Returns
    -------
    str
        The absolute path of the file beside the scenario, or ``path``.
    """
    if base_dir is None or Path(path).expanduser().is_absolute():
        return path
    try:
        beside = scenario_path(path, base_dir)
        return str(beside) if beside.is_file() else path
    except (OSError, ValueError):  # a name the filesystem refuses: the reader says so
        return path


def max_input_bytes() -> int:
    """The input size cap in bytes (:data:`MAX_INPUT_ENV` or the default).

    Raises
    ------
    InputFileError
        If the environment variable is not a positive number.
    """
    cap = env_mebibytes(MAX_INPUT_ENV, InputFileError)
    return int(DEFAULT_MAX_INPUT_MB * 2**20) if cap is None else cap


def read_bytes_file(
    path: str | os.PathLike[str],
    *,
    what: str = "input file",
    error: type[UascollabError] = InputFileError,
    max_bytes: int | None = None,
) -> bytes:
    """The bytes of a regular file no larger than the input size cap (see
    :func:`read_text_file`, of which this is the part before decoding)."""
    p = Path(path)
    cap = max_input_bytes() if max_bytes is None else int(max_bytes)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(f"{p}: no such file") from None
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror or type(exc).__name__})") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{p}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{p}: is a device, pipe or socket, not a regular file; a {what} must be "
                    "a regular file")
    if st.st_size > cap:
        raise error(_too_big(p, what, st.st_size, cap))
    try:
        with open(p, "rb") as fh:
            data = fh.read(cap + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror or type(exc).__name__})") from None
    if len(data) > cap:
        raise error(_too_big(p, what, None, cap))
    return data


def read_text_file(
    path: str | os.PathLike[str],
    *,
    what: str = "input file",
    error: type[UascollabError] = InputFileError,
    max_bytes: int | None = None,
) -> str:
    """The UTF-8 text of a regular file no larger than the input size cap.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"scenario file"``, ``"recording"``).
    error : type of UascollabError
        Exception class raised (for example :class:`~uascollab.errors.ScenarioError`);
        it is called with one message string.
    max_bytes : int, optional
        Size cap; default :func:`max_input_bytes`.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    UascollabError
        Of class ``error``: the file is missing, not a regular file, unreadable, larger
        than the cap, or not UTF-8. The message names the file and never quotes it.
    """
    p = Path(path)
    data = read_bytes_file(p, what=what, error=error, max_bytes=max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        utf16 = data[:2] in (b"\xff\xfe", b"\xfe\xff")  # a UTF-16 byte-order mark
        hint = "; it is UTF-16 text: save it as UTF-8" if utf16 else ""
        raise error(f"{p}: the {what} is not UTF-8 text (invalid byte at offset "
                    f"{exc.start}){hint}") from None
    if "\x00" in text:
        raise error(f"{p}: the {what} is binary, not text (a NUL byte at offset "
                    f"{data.index(0)})")
    log.debug("read %s %s (%d bytes)", what, p, len(data))
    return text


def _too_big(p: Path, what: str, size: int | None, cap: int) -> str:
    have = f"{size / 2**20:.1f} MiB" if size is not None else "more than the cap"
    return (f"{p}: the {what} is too large ({have}; the limit is {cap / 2**20:g} MiB, "
            f"set {MAX_INPUT_ENV} to change it)")
