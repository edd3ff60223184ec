"""Output folders that are never left half-written and never take a user's files.

Work is written into a hidden temporary sibling folder, which replaces the target only
when everything succeeded; on any error, on Ctrl-C (SIGINT) and on SIGTERM the
temporary folder is removed and an existing target is left as it was. Every output
folder gets the file :data:`OUTPUT_MARKER`, and ``--force`` replaces only a folder that
holds it: a folder of the user's own is never deleted.

Some folders are never used as an output folder, whatever ``--force`` says, because
replacing them would delete what the user is working in (:func:`unsafe_output_reason`):
the current folder or any folder above it, the home folder or any folder above it, the
filesystem root, and a folder holding one of the command's input files (the scenario
and every file it references, :func:`uascollab.scenario.inputs.scenario_input_files`).
Whether the location can be written, and whether its name and the temporary names
derived from it fit the filesystem's limits, is checked (by creating and removing a
probe folder) before any computation starts, and so is whether an existing folder can
be replaced by a rename at the end (:func:`replace_blocker`: a mount point, an
immutable or append-only folder, another user's folder in a sticky folder).

Output *files* (``fleet-campaign --out FILE.json``) follow the same rules:
:func:`check_output_file` refuses an input file, a folder or device, and a location that
cannot be written, before any work; :func:`atomic_write_text` writes a temporary sibling
file and renames it over the target.
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path
from types import FrameType
from typing import Any

from uascollab.errors import OutputDirError

log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM (see :func:`sigterm_raises`), so that every
    ``finally`` and cleanup handler runs as on Ctrl-C."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    try:
        previous: Any = signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):  # pragma: no cover - no signals here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def default_run_dir(root: str | Path = "runs", prefix: str = "run") -> Path:
    """A fresh folder name under ``root``: ``runs/run-YYYYmmdd-HHMMSS[-N]``."""
    base = Path(root) / f"{prefix}-{datetime.now():%Y%m%d-%H%M%S}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def _resolved(p: PathLike) -> Path:
    return Path(os.path.abspath(Path(p).expanduser())).resolve()


#: Characters the temporary names add to the output's name: ``.NAME.tmp-XXXXXXXX`` and
#: ``.NAME.old-XXXXXXXX`` (a dot, a five-character tag, :mod:`tempfile`'s eight random
#: characters).
TEMP_NAME_EXTRA = 1 + len(".tmp-") + 8

_DEFAULT_NAME_MAX = 255
_DEFAULT_PATH_MAX = 4096


def _pathconf(start: Path, name: str, default: int) -> int:
    """``os.pathconf(name)`` of the nearest existing folder at or above ``start``."""
    for q in (start, *start.parents):
        try:
            if q.is_dir():
                return int(os.pathconf(q, name))
        except (OSError, ValueError):
            continue
    return default


def check_path_names(out: PathLike, *, what: str = "--out") -> None:
    """Raise :class:`OutputDirError` if ``out`` or its temporary names are too long.

    Every component of the absolute path must fit the filesystem's name limit
    (``os.pathconf(..., "PC_NAME_MAX")``, else 255 bytes), the last one with the
    :data:`TEMP_NAME_EXTRA` characters of the temporary sibling names added, and the
    whole path (with those characters) the path limit (``PC_PATH_MAX``, else 4096).

    Parameters
    ----------
    out : path
        The output folder or file.
    what : str
        How the path is named in the message (``"--out"``).

    Raises
    ------
    OutputDirError
        Naming the path, the component's length in bytes and the limit.
    """
    text = os.fspath(out)
    if "\x00" in text:
        raise OutputDirError(f"{what} {text!r}: a file name cannot contain a NUL character")
    target = Path(os.path.abspath(Path(text).expanduser()))
    name_max = _pathconf(target.parent, "PC_NAME_MAX", _DEFAULT_NAME_MAX)
    path_max = _pathconf(target.parent, "PC_PATH_MAX", _DEFAULT_PATH_MAX)
    shown = text if len(text) <= 80 else text[:77] + "..."
    parts = target.parts[1:]
    for i, part in enumerate(parts):
        n = len(os.fsencode(part))
        last = i == len(parts) - 1
        limit = name_max - TEMP_NAME_EXTRA if last else name_max
        if n > limit:
            extra = (f" ({TEMP_NAME_EXTRA} bytes are kept for the temporary name "
                     f"'.NAME.tmp-XXXXXXXX')" if last else "")
            raise OutputDirError(
                f"{what} {shown}: {os.strerror(errno.ENAMETOOLONG)}: the name "
                f"{part[:40]!r}{'...' if len(part) > 40 else ''} is {n} bytes long; at "
                f"most {limit} bytes here{extra}")
    total = len(os.fsencode(str(target))) + TEMP_NAME_EXTRA
    if total >= path_max:
        raise OutputDirError(f"{what} {shown}: {os.strerror(errno.ENAMETOOLONG)}: the path "
                             f"is {total - TEMP_NAME_EXTRA} bytes long; at most "
                             f"{path_max - 1 - TEMP_NAME_EXTRA} bytes here")


def _input_paths(f: PathLike) -> list[Path]:
    """An input file as the paths that name it: fully resolved, and with only its folder
    resolved (a symbolic link named as input lives in that folder)."""
    out: list[Path] = []
    try:
        out.append(_resolved(f))
        lexical = Path(os.path.abspath(Path(f).expanduser()))
        out.append(lexical.parent.resolve() / lexical.name)
    except (OSError, RuntimeError, ValueError):
        pass
    return out


def unsafe_output_reason(out: PathLike, inputs: Iterable[PathLike] = ()) -> str | None:
    """Why ``out`` must never be used as an output folder, or ``None`` if it may.

    Parameters
    ----------
    out : path
        The output folder asked for.
    inputs : iterable of path
        The command's input files (missing ones are ignored).

    Returns
    -------
    str or None
        A reason (``"it is the current folder"``) or ``None``.
    """
    target = _resolved(out)
    cwd = Path.cwd().resolve()
    if target == Path(target.anchor):
        return "it is the filesystem root"
    if target == cwd:
        return "it is the current folder"
    if cwd.is_relative_to(target):
        return "it holds the current folder"
    home = Path.home().resolve()
    if target == home:
        return "it is the home folder"
    if home.is_relative_to(target):
        return "it holds the home folder"
    for f in inputs:
        for src in _input_paths(f):
            try:
                present = os.path.lexists(src)
            except (OSError, ValueError):
                continue
            if not present:
                continue
            if src == target:
                return f"it is the input file {f}"
            if src.is_relative_to(target):
                return f"it holds the input file {f}"
    return None


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def check_writable(out: PathLike) -> None:
    """Raise :class:`OutputDirError` unless a folder can be created where ``out`` goes.

    The nearest existing folder at or above ``out``'s parent must be a folder in which a
    probe folder can be created (it is removed at once).
    """
    target = _resolved(out)
    base = _nearest_existing(target.parent)
    if not base.is_dir():
        raise OutputDirError(f"{out}: cannot be created: {base} is not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".uascollab-probe-", dir=base)
        os.rmdir(probe)
    except OSError as exc:
        raise OutputDirError(
            f"{out}: cannot write there ({exc.strerror or type(exc).__name__} in {base})"
        ) from None


def check_output_location(out: PathLike, *, inputs: Iterable[PathLike] = ()) -> None:
    """The checks of :func:`check_output_dir` that do not depend on the folder's content.

    For a folder that is added to rather than replaced (a resumable sweep): refuses an
    unsafe folder (:func:`unsafe_output_reason`), a path that is a file, an unwritable
    location, and a name too long for the filesystem (:func:`check_path_names`).

    Parameters
    ----------
    out : path
        The output folder.
    inputs : iterable of path
        The command's input files: a folder holding one is refused.

    Raises
    ------
    OutputDirError
        If ``out`` cannot be used as an output folder.
    """
    check_path_names(out)
    reason = unsafe_output_reason(out, inputs)
    if reason is not None:
        raise OutputDirError(f"--out {out}: refused as an output folder: {reason} "
                             "(choose a new or dedicated folder)")
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise OutputDirError(f"--out {out}: exists and is not a folder")
    check_writable(p)


def refuse_symlink(out: PathLike, what: str = "--out") -> None:
    """Raise :class:`OutputDirError` if ``out`` is a symbolic link.

    A folder that is replaced as a whole (written into a temporary sibling and renamed)
    would replace the link itself by a real folder and leave the user's link aside; a
    dangling link failed only after the work, naming the temporary path.
    """
    p = Path(out)
    if p.is_symlink():
        try:
            target = os.readlink(p)
        except OSError:  # pragma: no cover - vanished meanwhile
            target = "?"
        state = "" if p.exists() else ", which does not exist"
        raise OutputDirError(f"{what} {out}: is a symbolic link (to {target}{state}); give "
                             f"the folder itself or a new name")  # fmt: skip


#: Linux ``FS_IOC_GETFLAGS`` and its immutable and append-only flags (``chattr +i``,
#: ``+a``; linux/fs.h).
_FS_IOC_GETFLAGS = 0x80086601
_FS_IMMUTABLE_OR_APPEND = 0x00000010 | 0x00000020


def _inode_flags(p: Path) -> int:
    """The inode flags of folder ``p`` (``lsattr``), or 0 where they cannot be read."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return 0
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return 0
    try:
        buf = bytearray(8)
        fcntl.ioctl(fd, _FS_IOC_GETFLAGS, buf)
        return int.from_bytes(buf[:4], "little")
    except OSError:  # not supported by this filesystem
        return 0
    finally:
        os.close(fd)


