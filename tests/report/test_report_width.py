"""The run report fits the viewport at 390 px (a phone) and 1280 px, measured in headless
Chromium: the page's scroll width must not exceed the viewport's width."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uascollab.report import html
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

WRAPPER = """<!DOCTYPE html><html><body style="margin:0">
<iframe id="f" src="{page}" style="width:{width}px;height:900px;border:0"></iframe>
<script>
document.getElementById("f").addEventListener("load", () => {{
  const w = document.getElementById("f").contentWindow;
  document.body.setAttribute("data-w",
    w.document.documentElement.scrollWidth + "," + w.innerWidth);
}});
</script></body></html>
"""


def _widths(page: Path, width: int, tmp: Path) -> tuple[int, int]:
    """(page scroll width, viewport width) of ``page`` in a ``width``-px iframe."""
    assert CHROMIUM is not None
    wrap = tmp / f"wrap{width}.html"
    wrap.write_text(WRAPPER.format(page=page.name, width=width))
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--allow-file-access-from-files", "--disable-background-networking",
           f"--user-data-dir={tmp / f'profile{width}'}", f"--window-size={width + 100},1000",
           "--virtual-time-budget=5000", "--dump-dom", wrap.resolve().as_uri()]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'data-w="(\d+),(\d+)"', out)
    assert m is not None, out[-500:]
    return int(m.group(1)), int(m.group(2))


@pytest.mark.skipif(CHROMIUM is None,
                    reason="chromium not found on PATH (Debian: apt-get install chromium)")
def test_report_is_no_wider_than_the_viewport(tmp_path: Path) -> None:
    s = apply_overrides(load_embedded("warehouse"), {"clock.max_steps": 8})
    metrics = simulate(s, seed=0, track=False, record_ticks=False).metrics
    assert len(metrics["scenario_sha256"]) == 64  # the long value that used to widen it
    wide = tmp_path / "wide.png"
    Image.fromarray(np.full((300, 1400, 3), 200, dtype=np.uint8)).save(wide)
    page = html.write_report(tmp_path / "report.html", title="uascollab run: warehouse",
                             metrics=metrics, figures={"A wide figure": wide})
    for width in (390, 1280):
        scroll, viewport = _widths(page, width, tmp_path)
        assert viewport == width
        assert scroll <= viewport, f"page {scroll} px wide in a {viewport} px viewport"
