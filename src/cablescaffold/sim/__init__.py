"""Closed-loop simulation: plant, integrator, sensors, the compiled loop, result and metrics.

:func:`simulate` runs a scenario and returns a :class:`SimulationResult`.
"""

from __future__ import annotations

from .result import SimulationResult
from .run import simulate

__all__ = ["simulate", "SimulationResult"]
