"""The lazily imported packages are typed for a user's type checker (an audit's
``mypy --strict`` typed every name of uascollab.control as Any and accepted a typo)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import uascollab.control as control


def test_lazy_names_match_the_static_imports() -> None:
    assert sorted(control.__all__) == sorted(control._WHERE)
    for name in control.__all__:
        assert getattr(control, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'track_typo'"):
        control.track_typo  # type: ignore[attr-defined]  # noqa: B018


def test_mypy_sees_the_control_api(tmp_path: Path) -> None:
    pytest.importorskip("mypy")
    user = tmp_path / "user.py"
    user.write_text("from uascollab.control import track, track_typo\n"
                    "reveal_type(track)\n")
    res = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                          "--cache-dir", str(tmp_path / "cache"), str(user)],
                         capture_output=True, text=True, check=False)  # fmt: skip
    out = res.stdout
    assert 'has no attribute "track_typo"' in out, out
    assert "-> uascollab.control.tracking.TrackingResult" in out, out
