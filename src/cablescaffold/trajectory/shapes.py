"""The concrete trajectories (line, arc, blended waypoints) and their constructors
(:func:`trapezoid`, :func:`scurve`, :func:`waypoints`, :func:`arc`)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import TrajectoryError
from ..model.rig import Rig
from ._args import _nonnegative, _number, _optional_positive, _pose, _positive, _vector
from .base import LENGTH_TOL, PathTrajectory, _frame_check
from .paths import _Arc, _Line, _Path, _Theta
from .profiles import _Profile, _scurve_phases, _trapezoid_phases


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


