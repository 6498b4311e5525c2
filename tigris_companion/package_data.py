"""Where the package's data lives: the example missions and the SITL's JSBSim airframe.

The repository keeps them at its top, `mission/` and `sim/jsbsim_aircraft/`; a built wheel
carries the same folders inside the package, as `tigris_companion/missions/` and
`tigris_companion/jsbsim_aircraft/` (the `package-dir` mapping in pyproject.toml). An editable
install or a checkout finds the first, an installed wheel the second.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def _data_dir(installed_name: str, checkout_path: str) -> Path:
    """The folder inside an installed package, else the one at the top of the checkout."""
    installed = PACKAGE_DIR / installed_name
    return installed if installed.is_dir() else PACKAGE_DIR.parent / checkout_path


MISSION_DIR = _data_dir("missions", "mission")
AIRCRAFT_DIR = _data_dir("jsbsim_aircraft", "sim/jsbsim_aircraft")
