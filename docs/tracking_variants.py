"""The 18 variants of RotorPy's PX4 SIH quad-X flown in docs/tracking.md.

    python docs/tracking_variants.py [FOLDER]

Writes one parameter file per variant of ``tests/vehicle/data/px4_sihsim_quadx.yaml``
into FOLDER (default: a new temporary folder): motor time constant 20, 50 or 100 ms,
inertia 0.5, 1 or 2 times, mass 1 or 1.5 times (the rotors unchanged, so thrust to
weight 2.04 or 1.36). Then flies each with ``uascollab bench tracking --no-speed
--trajectory circle paper`` (no wind; the paper path at Δt = 5 s) and prints its table:
``paper``, ``robust`` and RotorPy's SE3 on the same RotorPy flight. Needs the
``rotorpy`` extra; about 8 minutes on two cores.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

BASE = Path(__file__).resolve().parents[1] / "tests" / "vehicle" / "data" / "px4_sihsim_quadx.yaml"
TAU_M = (0.02, 0.05, 0.1)
INERTIA_SCALE = (0.5, 1.0, 2.0)
MASS_SCALE = (1.0, 1.5)


def write_variants(folder: Path) -> list[Path]:
    """The 18 parameter files, in the order of the table."""
    base = yaml.safe_load(BASE.read_text())
    out = []
    for tau, i_scale, m_scale in itertools.product(TAU_M, INERTIA_SCALE, MASS_SCALE):
        params = dict(base)
        params["tau_m"] = tau
        params["inertia"] = [v * i_scale for v in base["inertia"]]
        params["mass"] = base["mass"] * m_scale
        path = folder / f"px4_tau{round(tau * 1000)}ms_inertia{i_scale:g}x_mass{m_scale:g}x.yaml"
        path.write_text(yaml.safe_dump(params))
        out.append(path)
    return out


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else Path(tempfile.mkdtemp(prefix="px4-variants-"))
    folder.mkdir(parents=True, exist_ok=True)
    files = write_variants(folder)
    cmd = ["uascollab", "bench", "tracking", "--no-speed", "--trajectory", "circle", "paper",
           "--vehicle", *map(str, files)]
    return subprocess.call(cmd, cwd=folder)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
