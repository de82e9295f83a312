"""Motion profiles and paths: reference poses of the platform over time.

Two layers, as elsewhere in the package: pure functions, and thin classes on top.

* 1-D rest-to-rest profiles, pure functions vectorised over time: :func:`trapezoid_profile`
  (the paper's trapezoidal velocity) and :func:`scurve_profile` (jerk-limited, 7 phases), with
  :func:`trapezoid_duration` and :func:`scurve_duration`.
* Trajectories of the pose (x, y, theta): a geometric path ``q(s)`` parameterised by the arc
  length ``s`` of the platform centre (m; by the rotation angle, rad, for a rotation in place),
  driven along by a profile ``s(t)``. By the chain rule

  .. math:: \\dot q = q'(s)\\,\\dot s, \\qquad \\ddot q = q''(s)\\,\\dot s^2 + q'(s)\\,\\ddot s,

  so velocity and acceleration are exact, not differenced. The base class :class:`Trajectory`
  fixes the interface (``duration``, ``start``, ``goal``, ``evaluate(t)``, ``sample(rate)``);
  :func:`trapezoid`, :func:`scurve`, :func:`waypoints` and :func:`arc` build the concrete ones.

Conventions: SI units (m, rad, s); a pose is (x, y, theta), arrays (..., 3); time series are
(T, ...) with time first. Profiles are right-continuous: at ``t = 0`` the acceleration is
already the first phase's (``a_max`` for a trapezoid); before ``t = 0`` and from ``t = duration``
on, velocity and acceleration are zero.

Bad requests raise :class:`~cablescaffold.errors.TrajectoryError` naming the argument and the
reason. Given a rig, every constructor also checks that the platform stays inside the frame
(:func:`check_inside_frame`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import TrajectoryError
from .rig import GEOMETRY_RTOL, Rig, load_rig

__all__ = [
    "trapezoid_profile",
    "trapezoid_duration",
    "scurve_profile",
    "scurve_duration",
    "TrajectorySample",
    "Trajectory",
    "PathTrajectory",
    "LineTrajectory",
    "ArcTrajectory",
    "WaypointTrajectory",
    "trapezoid",
    "scurve",
    "waypoints",
    "arc",
    "check_inside_frame",
    "LENGTH_TOL",
    "FRAME_CHECK_RATE",
    "FRAME_CHECK_MIN_SAMPLES",
    "MAX_SAMPLES",
]

# A translation of at most this length (m) counts as none: start and goal then differ by a
# rotation only, and the profile runs on theta. Far below any positioning resolution of a cable
# rig (an encoder count is ~1e-5 m), far above the rounding of coordinates of order 1 m.
LENGTH_TOL = 1e-12

# When the end time lies within this fraction of a sampling period after the last grid time,
# sample() moves that grid time to the end instead of adding a near-duplicate sample.
SAMPLE_TIME_RTOL = 1e-9

# sample() refuses to build more samples than this (80 MB per (T, 3) array): a rate mistyped by
# orders of magnitude should fail with a message, not exhaust the memory.
MAX_SAMPLES = 10_000_000

# The frame check samples the trajectory at least this densely, Hz, and with at least
# FRAME_CHECK_MIN_SAMPLES samples: at the speeds of a cable scaffold (cm/s) the platform moves
# well under a millimetre between samples, and the corners move along smooth curves in between.
FRAME_CHECK_RATE = 200.0
FRAME_CHECK_MIN_SAMPLES = 200


# --------------------------------------------------------------------------------------------
# argument checks (at the entry points only)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# 1-D profiles: piecewise-polynomial phases (constant jerk in each)
# --------------------------------------------------------------------------------------------


class _Phases(NamedTuple):
    """A rest-to-rest profile as consecutive phases of constant jerk.

    ``times`` (n + 1,) are the phase start times and, last, the duration, s. ``pos``, ``vel``
    (n,) are the state at each phase start; ``acc`` (n,) the acceleration at each phase start
    (may jump between phases); ``jerk`` (n,) the constant jerk of each phase. Units: those of
    ``distance`` (m or rad) per s, s^2, s^3.
    """

    times: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    jerk: np.ndarray
    distance: float

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _make_phases(distance: float, durations, acc, jerk) -> _Phases:
    """Integrate the phases exactly from rest at s = 0."""
    d = np.maximum(np.asarray(durations, dtype=float), 0.0)  # rounding may give -1e-17
    acc = np.asarray(acc, dtype=float)
    jerk = np.asarray(jerk, dtype=float)
    n = d.size
    pos = np.zeros(n)
    vel = np.zeros(n)
    for k in range(n - 1):
        vel[k + 1] = vel[k] + d[k] * (acc[k] + d[k] * jerk[k] / 2.0)
        pos[k + 1] = pos[k] + d[k] * (vel[k] + d[k] * (acc[k] / 2.0 + d[k] * jerk[k] / 6.0))
    times = np.concatenate([[0.0], np.cumsum(d)])
    return _Phases(times, pos, vel, acc, jerk, float(distance))


def _trapezoid_phases(distance: float, v_max: float, a_max: float) -> _Phases:
    """Accelerate at a_max, cruise at v_max, decelerate at a_max (cruise may vanish)."""
    if distance <= 0.0:
        return _make_phases(0.0, [0.0], [0.0], [0.0])
    if distance >= v_max**2 / a_max:
        t_acc = v_max / a_max
        t_cruise = distance / v_max - t_acc
    else:  # triangular: the peak speed sqrt(distance * a_max) stays below v_max
        t_acc = math.sqrt(distance / a_max)
        t_cruise = 0.0
    return _make_phases(distance, [t_acc, t_cruise, t_acc], [a_max, 0.0, -a_max], [0.0] * 3)


def _scurve_phases(distance: float, v_max: float, a_max: float, j_max: float) -> _Phases:
    """Seven phases: jerk +j, 0, -j (accelerate), cruise, -j, 0, +j (decelerate).

    The cases, with the peak acceleration a_p = j t_j and the peak speed v_p:

    1. v_max reached: a_p = min(a_max, sqrt(v_max j)), the constant-acceleration time
       v_max / a_p - t_j, cruise for distance / v_max - (t_j + v_max / a_p).
    2. v_max not reached, a_max reached (distance >= 2 a^3 / j^2): no cruise;
       v_p (t_j + v_p / a) = distance gives v_p = a/2 (sqrt((a/j)^2 + 4 distance / a) - a/j).
    3. neither: four jerk phases of t_j = (distance / (2 j))^(1/3) each.
    """
    if distance <= 0.0:
        return _make_phases(0.0, [0.0], [0.0], [0.0])
    j = j_max
    a_p = min(a_max, math.sqrt(v_max * j))
    t_j = a_p / j
    if distance >= v_max * (t_j + v_max / a_p):  # case 1
        t_ca = v_max / a_p - t_j
        t_cv = distance / v_max - (t_j + v_max / a_p)
    elif distance >= 2.0 * a_max**3 / j**2:  # case 2
        a_p, t_j = a_max, a_max / j
        v_p = 0.5 * a_max * (math.sqrt(t_j**2 + 4.0 * distance / a_max) - t_j)
        t_ca = v_p / a_max - t_j
        t_cv = 0.0
    else:  # case 3
        t_j = (distance / (2.0 * j)) ** (1.0 / 3.0)
        a_p = j * t_j
        t_ca = t_cv = 0.0
    return _make_phases(
        distance,
        [t_j, t_ca, t_j, t_cv, t_j, t_ca, t_j],
        [0.0, a_p, a_p, 0.0, 0.0, -a_p, -a_p],
        [j, 0.0, -j, 0.0, -j, 0.0, j],
    )


def _eval_phases(ph: _Phases, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, speed, acceleration of the profile at times ``t`` (any shape), clamped."""
    duration = ph.times[-1]
    tc = np.clip(t, 0.0, duration)
    k = np.clip(np.searchsorted(ph.times, tc, side="right") - 1, 0, ph.jerk.size - 1)
    tau = tc - ph.times[k]
    j, a0, v0, s0 = ph.jerk[k], ph.acc[k], ph.vel[k], ph.pos[k]
    s = s0 + tau * (v0 + tau * (a0 / 2.0 + tau * j / 6.0))
    sd = v0 + tau * (a0 + tau * j / 2.0)
    sdd = a0 + tau * j
    before = t < 0.0
    after = t >= duration
    rest = before | after
    s = np.where(after, ph.distance, np.where(before, 0.0, s))
    return s, np.where(rest, 0.0, sd), np.where(rest, 0.0, sdd)


