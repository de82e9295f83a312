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

from .base import LENGTH_TOL, MAX_SAMPLES, PathTrajectory, Trajectory, TrajectorySample
from .frame import FRAME_CHECK_MIN_SAMPLES, FRAME_CHECK_RATE, check_inside_frame
from .profiles import scurve_duration, scurve_profile, trapezoid_duration, trapezoid_profile
from .shapes import (
    ArcTrajectory,
    LineTrajectory,
    WaypointTrajectory,
    arc,
    scurve,
    trapezoid,
    waypoints,
)
