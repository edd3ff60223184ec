"""The paper's figures (Figs. 4, 5, 8-12) and the planner comparison, as pure functions.

Each function takes plain arrays (0-based cells, metres, seconds), returns a
:class:`matplotlib.figure.Figure` built without :mod:`matplotlib.pyplot` (no window ever
opens), and saves a PNG when given ``path=``. Map axes are the paper's 1-based cell
numbers; time axes are seconds or steps ``k``, as labelled.

Examples
--------
>>> import numpy as np
>>> from uascollab.report import figures
>>> fig = figures.actions_figure(np.arange(4), np.array([0, 1, 8, 8]))
>>> fig.axes[0].lines[0].get_ydata().tolist()
[1, 2, 9, 9]
"""

from __future__ import annotations

from uascollab.report._compare import HIGHER_IS_BETTER, comparison_figure, summarise_runs
from uascollab.report._maps import (
    HumanPaths,
    desired_paths_figure,
    uas_path_figure,
    workplace_figure,
)
from uascollab.report._series import (
    actions_figure,
    beta_figure,
    intention_figure,
    separation_figure,
    state_count_figure,
    xy_tracking_figure,
)

__all__ = [
    "HIGHER_IS_BETTER",
    "HumanPaths",
    "actions_figure",
    "beta_figure",
    "comparison_figure",
    "desired_paths_figure",
    "intention_figure",
    "separation_figure",
    "state_count_figure",
    "summarise_runs",
    "uas_path_figure",
    "workplace_figure",
    "xy_tracking_figure",
]
