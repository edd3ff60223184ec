"""A check shared by the figure tests: every text drawn lies inside the figure."""

from __future__ import annotations

from typing import Any


def texts_inside(fig: Any) -> list[str]:
    """Draw ``fig`` and check that every title, axis label and legend entry lies inside it.

    A one-line title wider than the figure lost both its ends (claims.png), a long name
    as a tick label or legend entry pushed the layout out of the figure.

    Returns
    -------
    list of str
        The texts checked (titles, axis labels, legend entries), non-empty ones only.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    texts = [*fig.texts]
    for legend in all_legends(fig):
        texts += legend.get_texts()
    for sub in subfigures(fig):
        texts += sub.texts
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
    shown = []
    for t in texts:
        if not t.get_text() or not t.get_visible():
            continue
        box = t.get_window_extent(renderer)
        # one pixel of slack: constrained layout puts an axis label's descenders on the
        # edge (-0.7 px measured), which antialiasing still draws
        assert box.x0 >= -1.0 and box.x1 <= width + 1.0, t.get_text()
        assert box.y0 >= -1.0 and box.y1 <= height + 1.0, t.get_text()
        shown.append(t.get_text())
    return shown


def subfigures(fig: Any) -> list[Any]:
    """Every subfigure of ``fig``, nested ones too."""
    out = []
    for sub in fig.subfigs:
        out += [sub, *subfigures(sub)]
    return out


def all_legends(fig: Any) -> list[Any]:
    """Every legend drawn in ``fig``: the figure's, its subfigures' and its axes'."""
    legends = [*fig.legends]
    for sub in subfigures(fig):
        legends += sub.legends
    return legends + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]


def legend_texts(fig: Any) -> list[str]:
    """The entries of every legend in ``fig``."""
    return [t.get_text() for legend in all_legends(fig) for t in legend.get_texts()]


def legends_over_axes(fig: Any) -> list[tuple[str, str]]:
    """Draw ``fig``; every (legend's first entry, axes title) where a legend's box
    overlaps a visible axes' box (the map it would cover). Empty when none does.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    hits = []
    for legend in all_legends(fig):
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            if ax.get_visible() and box.overlaps(ax.get_window_extent(renderer)):
                hits.append((legend.get_texts()[0].get_text(), ax.get_title()))
    return hits
