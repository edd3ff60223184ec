"""report.html: self-contained (every img a data: URI of a valid image), escaped, and it
renders in headless Chromium."""

from __future__ import annotations

import base64
import io
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from uascollab.errors import ReportError
from uascollab.report import animation, figures, html

MAGENTA = (255, 0, 255)


class Collector(HTMLParser):
    """Every start tag with its attributes, and the page's text."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def parse(page: str) -> Collector:
    c = Collector()
    c.feed(page)
    c.close()
    return c


def decode_data_uri(uri: str) -> tuple[str, bytes]:
    assert uri.startswith("data:")
    head, _, payload = uri.partition(",")
    assert head.endswith(";base64")
    return head[5:-7], base64.b64decode(payload, validate=True)


def make_inputs(tmp_path: Path) -> tuple[dict[str, Path], Path]:
    k = np.arange(8)
    figs = {
        "Fig. 10: actions": tmp_path / "f10.png",
        "Fig. 4: |S|": tmp_path / "f4.png",
        "Solid magenta": tmp_path / "magenta.png",
    }
    figures.actions_figure(k, np.array([0, 0, 1, 1, 2, 8, 8, 8]), path=figs["Fig. 10: actions"])
    figures.state_count_figure([10, 20, 30], [5, 10], [[500, 2000, 4500], [1000, 4000, 9000]],
                               path=figs["Fig. 4: |S|"])
    Image.new("RGB", (600, 300), MAGENTA).save(figs["Solid magenta"])
    obs = np.zeros((15, 15), dtype=bool)
    obs[5:8, 5:8] = True
    uas = np.column_stack([k, k])
    hum = np.stack([np.column_stack([14 - k, k])], axis=1)
    anim = animation.write_animation(tmp_path / "anim", obs, {"1": np.array([0, 0])}, uas, hum,
                                     None)
    return figs, anim


METRICS = {"status": "reached_goal", "reached_goal": True, "steps": 23,
           "min_separation_m": 2.3456789, "time_to_goal_s": float("nan"),
           "note<&>": "a < b & c"}


def test_page_is_self_contained_and_images_decode(tmp_path: Path) -> None:
    figs, anim = make_inputs(tmp_path)
    out = html.write_report(tmp_path / "report.html", title="Run <1> & co", metrics=METRICS,
                            figures=figs, animation=anim, notes=["seed 0", "<b>bold?</b>"])
    page = out.read_text(encoding="utf-8")
    low = page.lower()
    assert "http://" not in low and "https://" not in low
    assert 'src="file' not in low and "url(" not in low and "<link" not in low
    doc = parse(page)
    assert not [t for t, _ in doc.tags if t in ("script", "iframe", "object", "embed", "link")]
    assert not [a for _, a in doc.tags if "href" in a]
    imgs = [a for t, a in doc.tags if t == "img"]
    assert len(imgs) == len(figs) + 1  # the figures and the GIF animation
    for a in imgs:
        mime, data = decode_data_uri(a["src"] or "")
        with Image.open(io.BytesIO(data)) as im:
            assert im.format.lower() == mime.split("/")[1]
            im.verify()
    _, gif = decode_data_uri(imgs[-1]["src"] or "")
    with Image.open(io.BytesIO(gif)) as im:
        assert sum(1 for _ in ImageSequence.Iterator(im)) == 8
    # the embedded bytes are exactly the files' bytes, in order
    for a, p in zip(imgs, [*figs.values(), anim], strict=True):
        assert decode_data_uri(a["src"] or "")[1] == p.read_bytes()
    # text is escaped: it reads back verbatim and adds no tags
    text = "".join(doc.text)
    assert "Run <1> & co" in text and "<b>bold?</b>" in text and "a < b & c" in text
    assert "b" not in [t for t, _ in doc.tags]
    assert [t for t, _ in doc.tags].count("title") == 1


def test_metric_values_are_formatted() -> None:
    page = html.render_report(title="t", metrics=METRICS, figures={}, animation=None)
    cells = []

    class Cells(HTMLParser):
        inside = False

        def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
            self.inside = tag == "td"

        def handle_data(self, data: str) -> None:
            if self.inside:
                cells.append(data)
                self.inside = False

    Cells().feed(page)
    # grouped: outcome (status, reached_goal, steps, time_to_goal_s), safety, other
    assert cells == ["reached_goal", "true", "23", "n/a", "2.346", "a < b & c"]


def test_missing_or_unknown_media_are_report_errors(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match=r"nope\.png"):
        html.write_report(tmp_path / "r.html", title="t", metrics={},
                          figures={"x": tmp_path / "nope.png"}, animation=None)
    (tmp_path / "x.txt").write_text("not an image")
    with pytest.raises(ReportError, match=r"x\.txt"):
        html.write_report(tmp_path / "r.html", title="t", metrics={},
                          figures={"x": tmp_path / "x.txt"}, animation=None)
    assert html.media_type(b"\x00\x00\x00\x18ftypmp42") == "video/mp4"


def chromium_screenshot(page: Path, shot: Path, profile: Path) -> np.ndarray:
    exe = shutil.which("chromium")
    assert exe is not None
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", f"--screenshot={shot}",
           "--window-size=1200,2000", page.resolve().as_uri()]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    with Image.open(shot) as im:
        return np.asarray(im.convert("RGB"), dtype=float)


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="chromium not found on PATH (Debian: apt-get install chromium)")
def test_report_renders_in_headless_chromium(tmp_path: Path) -> None:
    figs, anim = make_inputs(tmp_path)
    # the magenta figure first so that it lies inside the 1200 x 2000 viewport
    figs = {"Solid magenta": figs.pop("Solid magenta"), **figs}
    page = html.write_report(tmp_path / "report.html", title="Render check", metrics=METRICS,
                             figures=figs, animation=anim)
    px = chromium_screenshot(page, tmp_path / "shot.png", tmp_path / "profile")
    assert px.shape[:2] == (2000, 1200)
    assert px.std() > 10.0  # not blank
    # the embedded magenta image was decoded and painted (a broken image would not be)
    magenta = np.all(np.abs(px - np.array(MAGENTA)) < 8, axis=-1)
    assert magenta.sum() > 0.8 * 600 * 300
    # a page without the image has no magenta: the colour comes from the data URI
    empty = html.write_report(tmp_path / "empty.html", title="Render check", metrics=METRICS,
                              figures={}, animation=None)
    px0 = chromium_screenshot(empty, tmp_path / "shot0.png", tmp_path / "profile0")
    assert np.all(np.abs(px0 - np.array(MAGENTA)) < 8, axis=-1).sum() == 0


def test_verdict_and_groups() -> None:
    line, ok = html.verdict({"status": "unsafe", "steps": 7, "min_separation_m": 0.0,
                             "rule5_violations": 2})
    assert line == ("Unsafe run (collision, obstacle or Rule 5) in 7 steps; minimum "
                    "separation 0 m; 2 Rule-5 violations.") and not ok
    groups = {k: html.metric_group(k) for k in (
        "status", "min_separation_m", "mns_intrusions", "rule5_violations", "supervisor_holds",
        "tracking_rms_m", "tracking_ms_total", "planner_ms_max", "wall_s", "scenario_sha256",
        "version", "seed", "fidelity", "fidelity_mns_shield", "fidelity_prior_weight")}
    assert groups == {
        "fidelity": "provenance", "fidelity_mns_shield": "provenance",  # not safety, other
        "fidelity_prior_weight": "provenance",
        "status": "outcome", "min_separation_m": "safety", "mns_intrusions": "safety",
        "rule5_violations": "safety", "supervisor_holds": "safety",
        "tracking_rms_m": "tracking", "tracking_ms_total": "timing",
        "planner_ms_max": "timing", "wall_s": "timing", "scenario_sha256": "provenance",
        "version": "provenance", "seed": "provenance"}
    page = html.render_report(title="t", metrics=METRICS, figures={}, animation=None)
    first = page.index('<p class="verdict">')
    assert first < page.index("<table")
    # the headline gives the separation as the table does (4 digits; it gave 3)
    assert "Reached the goal in 23 steps; minimum separation 2.346 m." in page
    line, ok = html.verdict({"status": "tracking_failure", "steps": 20,
                             "tracking_status": "ground_contact"})
    assert line.startswith("The flight failed: the UAS went below the floor in 20 steps")
    assert not ok
    heads = [g for g in html.GROUPS if f'scope="rowgroup">{g}<' in page]
    assert heads == ["outcome", "safety", "other"]


def test_a_fleet_verdict_says_what_collided_and_gives_the_fleet_distances() -> None:
    """A fleet's report said "Collision with a human" when two UAS had met, and gave no
    distance (a fleet's metrics have no ``min_separation_m``)."""
    fleet = {"n_uas": 3, "steps": 31, "rule5_violations": 0, "human_uas_collisions": 0,
             "uas_uas_collisions": 0, "min_human_uas_separation_m": 1.0,
             "min_uas_uas_separation_m": 2.0}
    line, ok = html.verdict({**fleet, "status": "reached_goal"})
    assert line == ("Every UAS reached its goal in 31 steps; smallest human-UAS distance 1 m; "
                    "smallest UAS-UAS distance 2 m; no Rule-5 violations.") and ok
    line, ok = html.verdict({**fleet, "status": "collision", "min_uas_uas_separation_m": 0.3})
    assert line.startswith("Collision: two UAS in 31 steps;") and not ok
    line, _ = html.verdict({**fleet, "status": "collision", "human_uas_collisions": 1})
    assert line.startswith("Collision: a UAS with a human in 31 steps;")
    line, _ = html.verdict({**fleet, "status": "collision", "min_human_uas_separation_m": 0.41,
                            "uas_uas_collisions": 2})
    assert line.startswith("Collision: a UAS with a human and two UAS in 31 steps;")
    line, _ = html.verdict({**fleet, "status": "deadlock"})
    assert line.startswith("Not every UAS reached its goal: no progress (deadlock) in 31")
    # a single run keeps its wording
    line, _ = html.verdict({"status": "deadlock", "steps": 9})
    assert line == "Did not reach the goal: no progress (deadlock) in 9 steps."
    line, _ = html.verdict({"status": "collision", "steps": 9})
    assert line == "Collision with a human in 9 steps."


def test_fig8_shows_the_first_walk_only() -> None:
    """h6 walked 35 -> 22 then 22 -> 34; Fig. 8 draws the first walk's desired paths, and
    its dots included the second walk's nine cells (an audit)."""
    from uascollab.sim.artifacts import first_walk_steps

    origins = ["", "", "35", "35", "35", "", "22", "22", "", "35"]
    # the walk (steps 2-4) and its arrival (step 5); not the second walk
    assert first_walk_steps(origins, "35").tolist() == [
        False, False, True, True, True, True, False, False, False, False]
    assert not first_walk_steps(["", ""], "35").any()
    # a walk still going at the end of the run: nothing after it to add
    assert first_walk_steps(["", "35", "35"], "35").tolist() == [False, True, True]


def test_fig8_dots_end_at_the_cell_the_walk_ended_in(monkeypatch: pytest.MonkeyPatch,
                                                      tmp_path: Path) -> None:
    """An audit: the recorded visitor walked (19,2) -> (19,4) -> (19,5) and stood at
    (19,5) to the end, but Fig. 8(c) had dots at (19,2) and (19,4) only: the arrival
    step is recorded as not walking and was dropped. Every human's dots now end where
    their first walk ended."""
    from uascollab.scenario import load_embedded
    from uascollab.sim import artifacts, simulate

    res = simulate(load_embedded("paper"), track=False, record_ticks=False)
    drawn: list = []
    real = figures.desired_paths_figure

    def capture(obstacles, workstations, humans, **kw):  # type: ignore[no-untyped-def]
        drawn.extend(humans)
        return real(obstacles, workstations, humans, **kw)

    monkeypatch.setattr(figures, "desired_paths_figure", capture)
    artifacts.write_figures(res, tmp_path)
    assert drawn
    checked = 0
    for hp in drawn:
        h = [spec.name for spec in res.scenario.humans].index(hp.name)
        origin = [row[h] for row in res.human_origin]
        walk = np.flatnonzero([o == hp.origin for o in origin])
        end = walk[0] + int(np.argmax(np.asarray(origin[walk[0]:]) != hp.origin))
        if origin[end] == hp.origin:  # still walking when the run ended
            continue
        checked += 1
        # the figure's dots: the walk's cells, then the cell it arrived at
        np.testing.assert_array_equal(hp.actual, res.human_cells[walk[0]:end + 1, h])
        np.testing.assert_array_equal(hp.actual[-1], res.human_cells[end, h])
        # and the line Fig. 8 draws holds that last cell (1-based)
        fig = real(res.grid.obstacles, artifacts.workstation_cells(res.scenario), [hp])
        (dots,) = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == "None"]
        assert (dots.get_xdata()[-1], dots.get_ydata()[-1]) == tuple(
            res.human_cells[end, h] + 1)
    assert checked, "no human finished a walk in the paper scenario"


def test_start_and_goal_markers_have_colours_no_human_has() -> None:
    from uascollab.report._maps import GOAL_COLOUR, START_COLOUR
    from uascollab.report._style import HUMAN_COLOURS, UAS_COLOUR

    assert {START_COLOUR, GOAL_COLOUR}.isdisjoint({*HUMAN_COLOURS, UAS_COLOUR})
