"""Argument checks of the trajectory constructors (at the entry points only)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import TrajectoryError


def _number(name: str, value, unit: str) -> float:
    """``value`` as a finite float, or a TrajectoryError naming ``name``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TrajectoryError(
            f"{name}: expected a number in {unit}, got {type(value).__name__}", name
        )
    v = float(value)
    if not math.isfinite(v):
        raise TrajectoryError(f"{name}: must be finite, got {v} {unit}", name)
    return v


def _positive(name: str, value, unit: str) -> float:
    v = _number(name, value, unit)
    if not v > 0:
        raise TrajectoryError(f"{name}: must be positive, got {v:g} {unit}", name)
    return v


def _optional_positive(name: str, value, unit: str) -> float | None:
    return None if value is None else _positive(name, value, unit)


def _nonnegative(name: str, value, unit: str) -> float:
    v = _number(name, value, unit)
    if not v >= 0:
        raise TrajectoryError(f"{name}: must not be negative, got {v:g} {unit}", name)
    return v


def _vector(name: str, value, shape: tuple, what: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (None in ``shape`` matches any size)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(
            f"{name}: expected {what}, got {type(value).__name__}", name
        ) from None
    if arr.ndim != len(shape) or any(
        n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)
    ):
        raise TrajectoryError(f"{name}: expected {what}, got shape {arr.shape}", name)
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{name}: must be finite, got {arr.tolist()}", name)
    arr.flags.writeable = False
    return arr


def _pose(name: str, value) -> np.ndarray:
    return _vector(name, value, (3,), "a pose (x, y, theta) of shape (3,) in m, m, rad")


def _times(t) -> np.ndarray:
    """Times as a float array (any shape); NaN is refused, +-inf clamps like any other time."""
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(
            f"t: expected a time or an array of times in s, got {type(t).__name__}", "t"
        ) from None
    if np.any(np.isnan(arr)):
        raise TrajectoryError("t: must not contain NaN", "t")
    return arr


def _fmt_pose(pose) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in pose) + ") m, m, rad"

