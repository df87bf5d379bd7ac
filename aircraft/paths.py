"""Where the aircraft data lives: our derived model, and the jsbsim wheel's stock files.

The wheel is located with :mod:`importlib` so that this module does not import jsbsim
(only :mod:`aircraft.jsbsim_plant` does).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Final

MODEL_NAME: Final[str] = "A320-split"
"""JSBSim model name (folder and file stem) of the derived four-elevator A320."""

AIRCRAFT_DIR: Final[Path] = Path(__file__).resolve().parent
"""JSBSim aircraft path: holds ``A320-split/A320-split.xml``."""


def model_xml_path() -> Path:
    """The derived model's XML file."""
    return AIRCRAFT_DIR / MODEL_NAME / f"{MODEL_NAME}.xml"


def jsbsim_root() -> Path:
    """The jsbsim wheel's data root (``aircraft/``, ``engine/``, ``systems/``)."""
    spec = importlib.util.find_spec("jsbsim")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("the jsbsim package is not installed (pip install jsbsim==1.3.3)")
    return Path(next(iter(spec.submodule_search_locations)))


def stock_a320_xml() -> Path:
    """The wheel's stock A320 definition, from which ours is derived."""
    return jsbsim_root() / "aircraft" / "A320" / "A320.xml"
