"""cablescaffold: design, simulate and drive planar cable-suspended platforms.

The built-in rig ``"paper"`` is the movable scaffold prototype of Guleç & Şafak. Subpackages,
each importing only those below it (docs/architecture.md)::

    cli            command line: parse, call, show
    batch          many runs over the cores
    viz            figures, animation, HTML report, the paper's tables
    sim            plant, integrator, sensors, compiled closed loop, result, metrics, scenarios
    control        gains and units, reference planning, cord controllers
    trajectory     motion profiles and paths
    model          rig description, the cable, kinematics, equilibrium, statics, workspace
    packs, validate, errors    named parameter packs, input checks, exceptions

The short names of the documented API (``from cablescaffold import kinematics, statics``,
``cablescaffold.plots``...) are the modules of those subpackages, loaded on first use, so
``import cablescaffold`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import InputError, RigError
from .model.rig import Rig, load_rig
from .version import __version__

__all__ = ["Rig", "load_rig", "simulate", "InputError", "RigError", "__version__"]

# subpackages and top-level modules, loaded on first use
_SUBMODULES = {"model", "trajectory", "control", "sim", "viz", "batch", "cli", "errors"}
# the documented short names -> the module they are
_ALIASES = {
    "rig": "model.rig",
    "kinematics": "model.kinematics",
    "cable": "model.cable",
    "equilibrium": "model.equilibrium",
    "statics": "model.statics",
    "workspace": "model.workspace",
    "scenario": "sim.scenario",
    "plots": "viz.plots",
    "animate": "viz.animate",
    "report": "viz.report",
    "paper": "viz.paper",
}


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES or name in _ALIASES:
        return importlib.import_module(f".{_ALIASES.get(name, name)}", __name__)
    if name == "simulate":
        return importlib.import_module(".sim", __name__).simulate
    raise AttributeError(f"module 'cablescaffold' has no attribute {name!r}")