def _checked_trapezoid(distance, v_max, a_max) -> _Phases:
    """Trapezoid phases after checking the public arguments (names and units in messages)."""
    return _trapezoid_phases(
        _nonnegative("distance", distance, "m"),
        _positive("v_max", v_max, "m/s"),
        _positive("a_max", a_max, "m/s^2"),
    )


def _checked_scurve(distance, v_max, a_max, j_max) -> _Phases:
    """S-curve phases after checking the public arguments (names and units in messages)."""
    return _scurve_phases(
        _nonnegative("distance", distance, "m"),
        _positive("v_max", v_max, "m/s"),
        _positive("a_max", a_max, "m/s^2"),
        _positive("j_max", j_max, "m/s^3"),
    )


def trapezoid_profile(t, distance, v_max, a_max):
    """Trapezoidal velocity profile from rest to rest (the paper's reference).

    Accelerates at ``a_max`` to ``v_max``, cruises, and decelerates at ``a_max`` to stop after
    ``distance``. When ``distance < v_max**2 / a_max`` the cruise vanishes and the profile is
    triangular, peaking at ``sqrt(distance * a_max)``.

    Parameters
    ----------
    t : float or array_like, any shape S, s
        Times. Before 0 the profile rests at 0, from the duration on at ``distance``.
    distance : float, m (or rad)
        Distance to cover, >= 0.
    v_max : float, m/s (or rad/s)
        Speed limit, > 0.
    a_max : float, m/s^2 (or rad/s^2)
        Acceleration (and deceleration) limit, > 0.

    Returns
    -------
    s, sd, sdd : ndarray, shape S
        Position (m), speed (m/s) and acceleration (m/s^2) along the profile. The profile is
        right-continuous: ``sdd`` at ``t = 0`` is ``a_max`` (unless ``distance`` is 0).

    Raises
    ------
    TrajectoryError
        A limit is not finite and positive, ``distance`` is negative, or ``t`` holds NaN.

    Examples
    --------
    >>> s, sd, sdd = trapezoid_profile([0.0, 1.0, 100.0], 1.0, 0.5, 0.5)
    >>> s.tolist(), sd.tolist()
    ([0.0, 0.25, 1.0], [0.0, 0.5, 0.0])
    """
    tt = _times(t)
    return _eval_phases(_checked_trapezoid(distance, v_max, a_max), tt)


def trapezoid_duration(distance, v_max, a_max) -> float:
    """Duration of :func:`trapezoid_profile`, s.

    Parameters
    ----------
    distance : float, m
        Distance, >= 0.
    v_max : float, m/s
        Speed limit, > 0.
    a_max : float, m/s^2
        Acceleration limit, > 0.

    Returns
    -------
    float, s
        ``distance / v_max + v_max / a_max`` when v_max is reached, ``2 sqrt(distance / a_max)``
        otherwise (triangular profile), 0 for no distance.

    Examples
    --------
    >>> round(trapezoid_duration(1.0, 0.5, 0.5), 12)
    3.0
    """
    return _checked_trapezoid(distance, v_max, a_max).duration


