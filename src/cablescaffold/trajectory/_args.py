"""Argument checks of the trajectory constructors (at the entry points only): a thin adapter
over :mod:`cablescaffold.validate` that raises :class:`~cablescaffold.errors.TrajectoryError`."""

from __future__ import annotations

import numpy as np

from .. import validate as V
from ..errors import TrajectoryError

# Most waypoints of one path: the corner geometry is computed waypoint by waypoint, so a
# million points would take minutes; a hand-made path has tens.
MAX_POINTS = 10_000
# Largest magnitude of any trajectory argument, SI units (m, rad, m/s, m/s^2, m/s^3, s): the
# profile formulas square and cube the limits (v_max**2 / a_max), so a larger value overflows
# to inf or raises OverflowError; no cable rig comes within 90 orders of magnitude of it.
MAX_MAGNITUDE = 1e100
# Most times accepted by one evaluate() call (the sampler has its own MAX_SAMPLES).
MAX_TIMES = 50_000_000


def _number(name: str, value, unit: str) -> float:
    """``value`` as a finite float of magnitude at most MAX_MAGNITUDE, or a TrajectoryError
    naming ``name``."""
    return V.number(name, value, unit, error=TrajectoryError, minimum=-MAX_MAGNITUDE,
                    maximum=MAX_MAGNITUDE)


def _positive(name: str, value, unit: str) -> float:
    return V.number(name, value, unit, error=TrajectoryError, positive=True,
                    maximum=MAX_MAGNITUDE)


def _optional_positive(name: str, value, unit: str) -> float | None:
    return None if value is None else _positive(name, value, unit)


def _nonnegative(name: str, value, unit: str) -> float:
    return V.number(name, value, unit, error=TrajectoryError, nonneg=True,
                    maximum=MAX_MAGNITUDE)


def _vector(name: str, value, shape: tuple, what: str) -> np.ndarray:
    """``value`` as a finite read-only float array of ``shape`` (None in ``shape`` matches any
    size; at most MAX_POINTS rows)."""
    arr = V.vector(name, value, shape, what, error=TrajectoryError,
                   max_size=MAX_POINTS * max(1, int(np.prod([s or 1 for s in shape]))))
    if arr.size and float(np.max(np.abs(arr))) > MAX_MAGNITUDE:
        raise TrajectoryError(f"{name}: values must be at most {MAX_MAGNITUDE:g} in magnitude",
                              name)
    return arr


def _pose(name: str, value) -> np.ndarray:
    return _vector(name, value, (3,), "a pose (x, y, theta) of shape (3,) in m, m, rad")


def _times(t) -> np.ndarray:
    """Times as a float array (any shape); NaN is refused, +-inf clamps like any other time."""
    if isinstance(t, str | bytes | dict):
        raise TrajectoryError(
            f"t: expected a time or an array of times in s, got {V.type_name(t)}", "t")
    try:
        arr = np.asarray(t, dtype=float)
    except OverflowError:
        raise TrajectoryError("t: a time is too large for a floating-point number",
                              "t") from None
    except (TypeError, ValueError, RecursionError):
        raise TrajectoryError(
            f"t: expected a time or an array of times in s, got {type(t).__name__}", "t"
        ) from None
    if arr.size > MAX_TIMES:
        raise TrajectoryError(f"t: {arr.size} times, more than the {MAX_TIMES} allowed", "t")
    if np.any(np.isnan(arr)):
        raise TrajectoryError("t: must not contain NaN", "t")
    return arr


def _fmt_pose(pose) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in pose) + ") m, m, rad"
