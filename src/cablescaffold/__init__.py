"""cablescaffold: design, simulate and drive planar cable-suspended platforms.

The built-in rig ``"paper"`` is the movable scaffold prototype of Guleç & Şafak. Submodules
(layers, each importing only those below): ``rig``, ``kinematics``, ``statics``, ``workspace``,
``trajectory``, ``dynamics``, ``control``, ``sim``, ``plots``, ``cli``.

Heavy submodules load lazily, so ``import cablescaffold`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import InputError, RigError
from .rig import Rig, load_rig

__version__ = "0.1.0"
__all__ = ["Rig", "load_rig", "simulate", "InputError", "RigError", "__version__"]

_SUBMODULES = {
    "kinematics", "statics", "workspace", "trajectory", "dynamics", "control", "sim",
    "scenario", "sensors", "plots", "metrics", "paper", "report", "batch", "animate", "mjcf",
}


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name == "simulate":
        return importlib.import_module(".sim", __name__).simulate
    raise AttributeError(f"module 'cablescaffold' has no attribute {name!r}")
