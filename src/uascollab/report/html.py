"""``report.html``: one self-contained page with a run's metrics, figures and animation.

Every image and the animation are embedded as base64 ``data:`` URIs and the style sheet
is inline, so the page loads no external resource (no network, no sibling files) and
can be mailed or archived as one file. All text is HTML-escaped.
"""

from __future__ import annotations

import base64
import html as _html
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from uascollab.errors import ReportError

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; border-bottom: 2px solid #1f77b4; padding-bottom: .2em;
     overflow-wrap: anywhere; }
h2 { font-size: 1.2em; margin-top: 1.6em; color: #1f4e79; }
p.verdict { font-size: 1.1em; padding: .5em .8em; border-left: 4px solid #1f77b4;
            background: #f4f8fc; }
p.verdict.bad { border-left-color: #d62728; background: #fdf3f3; }
table.metrics { border-collapse: collapse; font-size: .92em; width: 100%; max-width: 40em;
                table-layout: fixed; }
table.metrics th, table.metrics td { border: 1px solid #ccc; padding: .25em .6em;
                                     text-align: left; overflow-wrap: anywhere; }
table.metrics th { background: #eef3f8; width: 55%; }
table.metrics tbody th { font-weight: normal; }
table.metrics td.num { text-align: right; font-variant-numeric: tabular-nums; }
table.metrics th.group { background: #dde7f1; font-weight: bold; text-align: left; }
figure { margin: 1em 0; }
@media (max-width: 600px) {
  body { margin: 1em auto; padding: 0 .5em; }
  h1 { font-size: 1.3em; }
  table.metrics { font-size: .85em; }
}
figure img, figure video { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; }
ul.notes li { margin: .2em 0; }
footer { margin-top: 2em; font-size: .8em; color: #888; }
"""

#: Media types recognised from a file's leading bytes.
_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "image/png"),
    (b"GIF87a", "image/gif"),
    (b"GIF89a", "image/gif"),
    (b"\xff\xd8\xff", "image/jpeg"),
)


def media_type(data: bytes) -> str:
    """The media type of PNG, GIF, JPEG, SVG or MP4 bytes; :class:`ReportError` otherwise."""
    for magic, mime in _MAGIC:
        if data.startswith(magic):
            return mime
    if len(data) >= 12 and data[4:8] == b"ftyp":
        return "video/mp4"
    head = data[:512].lstrip().lower()
    if head.startswith(b"<svg") or (head.startswith(b"<?xml") and b"<svg" in head):
        return "image/svg+xml"
    raise ReportError("unrecognised media: expected PNG, GIF, JPEG, SVG or MP4 bytes")


def data_uri(path: Path | str) -> tuple[str, str]:
    """Read ``path`` and return ``(media_type, "data:<type>;base64,...")``."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ReportError(f"cannot read media file {str(p)!r}: {exc.strerror}") from exc
    try:
        mime = media_type(data)
    except ReportError as exc:
        raise ReportError(f"{str(p)!r}: {exc}") from exc
    return mime, f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


#: What the metrics table shows for a metric without a value (``None``: no human to be
#: separated from, a goal never reached).
NO_VALUE = "\u2014"


def format_value(value: Any) -> str:
    """A metric value as display text: floats with 4 significant digits, ``NaN`` as
    ``n/a``, no value (``None``) as a dash (:data:`NO_VALUE`), others as JSON."""
    if value is None:
        return NO_VALUE
    if isinstance(value, bool):
        return json.dumps(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        if math.isinf(value):
            return "∞" if value > 0 else "−∞"
        return f"{value:.4g}"
    if isinstance(value, str):
        return value
    try:
        return json.dumps(value, default=str, ensure_ascii=False)
    except (TypeError, ValueError):
        return str(value)


#: The groups of the metrics table, in order; a metric joins the first group whose test
#: accepts its name (see :func:`metric_group`).
GROUPS: tuple[str, ...] = ("outcome", "safety", "tracking", "timing", "provenance", "other")

_OUTCOME = {"status", "reached_goal", "steps", "time_to_goal_s", "path_length_m",
            "deadlock", "stalled_steps"}
_PROVENANCE = {"planner", "seed", "scenario", "scenario_sha256", "version", "fidelity",
               "command", "rule5_supervisor", "safety_mode"}
_SAFETY_WORDS = ("separation", "intrusion", "violation", "obstacle", "hold", "collision",
                 "unsafe", "shield")


def metric_group(name: str) -> str:
    """The table group of a metric: outcome, safety, tracking, timing, provenance, other."""
    if name in _OUTCOME:
        return "outcome"
    if name.startswith("fidelity_"):  # the fidelity's switches, beside ``fidelity``
        return "provenance"
    if any(w in name for w in _SAFETY_WORDS):
        return "safety"
    if name.startswith("tracking_") and not name.endswith("_ms_total"):
        return "tracking"
    if name.endswith("_ms") or "_ms_" in name or name == "wall_s":
        return "timing"
    if name in _PROVENANCE:
        return "provenance"
    return "other"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _finite(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def _fleet_collision(metrics: Mapping[str, Any]) -> str:
    """What collided in a fleet run whose status is ``collision``: a UAS and a human,
    two UAS, or both (closer than :data:`~uascollab.sim.outcome.COLLISION_DISTANCE_M`
    or in one cell); a fleet's collision used to read "Collision with a human" when two
    UAS had met."""
    from uascollab.sim.outcome import COLLISION_DISTANCE_M

    def close(count: str, distance: str) -> bool:
        c: Any = metrics.get(count)
        d: Any = metrics.get(distance)
        return bool((_finite(c) and c > 0) or (_finite(d) and d < COLLISION_DISTANCE_M))

    kinds = [k for k, hit in (
        ("a UAS with a human", close("human_uas_collisions", "min_human_uas_separation_m")),
        ("two UAS", close("uas_uas_collisions", "min_uas_uas_separation_m"))) if hit]
    return f"Collision: {' and '.join(kinds)}" if kinds else "Collision"


def verdict(metrics: Mapping[str, Any]) -> tuple[str, bool]:
    """One sentence saying what happened in a run, and whether it went well.

    Examples
    --------
    >>> verdict({"status": "reached_goal", "steps": 19, "min_separation_m": 8.49,
    ...          "rule5_violations": 0})
    ('Reached the goal in 19 steps; minimum separation 8.49 m; no Rule-5 violations.', True)
    """
    status = str(metrics.get("status", "unknown"))
    steps = metrics.get("steps")
    n = f" in {_plural(int(steps), 'step')}" if isinstance(steps, int) else ""
    fleet = "n_uas" in metrics  # a fleet run's metrics (sim.fleet_result)
    what = {
        "reached_goal": f"Every UAS reached its goal{n}" if fleet else f"Reached the goal{n}",
        "timeout": f"Did not reach the goal: step budget spent{n}",
        "deadlock": (f"Not every UAS reached its goal: no progress (deadlock){n}" if fleet
                     else f"Did not reach the goal: no progress (deadlock){n}"),
        "collision": f"{_fleet_collision(metrics) if fleet else 'Collision with a human'}{n}",
        "rule5_violation": f"Rule 5 violated{n}",
        "obstacle": f"Entered an obstacle{n}",
        # Statuses of runs recorded by older versions.
        "step_budget_exhausted": f"Did not reach the goal: step budget spent{n}",
        "unsafe": f"Unsafe run (collision, obstacle or Rule 5){n}",
        "numerical_failure": f"Numerical failure of the tracking{n}",
        "tracking_failure": {
            "ground_contact": f"The flight failed: the UAS went below the floor{n}",
            "off_track": f"The flight failed: the UAS was more than a cell off its path{n}",
        }.get(str(metrics.get("tracking_status")),
              f"The flight failed: below the floor or off its path{n}"),
        "completed": f"Every UAS of the fleet reached its goal{n}",
    }.get(status, f"Ended with status {status}{n}")
    parts = [what]
    seps = ((("min_human_uas_separation_m", "smallest human-UAS distance"),
             ("min_uas_uas_separation_m", "smallest UAS-UAS distance")) if fleet
            else (("min_separation_m", "minimum separation"),))
    for key, label in seps:
        sep = metrics.get(key)
        if _finite(sep):
            parts.append(f"{label} {format_value(sep)} m")  # as the table shows it
    v = metrics.get("rule5_violations")
    if isinstance(v, int) and not isinstance(v, bool):
        parts.append("no Rule-5 violations" if v == 0 else _plural(v, "Rule-5 violation"))
    ok = status in ("reached_goal", "completed") and not (isinstance(v, int) and v > 0)
    return "; ".join(parts) + ".", ok


def _metrics_table(metrics: Mapping[str, Any]) -> str:
    groups: dict[str, list[str]] = {g: [] for g in GROUPS}
    for key, value in metrics.items():
        num = isinstance(value, int | float) and not isinstance(value, bool)
        cls = ' class="num"' if num else ""
        groups[metric_group(str(key))].append(
            f"<tr><th scope=\"row\">{_html.escape(str(key))}</th>"
            f"<td{cls}>{_html.escape(format_value(value))}</td></tr>")
    body = []
    for g in GROUPS:
        if groups[g]:
            body.append(f"<tr><th class=\"group\" colspan=\"2\" scope=\"rowgroup\">{g}</th></tr>")
            body.extend(groups[g])
    return ("<table class=\"metrics\"><thead><tr><th>metric</th><th>value</th></tr></thead>"
            "<tbody>\n" + "\n".join(body) + "\n</tbody></table>")


def _media(caption: str, path: Path | str) -> str:
    mime, uri = data_uri(path)
    cap = _html.escape(caption)
    if mime.startswith("video/"):
        body = (f'<video controls autoplay loop muted playsinline src="{uri}" '
                f'title="{cap}"></video>')
    else:
        body = f'<img src="{uri}" alt="{cap}">'
    return f"<figure>{body}<figcaption>{cap}</figcaption></figure>"


def render_report(*, title: str, metrics: Mapping[str, Any], figures: Mapping[str, Path | str],
                  animation: Path | str | None = None, notes: Iterable[str] = (),
                  animation_caption: str | None = None) -> str:
    """The report page as a string; see :func:`write_report`."""
    t = _html.escape(title)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>{t}</title><style>{_CSS}</style></head><body>", f"<h1>{t}</h1>"]
    if metrics and "status" in metrics:
        line, ok = verdict(metrics)
        parts.append(f'<p class="verdict{"" if ok else " bad"}">{_html.escape(line)}</p>')
    notes = [str(n) for n in notes]
    if notes:
        parts.append("<h2>Notes</h2><ul class=\"notes\">")
        parts.extend(f"<li>{_html.escape(n)}</li>" for n in notes)
        parts.append("</ul>")
    parts.append("<h2>Metrics</h2>")
    parts.append(_metrics_table(metrics) if metrics else "<p>No metrics.</p>")
    if figures:
        parts.append("<h2>Figures</h2>")
        parts.extend(_media(str(name), p) for name, p in figures.items())
    if animation is not None:
        parts.append("<h2>Animation</h2>")
        parts.append(_media(animation_caption or (
            "Map with each human in their colour, the predicted heat map (colour bar), the "
            "UAS (orange) and its goal (star)"), animation))
    parts.append("<footer>Generated by uascollab; this page embeds all its images and "
                 "loads no external resource.</footer></body></html>")
    return "\n".join(parts) + "\n"


def write_report(path: Path | str, *, title: str, metrics: Mapping[str, Any],
                 figures: Mapping[str, Path | str], animation: Path | str | None = None,
                 notes: Iterable[str] = ()) -> Path:
    """Write one self-contained HTML page with the metrics, the figures and the animation.

    Parameters
    ----------
    path : path-like
        The ``.html`` file to write (its folder must exist).
    title : str
        Page title and heading.
    metrics : dict of str to value
        A one-line verdict (:func:`verdict`, when ``status`` is given), then a two-column
        table grouped by :func:`metric_group` (outcome, safety, tracking, timing,
        provenance), in the given order within a group (numbers to 4 significant
        digits, ``NaN`` as ``n/a``, other values as JSON).
    figures : dict of str to path-like
        Caption -> image file (PNG, GIF, JPEG or SVG), embedded as ``data:`` URIs in order.
    animation : path-like, optional
        GIF (as an ``<img>``) or MP4 (as a ``<video>``), embedded as a ``data:`` URI.
    notes : list of str
        Free-text remarks listed above the metrics.

    Returns
    -------
    Path
        ``path``.
    """
    p = Path(path)
    if not p.parent.exists():
        raise ReportError(f"cannot write report: folder {str(p.parent)!r} does not exist")
    page = render_report(title=title, metrics=metrics, figures=figures, animation=animation,
                         notes=notes)
    p.write_text(page, encoding="utf-8")
    return p
