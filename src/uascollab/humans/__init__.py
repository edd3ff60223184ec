"""Human motion models for the simulation (Section IV-A) and recorded pedestrians.

- :class:`HumanMotion`, the protocol the simulation drives;
- :class:`PaperWalker`, the paper-like walker: the A* path one cell per step with a
  bounded random offset inside the MNS of Eq. 14;
- :func:`load_eth_ucy`, :func:`resample_track`, :func:`place_scene` and
  :class:`RecordedWalker`, the replay of ETH/UCY recordings on the grid.
"""

from uascollab.humans.paper_walker import PaperWalker, mns_offsets
from uascollab.humans.protocol import HumanMotion
from uascollab.humans.recordings import (
    ETH_UCY_FPS,
    Recording,
    Track,
    load_eth_ucy,
    resample_track,
)
from uascollab.humans.registry import (
    HUMAN_MOTIONS,
    MotionContext,
    human_motion_names,
    make_walkers,
    register_human_motion,
)
from uascollab.humans.replay import RecordedWalker
from uascollab.humans.scene import SceneMapping, place_scene, resampled_cells

__all__ = [
    "ETH_UCY_FPS",
    "HUMAN_MOTIONS",
    "HumanMotion",
    "MotionContext",
    "PaperWalker",
    "RecordedWalker",
    "Recording",
    "SceneMapping",
    "Track",
    "human_motion_names",
    "load_eth_ucy",
    "make_walkers",
    "mns_offsets",
    "place_scene",
    "register_human_motion",
    "resample_track",
    "resampled_cells",
]