def scurve_profile(t, distance, v_max, a_max, j_max):
    """Jerk-limited (S-curve) profile from rest to rest, seven phases.

    Jerk ``+j, 0, -j`` while accelerating, cruise, ``-j, 0, +j`` while decelerating. When
    ``distance`` is too short (or ``v_max`` too low) to reach ``a_max``, or to reach ``v_max``,
    the constant phases vanish and the peaks are computed exactly (see the cases below).

    Parameters
    ----------
    t : float or array_like, any shape S, s
        Times; clamped as in :func:`trapezoid_profile`.
    distance : float, m (or rad)
        Distance to cover, >= 0.
    v_max : float, m/s
        Speed limit, > 0.
    a_max : float, m/s^2
        Acceleration limit, > 0.
    j_max : float, m/s^3
        Jerk limit, > 0.

    Returns
    -------
    s, sd, sdd : ndarray, shape S
        Position (m), speed (m/s) and acceleration (m/s^2); the acceleration is continuous.

    Notes
    -----
    With ``a_p = min(a_max, sqrt(v_max j_max))`` the full profile lasts
    ``distance / v_max + v_max / a_p + a_p / j_max``. Shorter moves: if
    ``distance >= 2 a_max^3 / j_max^2`` the peak acceleration is still ``a_max`` and the peak
    speed solves ``v (v / a_max + a_max / j_max) = distance``; below that, four jerk phases of
    ``(distance / (2 j_max))^(1/3)`` each make up the whole move.

    Raises
    ------
    TrajectoryError
        A limit is not finite and positive, ``distance`` is negative, or ``t`` holds NaN.
    """
    tt = _times(t)
    return _eval_phases(_checked_scurve(distance, v_max, a_max, j_max), tt)


def scurve_duration(distance, v_max, a_max, j_max) -> float:
    """Duration of :func:`scurve_profile`, s.

    Parameters
    ----------
    distance : float, m
        Distance, >= 0.
    v_max : float, m/s
        Speed limit, > 0.
    a_max : float, m/s^2
        Acceleration limit, > 0.
    j_max : float, m/s^3
        Jerk limit, > 0.

    Returns
    -------
    float, s

    Examples
    --------
    >>> round(scurve_duration(1.0, 0.5, 0.5, 5.0), 12)  # 1/0.5 + 0.5/0.5 + 0.5/5
    3.1
    """
    return _checked_scurve(distance, v_max, a_max, j_max).duration


class _Profile:
    """Consecutive rest-to-rest runs along the path: run r covers [offset_r, offset_r + d_r]."""

    def __init__(self, runs: list[tuple[float, _Phases]]):
        self.offsets = [float(o) for o, _ in runs]
        self.phases = [p for _, p in runs]
        durations = [p.duration for p in self.phases]
        self.t0 = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self.duration = float(np.sum(durations))

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path parameter, its rate and its second derivative at times ``t`` (1-D)."""
        if len(self.phases) == 1:
            s, sd, sdd = _eval_phases(self.phases[0], t)
            return s + self.offsets[0], sd, sdd
        r = np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, len(self.phases) - 1)
        s, sd, sdd = np.empty_like(t), np.empty_like(t), np.empty_like(t)
        for i, (ph, off, t0) in enumerate(zip(self.phases, self.offsets, self.t0, strict=True)):
            m = r == i
            si, sdi, sddi = _eval_phases(ph, t[m] - t0)
            s[m], sd[m], sdd[m] = si + off, sdi, sddi
        return s, sd, sdd


# --------------------------------------------------------------------------------------------
# paths: pieces of (x, y) over arc length, and theta over arc length
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Line:
    """(x, y) = origin + sigma * direction, sigma in [0, length]."""

    origin: np.ndarray  # (2,), m
    direction: np.ndarray  # (2,), d(x, y)/ds (a unit vector, unless s is a rotation angle)
    length: float

    def eval(self, sig: np.ndarray):
        # column by column (origin + sig * direction): numpy's loops then run along sig
        pos = np.empty((sig.size, 2), order="F")
        np.add(self.origin[0], sig * self.direction[0], out=pos[:, 0])
        np.add(self.origin[1], sig * self.direction[1], out=pos[:, 1])
        d = np.broadcast_to(self.direction, pos.shape)
        return pos, d, np.zeros_like(pos)


@dataclass(frozen=True)
class _Arc:
    """(x, y) = center + radius (cos phi, sin phi), phi = angle0 + sense * sigma / radius."""

    center: np.ndarray  # (2,), m
    radius: float  # m
    angle0: float  # rad
    sense: float  # +1 counter-clockwise, -1 clockwise
    length: float  # m

    def eval(self, sig: np.ndarray):
        phi = self.angle0 + self.sense * sig / self.radius
        c, s = np.cos(phi), np.sin(phi)
        radial = np.stack([c, s], axis=-1)
        pos = self.center + self.radius * radial
        d = self.sense * np.stack([-s, c], axis=-1)
        return pos, d, -radial / self.radius


class _Theta:
    """theta(s): piecewise linear through (knots, values), kinks rounded by parabolas.

    Around knot c, over [knots[c] - widths[c], knots[c] + widths[c]], the slope changes
    linearly from one segment's to the next (a parabolic blend), so theta is C1 there.
    """

    def __init__(self, knots, values, widths):
        self.knots = np.asarray(knots, dtype=float)
        self.values = np.asarray(values, dtype=float)
        self.widths = np.asarray(widths, dtype=float)
        dk, dv = np.diff(self.knots), np.diff(self.values)
        self.slopes = np.divide(dv, dk, out=np.zeros_like(dv), where=dk > 0)

    def eval(self, s: np.ndarray):
        """theta, d theta / ds, d2 theta / ds2 at ``s`` (1-D); for one segment without blends
        the last two may be scalars (they broadcast where they are stored)."""
        if self.slopes.size == 1:  # one segment: no search, no blends; the same numbers
            return self.values[0] + self.slopes[0] * (s - self.knots[0]), self.slopes[0], 0.0
        i = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, self.slopes.size - 1)
        th = self.values[i] + self.slopes[i] * (s - self.knots[i])
        d = self.slopes[i].copy()
        dd = np.zeros_like(s)
        for c in np.flatnonzero(self.widths > 0):
            w = self.widths[c]
            x = s - self.knots[c]
            m = np.abs(x) < w
            xm = x[m]
            dm = self.slopes[c] - self.slopes[c - 1]
            th[m] += dm * ((xm + w) ** 2 / (4.0 * w) - np.maximum(xm, 0.0))
            # the base slope at x = 0 is already the right-hand one (searchsorted "right")
            d[m] += dm * ((xm + w) / (2.0 * w) - (xm >= 0))
            dd[m] += dm / (2.0 * w)
        return th, d, dd


class _Path:
    """Pose q(s) = (x(s), y(s), theta(s)) for s in [0, length], with q'(s) and q''(s)."""

    def __init__(self, pieces: list, theta: _Theta):
        self.pieces = pieces
        self.theta = theta
        lengths = [p.length for p in pieces]
        self.starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        self.length = float(np.sum(lengths))
        # q''(s) = 0 everywhere: one line, theta linear in s
        self.straight = (len(pieces) == 1 and isinstance(pieces[0], _Line)
                         and theta.slopes.size == 1)

    def eval(self, s: np.ndarray):
        """q, q', q'' at path parameters ``s`` (1-D), each (N, 3)."""
        s = np.clip(s, 0.0, self.length)
        # column-major (N, 3): each coordinate contiguous, for the column-wise arithmetic
        q, dq, ddq = (np.empty((s.size, 3), order="F") for _ in range(3))
        if len(self.pieces) == 1:  # one piece (a line): no masks needed, same numbers
            q[:, :2], dq[:, :2], ddq[:, :2] = self.pieces[0].eval(s - self.starts[0])
        else:
            k = np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0,
                        len(self.pieces) - 1)
            for i, piece in enumerate(self.pieces):
                m = k == i
                q[m, :2], dq[m, :2], ddq[m, :2] = piece.eval(s[m] - self.starts[i])
        q[:, 2], dq[:, 2], ddq[:, 2] = self.theta.eval(s)
        return q, dq, ddq


