"""Presentation of results: the paper's figures, an animation and a self-contained HTML page.

Submodules
----------
figures
    Figs. 4, 5, 8-12 of the paper and the planner comparison (:mod:`.figures`).
animation
    GIF (or MP4 where ffmpeg exists) of the map with humans, heat map and UAS.
html
    ``report.html``: metrics, figures and animation in one page with no external resource.

All functions are pure over plain arrays; nothing here opens a window or prints.
"""

from uascollab.report import animation, figures, html
from uascollab.report.figures import HumanPaths

__all__ = ["HumanPaths", "animation", "figures", "html"]