def replace_blocker(out: PathLike) -> str | None:
    """Why the existing folder ``out`` cannot be replaced by a rename, or ``None``.

    An existing output folder is replaced at the very end (the finished temporary
    sibling is renamed over it); these are the cases where that rename would fail after
    all the work: a mount point, a folder marked immutable or append-only
    (``chattr +i``/``+a``), and a folder in a sticky folder (``/tmp``) that neither it
    nor the sticky folder belongs to the user.
    """
    p = Path(out)
    if p.is_symlink() or not p.is_dir():
        return None
    if os.path.ismount(p):
        return "it is a mount point, which cannot be renamed"
    if _inode_flags(p) & _FS_IMMUTABLE_OR_APPEND:
        return "it is marked immutable or append-only (lsattr shows i or a)"
    try:
        parent = _resolved(p).parent.stat()
        own = p.stat()
    except OSError:
        return None
    euid = os.geteuid() if hasattr(os, "geteuid") else 0
    if (parent.st_mode & stat.S_ISVTX and euid != 0
            and own.st_uid != euid and parent.st_uid != euid):
        return "it belongs to another user in a sticky folder, so it cannot be renamed"
    return None


#: The file every output folder gets (:func:`atomic_output_dir`): ``--force`` replaces
#: only a folder that holds it, so a folder of the user's own is never deleted (an
#: audit: ``run --out notes/ --force`` deleted a user's notes and sub-folders).
OUTPUT_MARKER = ".uascollab-output"


