"""Where the shared pedestrian recordings are (never copied into the repository).

``$UASCOLLAB_PEDESTRIANS`` if set, else ``../shared/data/pedestrians`` next to the
repository (the main checkout) or next to its parent (a git worktree under ``wt/``).
"""

from __future__ import annotations

import os
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[2]


def pedestrian_data() -> Path:
    """The folder holding ``biwi_hotel.txt`` and ``crowds_zara01.txt`` (may not exist)."""
    env = os.environ.get("UASCOLLAB_PEDESTRIANS")
    if env:
        return Path(env)
    for base in (_ROOT / "..", _ROOT / ".." / ".."):
        cand = (base / "shared" / "data" / "pedestrians").resolve()
        if (cand / "crowds_zara01.txt").is_file():
            return cand
    return (_ROOT / ".." / "shared" / "data" / "pedestrians").resolve()