# --------------------------------------------------------------------------------------------
# results and trajectories
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrajectorySample:
    """Reference poses and their derivatives at given times.

    From :meth:`Trajectory.sample` the times are a 1-D grid, so ``t`` has shape (T,) and the
    others (T, 3). From :meth:`Trajectory.evaluate` the shapes follow the times given: ``t``
    of shape S gives S + (3,) (so (3,) for a scalar time). Arrays are read-only.

    Attributes
    ----------
    t : ndarray, shape (T,), s
        Times.
    pose : ndarray, shape (T, 3), (m, m, rad)
        Pose (x, y, theta) of the platform.
    velocity : ndarray, shape (T, 3), (m/s, m/s, rad/s)
        Time derivative of the pose.
    acceleration : ndarray, shape (T, 3), (m/s^2, m/s^2, rad/s^2)
        Second time derivative of the pose.
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self):
        for name in ("t", "pose", "velocity", "acceleration"):
            a = np.array(getattr(self, name), dtype=float)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @classmethod
    def _owned(cls, t, pose, velocity, acceleration) -> TrajectorySample:
        """A sample of arrays made for it (pose, velocity, acceleration: not copied again,
        only made read-only; ``t`` is copied as usual)."""
        out = object.__new__(cls)
        t = np.array(t, dtype=float)
        for name, a in (("t", t), ("pose", pose), ("velocity", velocity),
                        ("acceleration", acceleration)):
            a.flags.writeable = False
            object.__setattr__(out, name, a)
        return out

    @property
    def speed(self) -> np.ndarray:
        """Translational speed of the platform centre, |(x', y')|, shape (T,), m/s."""
        return np.hypot(self.velocity[..., 0], self.velocity[..., 1])


class Trajectory:
    """A reference motion of the platform from ``start`` to ``goal`` over ``duration``.

    Subclasses implement :meth:`_state` on times inside [0, duration]; this class handles
    the times outside (holding the start before 0 and the goal from ``duration`` on, at rest),
    the shapes and the sampling.

    Parameters
    ----------
    duration : float, s
        Duration, >= 0.
    start, goal : array_like, shape (3,), (m, m, rad)
        First and last pose.
    """

    def __init__(self, duration: float, start, goal):
        self._duration = _nonnegative("duration", duration, "s")
        self._start = _pose("start", start)
        self._goal = _pose("goal", goal)

    @property
    def duration(self) -> float:
        """Duration of the motion, s."""
        return self._duration

    @property
    def start(self) -> np.ndarray:
        """Pose at t <= 0, shape (3,), (m, m, rad)."""
        return self._start

    @property
    def goal(self) -> np.ndarray:
        """Pose at t >= duration, shape (3,), (m, m, rad)."""
        return self._goal

    def _state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, velocity, acceleration, each (N, 3), at times ``t`` (N,) in [0, duration]."""
        raise NotImplementedError

    def evaluate(self, t) -> TrajectorySample:
        """The reference at times ``t``.

        Parameters
        ----------
        t : float or array_like, any shape S, s
            Times. Before 0 the result holds ``start``, from ``duration`` on it holds ``goal``,
            both with zero velocity and acceleration. NaN is refused.

        Returns
        -------
        TrajectorySample
            ``t`` of shape S, ``pose``, ``velocity``, ``acceleration`` of shape S + (3,).
        """
        tt = _times(t)
        flat = tt.reshape(-1)
        pose, vel, acc = self._state(np.clip(flat, 0.0, self._duration))
        before = flat < 0.0
        after = flat >= self._duration
        rest = before | after
        if rest.any():
            pose[before] = self._start
            pose[after] = self._goal
            vel[rest] = 0.0
            acc[rest] = 0.0
        shape = tt.shape + (3,)
        return TrajectorySample._owned(tt, pose.reshape(shape), vel.reshape(shape),
                                       acc.reshape(shape))

    def sample(self, rate) -> TrajectorySample:
        """The reference on a uniform time grid that ends exactly at ``duration``.

        Parameters
        ----------
        rate : float, Hz
            Samples per second, > 0. The times are 0, 1/rate, 2/rate, ... and ``duration``
            (added when it is not on the grid, so the last step may be shorter).

        Returns
        -------
        TrajectorySample
            ``t`` (T,), the others (T, 3); T = 1 for a zero-duration trajectory.

        Raises
        ------
        TrajectoryError
            ``rate`` is not finite and positive, or it would give more than MAX_SAMPLES.
        """
        r = _positive("rate", rate, "Hz")
        n = math.floor(self._duration * r + SAMPLE_TIME_RTOL)
        if n + 2 > MAX_SAMPLES:
            raise TrajectoryError(
                f"rate: {r:g} Hz over {self._duration:g} s gives {n + 1} samples, more than "
                f"the {MAX_SAMPLES} allowed",
                "rate",
            )
        times = np.arange(n + 1) / r
        if self._duration - times[-1] > SAMPLE_TIME_RTOL / r:
            times = np.append(times, self._duration)
        else:
            times[-1] = self._duration
        return self.evaluate(times)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(duration={self._duration:.6g} s, "
            f"start={_fmt_pose(self._start)}, goal={_fmt_pose(self._goal)})"
        )