def _marker_text() -> str:
    from uascollab import __version__

    return (f"This folder was written by uascollab {__version__}. A command given it as "
            "its output folder with --force replaces it whole; without this file it is "
            "never replaced.\n")


def is_output_dir(p: PathLike) -> bool:
    """``p`` is a folder a uascollab command wrote (it holds :data:`OUTPUT_MARKER`)."""
    return (Path(p) / OUTPUT_MARKER).is_file()


def _not_ours(out: PathLike) -> str:
    return (f"{out}: folder exists and was not written by uascollab (it has no "
            f"{OUTPUT_MARKER} file): --force replaces only uascollab's own output "
            "folders; choose a new folder, or empty this one yourself (a folder an older "
            f"uascollab wrote: delete it, or create an empty {OUTPUT_MARKER} in it)")


def check_output_dir(out: PathLike, force: bool, *, inputs: Iterable[PathLike] = (),
                     late: bool = False) -> None:
    """Raise :class:`OutputDirError` if ``out`` cannot be (re)written.

    Parameters
    ----------
    out : path
        The output folder.
    force : bool
        Whether a non-empty folder may be replaced: only one a uascollab command wrote
        (:func:`is_output_dir`).
    inputs : iterable of path
        The command's input files: a folder holding one is refused.
    late : bool, default False
        Whether a non-empty folder is decided later (:func:`atomic_output_dir`).

    Raises
    ------
    OutputDirError
        If ``out`` is a symbolic link, unsafe (:func:`unsafe_output_reason`, whatever
        ``force`` says), a file, non-empty without ``force`` or not written by
        uascollab, cannot be written, or is an existing folder that cannot be replaced
        (:func:`replace_blocker`).
    """
    refuse_symlink(out)
    check_output_location(out, inputs=inputs)
    p = Path(out)
    if p.is_dir() and any(p.iterdir()):
        if force and not is_output_dir(p):
            raise OutputDirError(_not_ours(out))
        if not force and not late:
            raise OutputDirError(
                f"{out}: folder exists and is not empty (use --force to replace it)")
    blocker = replace_blocker(p)
    if blocker is not None:
        raise OutputDirError(f"--out {out}: the existing folder cannot be replaced: "
                             f"{blocker} (choose a new folder)")


