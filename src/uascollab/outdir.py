"""Output folders that are never left half-written.

Work is written into a hidden temporary sibling folder, which replaces the target only
when everything succeeded; on any error the temporary folder is removed and an existing
target is left as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from uascollab.errors import OutputDirError


def default_run_dir(root: str | Path = "runs", prefix: str = "run") -> Path:
    """A fresh folder name under ``root``: ``runs/run-YYYYmmdd-HHMMSS[-N]``."""
    base = Path(root) / f"{prefix}-{datetime.now():%Y%m%d-%H%M%S}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def check_output_dir(out: Path, force: bool) -> None:
    """Raise :class:`OutputDirError` if ``out`` cannot be (re)written."""
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputDirError(f"{out}: folder exists and is not empty (use --force to replace it)")


@contextmanager
def atomic_output_dir(out: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder that becomes ``out`` when the block succeeds.

    Parameters
    ----------
    out : path
        The final folder.
    force : bool
        Replace a non-empty existing folder.

    Raises
    ------
    OutputDirError
        If ``out`` exists, is not empty and ``force`` is false, or is a file.
    """
    target = Path(out)
    check_output_dir(target, force)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    # mkdtemp makes the folder private (0700); give it the permissions of a plain mkdir.
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)
    if target.exists():
        shutil.rmtree(target)
    tmp.rename(target)
