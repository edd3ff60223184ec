"""``uascollab run`` with plots: every figure, the animation and a report that renders."""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from uascollab.cli import main

FIGURES = ["fig04_state_count.png", "fig05_beta.png", "fig08_desired_paths.png",
           "fig09_intention.png", "fig10_actions.png", "fig11_uas_path.png",
           "fig12_xy_tracking.png", "fig_separation.png"]


class _Images(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.srcs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "img":
            self.srcs.append(dict(attrs).get("src") or "")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run") / "paper"
    assert main(["run", "paper", "--out", str(out), "--quiet"]) == 0
    return out


def test_every_output_is_written(run_dir: Path) -> None:
    for name in FIGURES:
        with Image.open(run_dir / name) as im:
            assert im.format == "PNG" and im.size[0] > 300
    steps = __import__("json").loads((run_dir / "metrics.json").read_text())["steps"]
    with Image.open(run_dir / "animation.gif") as gif:
        assert sum(1 for _ in ImageSequence.Iterator(gif)) == steps + 1
    page = (run_dir / "report.html").read_text()
    parser = _Images()
    parser.feed(page)
    # The eight figures and the animation, all embedded.
    assert len(parser.srcs) == len(FIGURES) + 1
    assert all(s.startswith("data:image/") for s in parser.srcs)
    assert "http://" not in page and "https://" not in page


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="chromium not found on PATH (Debian: apt-get install chromium)")
def test_report_renders_in_headless_chromium(run_dir: Path, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    subprocess.run(
        [str(shutil.which("chromium")), "--headless", "--no-sandbox", "--disable-gpu",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp_path / 'p'}",
         f"--screenshot={shot}", "--window-size=1200,3000",
         (run_dir / "report.html").as_uri()],
        check=True, capture_output=True, timeout=120,
    )
    px = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert px.shape[0] == 3000 and px.shape[1] == 1200
    # Not blank: the figures put many distinct colours on the page.
    assert px.std() > 10
    assert len(np.unique(px.reshape(-1, 3)[::97], axis=0)) > 50
