"""Draw the embedded warehouse map (``scenario/data/maps/warehouse.yaml`` + ``.pgm``).

A 30 m x 24 m hall at 0.25 m per pixel: outer walls, three rows of racks split by a
cross aisle, pillars and an office in the top-right corner with a door. Made for
uascollab; run ``python scripts/make_warehouse_map.py`` to regenerate it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uascollab.workplace.maps import write_ros_map

RES = 0.25  # metres per pixel
W_M, H_M = 30.0, 24.0


def draw() -> np.ndarray:
    """The blocked map, ``[ix, iy]`` with ``iy = 0`` the bottom row."""
    nx, ny = int(W_M / RES), int(H_M / RES)
    b = np.zeros((nx, ny), dtype=bool)

    def box(x0: float, y0: float, x1: float, y1: float) -> None:
        b[int(round(x0 / RES)):int(round(x1 / RES)), int(round(y0 / RES)):int(round(y1 / RES))] = True

    # Outer walls, 0.25 m thick.
    box(0, 0, W_M, 0.25)
    box(0, H_M - 0.25, W_M, H_M)
    box(0, 0, 0.25, H_M)
    box(W_M - 0.25, 0, W_M, H_M)
    # Three rows of racks (1 m deep), each split by a 2 m cross aisle at x = 15..17 m.
    for y in (6.0, 11.0, 16.0):
        box(7.0, y, 15.0, y + 1.0)
        box(17.0, y, 25.0, y + 1.0)
    # Pillars, 0.5 m square.
    for x, y in ((4.25, 8.25), (4.25, 14.25), (27.25, 8.25), (27.25, 14.25)):
        box(x, y, x + 0.5, y + 0.5)
    # Office, top right: walls 0.25 m with a 2 m door on its bottom side.
    box(22.0, 19.0, 22.25, H_M)
    box(22.0, 19.0, 25.0, 19.25)
    box(27.0, 19.0, W_M, 19.25)
    return b


if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "src/uascollab/scenario/data/maps/warehouse.yaml"
    write_ros_map(out, draw(), RES)
    print(f"wrote {out}")
