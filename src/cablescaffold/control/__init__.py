"""Control: gains and their units, reference planning, and the cord controllers.

Nothing here reaches into the plant: a controller sees encoder counts, measured currents and
time, as the microcontroller does, and the firmware mirrors it.
"""

from __future__ import annotations

from .controller import CordController, controller_step, controller_update
from .gains import GAIN_UNITS, convert_gains
from .reference import (
    CONTROLLERS,
    DEFAULT_TENSION_SET,
    MODE_POSITION,
    MODE_TENSION,
    Reference,
    plan,
)

__all__ = [
    "Reference",
    "plan",
    "convert_gains",
    "CordController",
    "controller_step",
    "controller_update",
    "CONTROLLERS",
    "GAIN_UNITS",
    "MODE_POSITION",
    "MODE_TENSION",
    "DEFAULT_TENSION_SET",
]
