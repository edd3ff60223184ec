"""The vehicle variants flown in docs/tracking.md ("Vehicles nobody tuned for").

    python docs/tracking_variants.py [px4|fresh|low] [FOLDER]

``px4`` (default): 18 variants of ``tests/vehicle/data/px4_sihsim_quadx.yaml``, motor time
constant 20, 50 or 100 ms, inertia 0.5, 1 or 2 times, mass 1 or 1.5 times (the rotors
unchanged, so thrust to weight 2.04 or 1.36), flown on the circle and the paper path
(Δt = 5 s); about 8 minutes on two cores.

``fresh``: 12 variants made after the authority bound was fixed, to check it on vehicles
it was not written against: the Hummingbird with motors of 30 or 60 ms, mass 1 or 2.5
times and inertia 1 or 3 times, and the Crazyflie with motors of 30 or 100 ms and mass 1
or 1.2 times; the circle only; about 3 minutes.

``low``: 5 vehicles of low thrust to weight (1.28-1.50), made after the climb margin
was chosen on the PX4 variants: the Hummingbird 7 and 8 times as heavy, the Crazyflie
1.3 and 1.4 times, RotorPy's brushless Crazyflie 2.5 times; the circle only; about a
minute.

Writes one parameter file per variant into FOLDER (default: a new temporary folder) and
flies them with ``uascollab bench tracking --no-speed`` (no wind), which prints the
table: ``paper``, ``robust`` and RotorPy's SE3 on the same RotorPy flight. Needs the
``rotorpy`` extra.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

BASE = Path(__file__).resolve().parents[1] / "tests" / "vehicle" / "data" / "px4_sihsim_quadx.yaml"
TAU_M = (0.02, 0.05, 0.1)
INERTIA_SCALE = (0.5, 1.0, 2.0)
MASS_SCALE = (1.0, 1.5)


def write_variants(folder: Path) -> list[Path]:
    """The 18 PX4 SIH parameter files, in the order of the table."""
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


def write_fresh_variants(folder: Path) -> list[Path]:
    """The 12 Hummingbird and Crazyflie parameter files (``base:`` a preset)."""
    from uascollab.vehicle.config import CRAZYFLIE, HUMMINGBIRD

    out = []
    cases: list[tuple[str, dict[str, Any], float, float, float]] = [
        ("hummingbird", HUMMINGBIRD, tau, m, i)
        for tau, m, i in itertools.product((0.03, 0.06), (1.0, 2.5), (1.0, 3.0))
    ] + [("crazyflie", CRAZYFLIE, tau, m, 1.0)
         for tau, m in itertools.product((0.03, 0.1), (1.0, 1.2))]  # fmt: skip
    for name, preset, tau, m_scale, i_scale in cases:
        params = {"base": name, "tau_m": tau, "mass": preset["mass"] * m_scale,
                  "inertia": [v * i_scale for v in preset["inertia"]]}  # fmt: skip
        path = folder / (f"{name}_tau{round(tau * 1000)}ms_mass{m_scale:g}x"
                         f"_inertia{i_scale:g}x.yaml")  # fmt: skip
        path.write_text(yaml.safe_dump(params))
        out.append(path)
    return out


def write_low_variants(folder: Path) -> list[Path]:
    """The 5 low thrust-to-weight parameter files (``base:`` a preset or RotorPy's)."""
    from uascollab.vehicle.config import CRAZYFLIE, HUMMINGBIRD

    cases = [("hummingbird", HUMMINGBIRD["mass"], 7.0), ("hummingbird", HUMMINGBIRD["mass"], 8.0),
             ("crazyflie", CRAZYFLIE["mass"], 1.3), ("crazyflie", CRAZYFLIE["mass"], 1.4),
             ("rotorpy:crazyfliebrushless", 0.044, 2.5)]  # fmt: skip
    out = []
    for base, mass, scale in cases:
        path = folder / f"{base.replace('rotorpy:', '')}_mass{scale:g}x.yaml"
        path.write_text(yaml.safe_dump({"base": base, "mass": mass * scale}))
        out.append(path)
    return out


SETS = {"px4": write_variants, "fresh": write_fresh_variants, "low": write_low_variants}


def main(argv: list[str]) -> int:
    which = argv[0] if argv and argv[0] in SETS else "px4"
    rest = argv[1:] if argv and argv[0] in SETS else argv
    folder = (Path(rest[0]).resolve() if rest  # bench runs in FOLDER: absolute paths
              else Path(tempfile.mkdtemp(prefix=f"{which}-variants-")))
    folder.mkdir(parents=True, exist_ok=True)
    files = SETS[which](folder)
    trajectories = ["circle", "paper"] if which == "px4" else ["circle"]
    cmd = ["uascollab", "bench", "tracking", "--no-speed", "--trajectory", *trajectories,
           "--vehicle", *map(str, files)]
    return subprocess.call(cmd, cwd=folder)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
