"""Output folders that are never left half-written and never take a user's files.

Work is written into a hidden temporary sibling folder, which replaces the target only
when everything succeeded; on any error, on Ctrl-C (SIGINT) and on SIGTERM the
temporary folder is removed and an existing target is left as it was.

Some folders are never used as an output folder, whatever ``--force`` says, because
replacing them would delete what the user is working in (:func:`unsafe_output_reason`):
the current folder or any folder above it, the home folder or any folder above it, the
filesystem root, and a folder holding one of the command's input files. Whether the
location can be written is checked (by creating and removing a probe folder) before any
computation starts.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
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
        try:
            src = _resolved(f)
        except (OSError, RuntimeError):
            continue
        if src.exists() and src.is_relative_to(target):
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
    unsafe folder (:func:`unsafe_output_reason`), a path that is a file, and an
    unwritable location.
    """
    reason = unsafe_output_reason(out, inputs)
    if reason is not None:
        raise OutputDirError(f"--out {out}: refused as an output folder: {reason} "
                             "(choose a new or dedicated folder)")
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise OutputDirError(f"--out {out}: exists and is not a folder")
    check_writable(p)


def check_output_dir(out: PathLike, force: bool, *, inputs: Iterable[PathLike] = ()) -> None:
    """Raise :class:`OutputDirError` if ``out`` cannot be (re)written.

    Parameters
    ----------
    out : path
        The output folder.
    force : bool
        Whether a non-empty folder may be replaced.
    inputs : iterable of path
        The command's input files: a folder holding one is refused.

    Raises
    ------
    OutputDirError
        If ``out`` is unsafe (:func:`unsafe_output_reason`, whatever ``force`` says), a
        file, non-empty without ``force``, or cannot be written.
    """
    check_output_location(out, inputs=inputs)
    p = Path(out)
    if p.is_dir() and any(p.iterdir()) and not force:
        raise OutputDirError(f"{out}: folder exists and is not empty (use --force to replace it)")


@contextmanager
def atomic_output_dir(
    out: PathLike, *, force: bool = False, inputs: Iterable[PathLike] = ()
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

    Raises
    ------
    OutputDirError
        As :func:`check_output_dir`.
    """
    inputs = list(inputs)
    check_output_dir(out, force, inputs=inputs)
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