class PathTrajectory(Trajectory):
    """A geometric path of the pose driven by a 1-D profile of its parameter.

    Built by the subclasses; the path parameter ``s`` is the arc length of the platform centre
    (m), or the rotation angle (rad) for a rotation in place.
    """

    def __init__(self, path: _Path, profile: _Profile, start, goal):
        super().__init__(profile.duration, start, goal)
        self._path = path
        self._profile = profile

    @property
    def length(self) -> float:
        """Total path parameter: arc length of the centre, m (rotation angle, rad, in place)."""
        return self._path.length

    def _state(self, t):
        s, sd, sdd = self._profile(t)
        q, dq, ddq = self._path.eval(s)
        # vel = dq sd, acc = ddq sd^2 + dq sdd, column by column (long contiguous loops)
        vel = np.empty_like(dq)
        acc = np.empty_like(ddq)
        sd2 = sd**2
        for j in range(q.shape[1]):
            np.multiply(dq[:, j], sd, out=vel[:, j])
            if self._path.straight:  # ddq = 0 (a line at constant rate of rotation)
                np.multiply(dq[:, j], sdd, out=acc[:, j])
            else:
                np.add(ddq[:, j] * sd2, dq[:, j] * sdd, out=acc[:, j])
        return q, vel, acc

    def progress(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path parameter and its derivatives at times ``t``.

        Parameters
        ----------
        t : float or array_like, any shape S, s

        Returns
        -------
        s, sd, sdd : ndarray, shape S
            Path parameter (m, or rad in place), its rate and its second derivative;
            non-decreasing in ``t``, 0 before the start and ``length`` after the end.
        """
        tt = _times(t)
        s, sd, sdd = self._profile(tt.reshape(-1))
        return s.reshape(tt.shape), sd.reshape(tt.shape), sdd.reshape(tt.shape)

    def pose_at(self, s) -> np.ndarray:
        """Pose on the path at path parameter ``s``.

        Parameters
        ----------
        s : float or array_like, any shape S, m (rad for a rotation in place)
            Clamped to [0, length].

        Returns
        -------
        ndarray, shape S + (3,), (m, m, rad)
        """
        ss = np.asarray(s, dtype=float)
        q, _, _ = self._path.eval(ss.reshape(-1))
        return q.reshape(ss.shape + (3,))


def _frame_check(traj: Trajectory, rig) -> None:
    if rig is not None:
        check_inside_frame(traj, rig)


class LineTrajectory(PathTrajectory):
    """Straight line in (x, y), theta carried along by the same normalised profile.

    ``theta = theta0 + s / D * dtheta`` with ``D`` the translation distance (the paper's
    profile). With no translation (D <= LENGTH_TOL) the profile runs on theta instead, with
    the angular limits. ``start == goal`` gives a valid trajectory of duration 0.

    Parameters
    ----------
    start, goal : array_like, shape (3,), (m, m, rad)
        First and last pose.
    v_max : float, m/s
        Speed limit of the platform centre along the line, > 0.
    a_max : float, m/s^2
        Acceleration limit along the line, > 0.
    j_max : float or None, m/s^3
        Jerk limit: None for a trapezoidal profile, a number for an S-curve.
    omega_max : float, optional, rad/s
        Angular speed limit. Required for a rotation in place; with a translation, when given,
        the common profile is slowed so that |theta'| <= omega_max too.
    alpha_max : float, optional, rad/s^2
        Angular acceleration limit, likewise.
    angular_jerk_max : float, optional, rad/s^3
        Angular jerk limit, likewise (S-curve only; required for an S-curve rotation in place).
    rig : Rig or str, optional
        When given, the platform must stay inside the frame (:func:`check_inside_frame`).

    Attributes
    ----------
    profile_kind : str
        ``"trapezoid"`` or ``"scurve"``.
    """

    def __init__(
        self, start, goal, v_max, a_max, j_max=None, *, omega_max=None, alpha_max=None,
        angular_jerk_max=None, rig: Rig | str | None = None,
    ):
        p0, p1 = _pose("start", start), _pose("goal", goal)
        v = _positive("v_max", v_max, "m/s")
        a = _positive("a_max", a_max, "m/s^2")
        j = _optional_positive("j_max", j_max, "m/s^3")
        ang = {
            "omega_max": _optional_positive("omega_max", omega_max, "rad/s"),
            "alpha_max": _optional_positive("alpha_max", alpha_max, "rad/s^2"),
        }
        if j is not None:
            ang["angular_jerk_max"] = _optional_positive(
                "angular_jerk_max", angular_jerk_max, "rad/s^3"
            )
        elif angular_jerk_max is not None:
            raise TrajectoryError(
                "angular_jerk_max: only an S-curve has a jerk limit (use scurve())",
                "angular_jerk_max",
            )
        dxy = p1[:2] - p0[:2]
        dist = float(np.hypot(*dxy))
        dth = float(p1[2] - p0[2])
        if dist > LENGTH_TOL:
            length = dist
            lim = [v, a, j]
            if dth != 0.0:  # theta' = s' * dth / D: slow the profile for the angular limits
                ratio = dist / abs(dth)
                for i, w in enumerate(ang.values()):
                    if w is not None:
                        lim[i] = min(lim[i], w * ratio)
        elif dth != 0.0:
            missing = [name for name, w in ang.items() if w is None]
            if missing:
                raise TrajectoryError(
                    f"{missing[0]}: required for a rotation in place (start and goal differ "
                    f"only in theta, by {dth:g} rad); give {', '.join(missing)}",
                    missing[0],
                )
            length = abs(dth)
            lim = [ang["omega_max"], ang["alpha_max"], ang.get("angular_jerk_max")]
        else:
            length = 0.0
            lim = [v, a, j]
        if j is None:
            phases = _trapezoid_phases(length, lim[0], lim[1])
        else:
            phases = _scurve_phases(length, lim[0], lim[1], lim[2])
        direction = dxy / length if length > 0.0 else np.zeros(2)
        path = _Path(
            [_Line(np.array(p0[:2]), direction, length)],
            _Theta([0.0, length], [p0[2], p1[2]], [0.0, 0.0]),
        )
        super().__init__(path, _Profile([(0.0, phases)]), p0, p1)
        self.profile_kind = "trapezoid" if j is None else "scurve"
        _frame_check(self, rig)


class ArcTrajectory(PathTrajectory):
    """The platform centre on a circular arc, trapezoidal profile along the arc length.

    The cruise speed is ``min(v_max, sqrt(a_max * radius))``, so the centripetal acceleration
    stays within ``a_max``; the tangential acceleration is ``a_max`` while speeding up and
    slowing down (the two components are each bounded by ``a_max``, their magnitude by
    ``sqrt(2) a_max``). theta is linear in arc length.

    Parameters
    ----------
    center : array_like, shape (2,), m
        Centre of the circle in the frame.
    radius : float, m
        Radius, > 0.
    start_angle, end_angle : float, rad
        Polar angles of the first and last point around ``center``; counter-clockwise when
        ``end_angle > start_angle``. More than a full turn is allowed.
    v_max : float, m/s
        Speed limit along the arc, > 0.
    a_max : float, m/s^2
        Limit of the tangential and of the centripetal acceleration, > 0.
    theta_start : float, rad
        Platform orientation at the start.
    theta_end : float, optional, rad
        Orientation at the end (default: ``theta_start``).
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Attributes
    ----------
    center : ndarray, shape (2,), m
    radius : float, m
    start_angle, end_angle : float, rad
    speed : float, m/s
        Cruise speed after the centripetal cap.
    """

    def __init__(
        self, center, radius, start_angle, end_angle, v_max, a_max, *, theta_start=0.0,
        theta_end=None, rig: Rig | str | None = None,
    ):
        c = _vector("center", center, (2,), "a point (x, y) of shape (2,) in m")
        R = _positive("radius", radius, "m")
        a0 = _number("start_angle", start_angle, "rad")
        a1 = _number("end_angle", end_angle, "rad")
        v = _positive("v_max", v_max, "m/s")
        a = _positive("a_max", a_max, "m/s^2")
        th0 = _number("theta_start", theta_start, "rad")
        th1 = th0 if theta_end is None else _number("theta_end", theta_end, "rad")
        sweep = a1 - a0
        length = R * abs(sweep)
        if length == 0.0 and th1 != th0:
            raise TrajectoryError(
                "end_angle: equals start_angle, so the arc has no length and theta cannot turn "
                "along it (use trapezoid() with omega_max, alpha_max for a rotation in place)",
                "end_angle",
            )
        self.center, self.radius = c, R
        self.start_angle, self.end_angle = a0, a1
        self.speed = min(v, math.sqrt(a * R))
        piece = _Arc(np.array(c), R, a0, 1.0 if sweep >= 0 else -1.0, length)
        path = _Path([piece], _Theta([0.0, length], [th0, th1], [0.0, 0.0]))
        start = [c[0] + R * math.cos(a0), c[1] + R * math.sin(a0), th0]
        goal = [c[0] + R * math.cos(a1), c[1] + R * math.sin(a1), th1]
        profile = _Profile([(0.0, _trapezoid_phases(length, self.speed, a))])
        super().__init__(path, profile, start, goal)
        _frame_check(self, rig)


class WaypointTrajectory(PathTrajectory):
    """Straight segments through waypoints, corners rounded by circular arcs.

    Geometry: each interior corner ``c`` with turning angle ``phi_c`` is rounded by an arc
    tangent to both segments, of radius ``R_c = min(blend_radius, h / tan(|phi_c| / 2))`` where
    ``h`` is half the shorter adjacent segment, so a blend takes at most half of each segment.
    The path passes at ``R_c (1 / cos(phi_c / 2) - 1)`` from the corner (through it when
    ``R_c = 0``).

    Timing: ``blend_radius = 0`` stops at every interior waypoint (one rest-to-rest trapezoid
    per segment, one after the other). Otherwise one trapezoid runs over the whole arc length,
    stopping only at the end, its speed capped at ``sqrt(a_max R_c)`` for the smallest blend
    radius, so that the centripetal acceleration stays within ``a_max``. (A corner that cannot
    be rounded at all, a reversal with ``phi_c = pi``, becomes a stop; the path is then timed
    as consecutive runs between such stops. A corner that nearly reverses gets a small radius,
    and so slows its whole run.)

    Orientation: theta is piecewise linear in arc length through the waypoints' theta values,
    with the knot of an interior waypoint at the point of the path nearest to it (the middle
    of its blend arc). When ``blend_radius > 0`` each kink is rounded by a parabola in arc
    length over ``+-w_c`` around its knot, ``w_c = min(blend_radius, half of each adjacent knot
    interval)``, so theta' is continuous and theta passes within ``|dslope| w_c / 4`` of the
    waypoint's value. With ``blend_radius = 0`` theta passes exactly through each value (at
    rest).

    Parameters
    ----------
    points : array_like, shape (k, 3), (m, m, rad)
        Waypoint poses, k >= 2; consecutive waypoints must differ in (x, y).
    v_max : float, m/s
        Speed limit of the platform centre, > 0.
    a_max : float, m/s^2
        Limit of the tangential and of the centripetal acceleration, > 0.
    blend_radius : float, m
        Corner radius, >= 0 (reduced where segments are short).
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Attributes
    ----------
    points : ndarray, shape (k, 3), (m, m, rad)
        The waypoints.
    blend_radii : ndarray, shape (k,), m
        Radius actually used at each waypoint (0 at the ends, at stops and where there is no
        turn).
    waypoint_arclength : ndarray, shape (k,), m
        Arc length of the point of the path nearest each waypoint (theta's knots).
    stops : ndarray of int
        Indices of the interior waypoints where the platform comes to rest.
    """

    def __init__(self, points, v_max, a_max, *, blend_radius=0.0, rig: Rig | str | None = None):
        P = _vector("points", points, (None, 3), "waypoint poses of shape (k, 3), k >= 2")
        k = P.shape[0]
        if k < 2:
            raise TrajectoryError(f"points: need at least 2 waypoints, got {k}", "points")
        v = _positive("v_max", v_max, "m/s")
        a = _positive("a_max", a_max, "m/s^2")
        R = _nonnegative("blend_radius", blend_radius, "m")
        xy = P[:, :2]
        seg = np.diff(xy, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        repeated = np.flatnonzero(seg_len <= LENGTH_TOL)
        if repeated.size:
            i = int(repeated[0])
            raise TrajectoryError(
                f"points: waypoints {i} and {i + 1} (from 0) have the same position "
                f"({xy[i, 0]:g}, {xy[i, 1]:g}) m; consecutive waypoints must differ in (x, y) "
                "(use trapezoid() for a rotation in place)",
                "points",
            )
        u = seg / seg_len[:, None]

        # corner geometry: signed turn, radius used, tangent length cut from each segment
        turn = np.zeros(k)
        radius = np.zeros(k)
        cut = np.zeros(k)
        stop = np.zeros(k, dtype=bool)
        for c in range(1, k - 1):
            u0, u1 = u[c - 1], u[c]
            turn[c] = math.atan2(u0[0] * u1[1] - u0[1] * u1[0], float(u0 @ u1))
            half_tan = math.tan(abs(turn[c]) / 2.0)
            if R == 0.0:
                stop[c] = True
            elif half_tan > 0.0:
                rc = min(R, 0.5 * min(seg_len[c - 1], seg_len[c]) / half_tan)
                if rc <= LENGTH_TOL:  # a reversal: nothing to round, stop there
                    stop[c] = True
                else:
                    radius[c], cut[c] = rc, rc * half_tan

        # pieces in order; knots of theta at the middle of each blend
        pieces: list = []
        knots = np.zeros(k)
        s = 0.0
        for i in range(k - 1):
            a_pt = xy[i] + cut[i] * u[i]
            line_len = max(seg_len[i] - cut[i] - cut[i + 1], 0.0)
            if line_len > 0.0:
                pieces.append(_Line(a_pt, u[i].copy(), line_len))
                s += line_len
            c = i + 1
            if c == k - 1:
                knots[c] = s
            elif radius[c] > 0.0:
                b_pt = xy[c] - cut[c] * u[i]
                sense = 1.0 if turn[c] > 0 else -1.0
                normal = sense * np.array([-u[i][1], u[i][0]])
                center = b_pt + radius[c] * normal
                angle0 = math.atan2(b_pt[1] - center[1], b_pt[0] - center[0])
                arc_len = radius[c] * abs(turn[c])
                pieces.append(_Arc(center, float(radius[c]), angle0, sense, arc_len))
                knots[c] = s + arc_len / 2.0
                s += arc_len
            else:
                knots[c] = s

        # theta: parabolic blends (C1) where the platform passes without stopping
        widths = np.zeros(k)
        if R > 0.0:
            dk = np.diff(knots)
            for c in range(1, k - 1):
                if not stop[c]:
                    widths[c] = min(R, 0.5 * dk[c - 1], 0.5 * dk[c])
        path = _Path(pieces, _Theta(knots, P[:, 2], widths))

        # runs between stops, each one trapezoid capped by its blends' centripetal limit
        bounds = [0, *np.flatnonzero(stop).tolist(), k - 1]
        runs = []
        for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True):
            inner = radius[b0 + 1 : b1]
            inner = inner[inner > 0.0]  # corners rounded by an arc (a turn, not a stop)
            speed = min(v, math.sqrt(a * float(inner.min()))) if inner.size else v
            runs.append((knots[b0], _trapezoid_phases(knots[b1] - knots[b0], speed, a)))

        self.points = P
        self.blend_radii = radius
        self.waypoint_arclength = knots
        self.stops = np.flatnonzero(stop)
        for arr in (radius, knots, self.stops):
            arr.flags.writeable = False
        super().__init__(path, _Profile(runs), P[0], P[-1])
        _frame_check(self, rig)


# --------------------------------------------------------------------------------------------
# constructors and the frame check
# --------------------------------------------------------------------------------------------


def trapezoid(start, goal, v_max, a_max, *, omega_max=None, alpha_max=None,
              rig: Rig | str | None = None) -> LineTrajectory:
    """Straight-line move with the paper's trapezoidal velocity profile.

    Parameters
    ----------
    start, goal : array_like, shape (3,), (m, m, rad)
        First and last pose (x, y, theta).
    v_max : float, m/s
        Speed limit of the platform centre along the line, > 0.
    a_max : float, m/s^2
        Acceleration limit along the line, > 0.
    omega_max : float, optional, rad/s
        Angular speed limit; required when start and goal differ only in theta. With a
        translation, when given, the profile is slowed to respect it as well.
    alpha_max : float, optional, rad/s^2
        Angular acceleration limit, likewise.
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Returns
    -------
    LineTrajectory
        Duration ``D / v_max + v_max / a_max`` (or ``2 sqrt(D / a_max)`` when v_max is not
        reached), D the translation distance.

    Raises
    ------
    TrajectoryError
        A bad pose or limit, a missing angular limit, or a path leaving the frame.

    Examples
    --------
    >>> tr = trapezoid([0.10, 0.10, 0.0], [0.30, 0.60, 0.0], 0.05, 0.10)  # the paper's move
    >>> round(tr.duration, 4)
    11.2703
    """
    return LineTrajectory(start, goal, v_max, a_max, omega_max=omega_max, alpha_max=alpha_max,
                          rig=rig)


def scurve(start, goal, v_max, a_max, j_max, *, omega_max=None, alpha_max=None,
           angular_jerk_max=None, rig: Rig | str | None = None) -> LineTrajectory:
    """Straight-line move with a jerk-limited (S-curve) profile.

    Parameters
    ----------
    start, goal : array_like, shape (3,), (m, m, rad)
        First and last pose.
    v_max : float, m/s
        Speed limit along the line, > 0.
    a_max : float, m/s^2
        Acceleration limit along the line, > 0.
    j_max : float, m/s^3
        Jerk limit along the line, > 0.
    omega_max, alpha_max, angular_jerk_max : float, optional, rad/s, rad/s^2, rad/s^3
        Angular limits; all three required for a rotation in place, respected as well when
        given with a translation.
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Returns
    -------
    LineTrajectory

    Raises
    ------
    TrajectoryError
        A bad pose or limit, a missing angular limit, or a path leaving the frame.
    """
    return LineTrajectory(start, goal, v_max, a_max, j_max, omega_max=omega_max,
                          alpha_max=alpha_max, angular_jerk_max=angular_jerk_max, rig=rig)


def waypoints(points, v_max, a_max, *, blend_radius=0.0,
              rig: Rig | str | None = None) -> WaypointTrajectory:
    """Move through waypoints along straight segments, corners rounded by arcs.

    See :class:`WaypointTrajectory` for the geometry, the timing and the orientation scheme.

    Parameters
    ----------
    points : array_like, shape (k, 3), (m, m, rad)
        Waypoint poses, k >= 2.
    v_max : float, m/s
        Speed limit, > 0.
    a_max : float, m/s^2
        Tangential and centripetal acceleration limit, > 0.
    blend_radius : float, m
        Corner radius, >= 0; 0 stops at every waypoint.
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Returns
    -------
    WaypointTrajectory

    Raises
    ------
    TrajectoryError
        Bad points or limits, coincident consecutive positions, or a path leaving the frame.
    """
    return WaypointTrajectory(points, v_max, a_max, blend_radius=blend_radius, rig=rig)


def arc(center, radius, start_angle, end_angle, v_max, a_max, *, theta_start=0.0,
        theta_end=None, rig: Rig | str | None = None) -> ArcTrajectory:
    """Move the platform centre along a circular arc.

    Parameters
    ----------
    center : array_like, shape (2,), m
        Centre of the circle.
    radius : float, m
        Radius, > 0.
    start_angle, end_angle : float, rad
        Polar angles of the ends around ``center``; counter-clockwise if
        ``end_angle > start_angle``.
    v_max : float, m/s
        Speed limit, > 0; capped at ``sqrt(a_max * radius)``.
    a_max : float, m/s^2
        Tangential and centripetal acceleration limit, > 0.
    theta_start : float, rad
        Orientation at the start.
    theta_end : float, optional, rad
        Orientation at the end (default ``theta_start``); linear in arc length.
    rig : Rig or str, optional
        When given, the platform must stay inside the frame.

    Returns
    -------
    ArcTrajectory

    Raises
    ------
    TrajectoryError
        Bad centre, radius, angle or limit, or a path leaving the frame.
    """
    return ArcTrajectory(center, radius, start_angle, end_angle, v_max, a_max,
                         theta_start=theta_start, theta_end=theta_end, rig=rig)


def check_inside_frame(trajectory: Trajectory, rig: Rig | str, *, rate=FRAME_CHECK_RATE,
                       min_samples: int = FRAME_CHECK_MIN_SAMPLES) -> None:
    """Refuse a trajectory on which a platform corner leaves the frame.

    The trajectory is sampled at ``max(rate, min_samples / duration)`` (its end included), and
    the platform's corners must lie in [0, W] x [0, H] up to GEOMETRY_RTOL of the frame size
    (:func:`cablescaffold.kinematics.inside_frame`, the one frame test of the package).

    Parameters
    ----------
    trajectory : Trajectory
        The motion to check.
    rig : Rig or str
        The rig (or a preset name or rig file, see :func:`cablescaffold.rig.load_rig`).
    rate : float, Hz
        Lowest sampling rate.
    min_samples : int
        Fewest samples.

    Raises
    ------
    TrajectoryError
        Naming the first time and pose where a corner is outside, the corner and the frame.
    """
    # here: only the frame check needs kinematics
    from .kinematics import inside_frame, platform_corners

    rig = load_rig(rig)
    r = _positive("rate", rate, "Hz")
    if trajectory.duration > 0.0:
        smp = trajectory.sample(max(r, min_samples / trajectory.duration))
    else:
        smp = trajectory.evaluate(np.zeros(1))
    W, H = rig.frame_width, rig.frame_height
    tol = GEOMETRY_RTOL * max(W, H)
    inside = inside_frame(rig, smp.pose, tol)
    if not np.all(inside):
        i = int(np.flatnonzero(~inside)[0])
        x, y = np.asarray(platform_corners(rig, smp.pose[i])).T  # the corners there, m
        c = int(np.argmax(np.maximum.reduce([-x, x - W, -y, y - H])))  # the farthest out
        raise TrajectoryError(
            f"trajectory leaves the frame at t = {smp.t[i]:.3f} s, pose {_fmt_pose(smp.pose[i])}"
            f": a platform corner at ({x[c]:.4g}, {y[c]:.4g}) m is outside the "
            f"{W:g} x {H:g} m frame",
            "rig",
        )
