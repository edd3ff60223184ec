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
    for legend in fig.legends:
        texts += legend.get_texts()
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
        legend = ax.get_legend()
        if legend is not None:
            texts += legend.get_texts()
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