@contextmanager
def atomic_output_dir(
    out: PathLike, *, force: bool = False, inputs: Iterable[PathLike] = (),
    late: bool = False,
) -> Iterator[Path]:
    """Yield a temporary folder that becomes ``out`` when the block succeeds.

    Parameters
    ----------
    out : path
        The final folder.
    force : bool
        Replace a non-empty existing folder.
    inputs : iterable of path
        The command's input files (see :func:`check_output_dir`).
    late : bool, default False
        The caller checked ``out`` (:func:`check_output_dir`) before its work and enters
        this block only to write the results: a folder that became non-empty since then
        is left as it is and the results go to ``NAME-2`` (:class:`OutputDirError` names
        it), instead of being refused here and lost (an audit: a second ``run`` with the
        same ``--out``).

    Raises
    ------
    OutputDirError
        As :func:`check_output_dir`.
    """
    inputs = list(inputs)
    check_output_dir(out, force, inputs=inputs, late=late)  # late: non-empty decided below
    target = _resolved(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    with sigterm_raises():
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
        try:
            yield tmp
            # mkdtemp makes the folder private (0700); give it the rights of a plain mkdir.
            umask = os.umask(0)
            os.umask(umask)
            tmp.chmod(0o777 & ~umask)
            (tmp / OUTPUT_MARKER).write_text(_marker_text(), encoding="utf-8")
            changed = _changed_meanwhile(target, force)
            if changed is not None:
                kept = _keep_aside(tmp, target)
                raise OutputDirError(
                    f"--out {out}: {changed} while the command ran, so it is left as it "
                    f"is; the results are in {kept}")
            if target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
                os.rmdir(old)
                os.rename(target, old)
                os.rename(tmp, target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    log.info("wrote %s", target)


def _changed_meanwhile(target: Path, force: bool) -> str | None:
    """Why the target may not be replaced at the end although it passed the checks at
    the start: something else filled it, or put a file or link there, meanwhile (an
    audit: a folder a user filled during a run without ``--force`` was deleted)."""
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        return "something that is not a folder appeared at that path"
    if target.is_dir() and any(target.iterdir()):
        if not force:
            return ("the folder was filled by something else (without --force it is not "
                    "replaced)")
        if not is_output_dir(target):
            return (f"the folder was filled by something else (it has no {OUTPUT_MARKER}: "
                    "--force replaces only uascollab's own output folders)")
    return None


def _keep_aside(tmp: Path, target: Path) -> Path:
    """Rename the finished temporary folder to a visible free sibling name of ``target``
    (``NAME-2``, ``NAME-3``, ...) and return it."""
    for n in range(2, 100_000):
        candidate = target.with_name(f"{target.name}-{n}")
        if os.path.lexists(candidate):
            continue
        try:
            os.rename(tmp, candidate)
        except OSError:  # taken meanwhile by a file or a non-empty folder
            continue
        return candidate
    raise OutputDirError(f"{target}: no free name beside it for the results")  # pragma: no cover


def _same_file(a: Path, b: PathLike) -> bool:
    """``a`` and ``b`` name the same existing file (same path, link or hard link)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def refuse_existing(out: PathLike, replace: bool, what: str = "--out") -> None:
    """Raise :class:`OutputDirError` when ``out`` exists (a file, or a link, dangling or
    not) and ``replace`` is false: a user's file is never replaced unasked (``--force``).

    The one place of that rule for every single-file output (``fleet-campaign --out``,
    ``sweep-report --out``, ``map show -o``, ``scenario upgrade --out``, ``petri
    export -o``).
    """
    p = Path(out).expanduser()
    if not replace and (p.exists() or p.is_symlink()):
        raise OutputDirError(f"{what} {out}: the file exists; pass --force to replace it "
                             "(or choose another name)")


def check_output_file(out: PathLike, *, inputs: Iterable[PathLike] = (),
                      what: str = "--out", replace: bool = False) -> Path:
    """Raise :class:`OutputDirError` unless ``out`` can be written as a new output file.

    Run it before any long work: the check is cheap and the write comes last.

    Parameters
    ----------
    out : path
        The output file.
    inputs : iterable of path
        The command's input files (the scenario and every file it references): ``out``
        must be none of them.
    what : str
        How the path is named in messages (``"--out"``).
    replace : bool, default False
        Replace an existing regular file (``--force``); otherwise it is refused: a
        user's file is never overwritten unasked.

    Returns
    -------
    pathlib.Path
        The absolute, resolved path that :func:`atomic_write_text` will write.

    Raises
    ------
    OutputDirError
        ``out`` exists and ``replace`` is false, ``out`` is an input file, an existing
        folder, device, pipe or socket, its name is
        too long, its folder does not exist or is not a folder, or no file can be created
        there (a probe file is created and removed at once).
    """
    check_path_names(out, what=what)
    try:
        return _check_output_file(Path(out).expanduser(), out, list(inputs), what, replace)
    except OutputDirError:
        raise
    except (OSError, RuntimeError) as exc:  # a folder on the way that cannot be read
        reason = getattr(exc, "strerror", None) or type(exc).__name__
        raise OutputDirError(f"{what} {out}: cannot be used ({reason})") from None


def _check_output_file(p: Path, out: PathLike, inputs: list[PathLike], what: str,
                       replace: bool) -> Path:
    """The checks of :func:`check_output_file` after the name checks."""
    target = _resolved(p)
    for f in inputs:
        if _same_file(target, f) or any(src == target for src in _input_paths(f)):
            raise OutputDirError(f"{what} {out}: refused: it is the input file {f} "
                                 "(choose another file name)")
    if p.is_dir():
        raise OutputDirError(f"{what} {out}: is a folder; give a file name (FILE.json)")
    if p.exists() and not p.is_file():
        raise OutputDirError(f"{what} {out}: exists and is not a regular file (a device, "
                             "pipe or socket); give a file name (FILE.json)")
    refuse_existing(p, replace, what)
    folder = target.parent
    if not folder.exists():
        raise OutputDirError(f"{what} {out}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputDirError(f"{what} {out}: cannot be created: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".uascollab-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputDirError(
            f"{what} {out}: cannot write there ({exc.strerror or type(exc).__name__} "
            f"in {folder})") from None
    return target


def atomic_write_text(out: PathLike, text: str, *, inputs: Iterable[PathLike] = (),
                      what: str = "--out", replace: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``out`` through a temporary sibling file and a rename.

    The target is either left as it was or holds the whole text: on any error, on Ctrl-C
    and on SIGTERM the temporary file is removed. A new file gets the rights of a plain
    ``open`` (``0o666`` less the umask), a replaced file keeps its own.

    Parameters
    ----------
    out : path
        The output file.
    text : str
        Its content.
    inputs : iterable of path
        The command's input files (checked again, see :func:`check_output_file`).
    what : str
        How the path is named in messages.
    replace : bool, default False
        Replace an existing file (see :func:`check_output_file`).

    Returns
    -------
    pathlib.Path
        The file written (resolved).

    Raises
    ------
    OutputDirError
        As :func:`check_output_file`, or the write failed (a full disk); the target is
        then unchanged.
    """
    target = check_output_file(out, inputs=inputs, what=what, replace=replace)
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    with sigterm_raises():
        try:
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.tmp-", dir=target.parent)
        except OSError as exc:
            raise OutputDirError(f"{what} {out}: cannot write there "
                                 f"({exc.strerror or type(exc).__name__})") from None
        tmp = Path(tmp_name)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, mode)
            os.replace(tmp, target)
        except BaseException as exc:
            try:
                tmp.unlink()
            except OSError:
                pass
            if isinstance(exc, OSError):
                reason = exc.strerror or errno.errorcode.get(exc.errno or 0, type(exc).__name__)
                raise OutputDirError(f"{what} {out}: cannot be written ({reason}); it is "
                                     "unchanged") from None
            raise
    log.info("wrote %s", target)
    return target
