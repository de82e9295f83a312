"""Tests of cablescaffold.trajectory: exact profiles, limits, derivatives, geometry, errors.

Tolerances used below, and why:

* RTOL_EXACT = 1e-12: closed-form values (durations, peaks) computed by a handful of
  floating-point operations on numbers of order 1; rounding is ~1e-16 per operation.
* RTOL_LIMIT = 1e-9: limits (|v| <= v_max ...) hold by construction; the slack only absorbs the
  rounding of the phase integration, and any real violation would be many orders larger.
* Finite differences with step h: for a C1 function f with |f''| <= A, the central difference
  (f(t+h) - f(t-h)) / (2h) differs from f'(t) by at most (h/4) * osc(f'' over the window)
  <= A h / 2; where f'' has jerk bounded by J and no jump, by J h^2 / 6. Rounding adds about
  eps * |f| / h. Each test derives its bound from these.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from cablescaffold.errors import TrajectoryError
from cablescaffold.model.kinematics import platform_corners
from cablescaffold.model.rig import load_rig
from cablescaffold.trajectory import (
    ArcTrajectory,
    LineTrajectory,
    Trajectory,
    TrajectorySample,
    WaypointTrajectory,
    arc,
    check_inside_frame,
    scurve,
    scurve_duration,
    scurve_profile,
    trapezoid,
    trapezoid_duration,
    trapezoid_profile,
    waypoints,
)

RTOL_EXACT = 1e-12
RTOL_LIMIT = 1e-9
EPS = np.finfo(float).eps

# The paper's simulated move (section "Simulation Results").
PAPER_START = np.array([0.10, 0.10, 0.0])
PAPER_GOAL = np.array([0.30, 0.60, 0.0])
PAPER_V, PAPER_A = 0.05, 0.10
PAPER_D = math.hypot(0.2, 0.5)

HYPO = settings(max_examples=40, deadline=None)


@pytest.fixture(scope="module")
def rig():
    return load_rig("paper")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def fd_velocity_error(f, fd, t, h):
    """|central difference of f - fd| at times t, for f returning (..., k) arrays."""
    return np.abs((f(t + h) - f(t - h)) / (2 * h) - fd(t))


def check_derivatives(traj: Trajectory, acc_bound, jerk_bound, n=4000, h=1e-4):
    """Velocity and acceleration of ``traj`` against central differences.

    acc_bound, jerk_bound : (3,) bounds of |pose''| and of |pose'''| where it exists.
    Velocity: the pose is C1 with |pose''| <= A, so the error is <= A h / 2 (+ rounding).
    Acceleration: windows in which the acceleration changes by more than the threshold
    ``thr`` are taken to hold a jump (phase switch, curvature change) and skipped; elsewhere a
    jump of at most ``thr + 2 J h`` plus the smooth part bounds the error by
    ``thr / 2 + 1.5 J h`` (+ rounding). At most 1 % of the points may be skipped.
    """
    A, J = np.asarray(acc_bound, float), np.asarray(jerk_bound, float)
    t = np.linspace(h, traj.duration - h, n)
    mid, plus, minus = traj.evaluate(t), traj.evaluate(t + h), traj.evaluate(t - h)
    # rounding: values carry eps * (|f| + |f'| t) (the time itself is rounded to eps * t)
    T = traj.duration
    pose_scale = np.abs(mid.pose).max(axis=0) + np.abs(mid.velocity).max(axis=0) * T + 1.0
    vel_scale = np.abs(mid.velocity).max(axis=0) + A * T + 1e-3
    v_fd = (plus.pose - minus.pose) / (2 * h)
    v_tol = A * h / 2 + 8 * EPS * pose_scale / h
    assert np.all(np.abs(v_fd - mid.velocity) <= v_tol), np.abs(v_fd - mid.velocity).max(axis=0)

    thr = 10 * J * h + 1e-9 * (A + 1e-3)
    jump = np.any(np.abs(plus.acceleration - minus.acceleration) > thr, axis=1)
    assert jump.mean() <= 0.01, f"{jump.sum()} of {n} windows look discontinuous"
    a_fd = (plus.velocity - minus.velocity) / (2 * h)
    a_tol = thr / 2 + 1.5 * J * h + 8 * EPS * vel_scale / h
    err = np.abs(a_fd - mid.acceleration)[~jump]
    assert np.all(err <= a_tol), err.max(axis=0)
    return jump


def trapezoid_switch_times(distance, v, a):
    """Phase switch times of a trapezoid, computed independently of the module."""
    t_acc = v / a if distance >= v * v / a else math.sqrt(distance / a)
    total = distance / v + v / a if distance >= v * v / a else 2 * t_acc
    return np.array([0.0, t_acc, total - t_acc, total])


# --------------------------------------------------------------------------------------------
# 1-D profiles: exact values
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("distance", "v", "a", "expected"),
    [
        pytest.param(1.0, 0.5, 0.5, 1.0 / 0.5 + 0.5 / 0.5, id="cruise"),
        pytest.param(PAPER_D, PAPER_V, PAPER_A, PAPER_D / PAPER_V + PAPER_V / PAPER_A,
                     id="paper"),
        pytest.param(0.1, 0.5, 0.5, 2 * math.sqrt(0.1 / 0.5), id="triangular"),
        pytest.param(0.5, 0.5, 0.5, 2.0, id="threshold-v2-over-a"),
        pytest.param(0.0, 0.5, 0.5, 0.0, id="zero-distance"),
    ],
)
def test_trapezoid_duration_exact(distance, v, a, expected):
    assert_allclose(trapezoid_duration(distance, v, a), expected, rtol=RTOL_EXACT, atol=0)


def test_trapezoid_profile_exact_values():
    # D = 1, v = 0.5, a = 0.5: accelerate for 1 s over 0.25 m, cruise 1 s over 0.5 m, brake 1 s
    t = np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 10.0])
    s, sd, sdd = trapezoid_profile(t, 1.0, 0.5, 0.5)
    assert_allclose(s, [0, 0, 0.0625, 0.25, 0.5, 0.75, 0.9375, 1.0, 1.0], rtol=RTOL_EXACT,
                    atol=1e-15)
    assert_allclose(sd, [0, 0, 0.25, 0.5, 0.5, 0.5, 0.25, 0, 0], rtol=RTOL_EXACT, atol=1e-15)
    # right-continuous: a_max from t = 0, -a_max from the start of deceleration
    assert_allclose(sdd, [0, 0.5, 0.5, 0, 0, -0.5, -0.5, 0, 0], rtol=RTOL_EXACT, atol=1e-15)


def test_trapezoid_triangular_peak():
    d, v, a = 0.1, 0.5, 0.5
    T = trapezoid_duration(d, v, a)
    s, sd, _ = trapezoid_profile(np.array([T / 2]), d, v, a)
    assert_allclose(sd, math.sqrt(d * a), rtol=RTOL_EXACT)  # peak below v_max
    assert_allclose(s, d / 2, rtol=RTOL_EXACT)


# S-curve cases; expected durations in closed form.
def _v_peak_case2(d, a, j):
    return 0.5 * a * (math.sqrt((a / j) ** 2 + 4 * d / a) - a / j)


SCURVE_CASES = [
    # full seven phases: D/v + v/a + a/j
    pytest.param(1.0, 0.5, 0.5, 5.0, 1.0 / 0.5 + 0.5 / 0.5 + 0.5 / 5.0, 0.5, 0.5, id="full"),
    # v j < a^2: a_max never reached, peak a = sqrt(v j); D/v + 2 sqrt(v/j)
    pytest.param(1.0, 0.1, 1.0, 1.0, 1.0 / 0.1 + 2 * math.sqrt(0.1), 0.1, math.sqrt(0.1),
                 id="a-not-reached"),
    # short: v_max not reached, a_max reached (D >= 2 a^3 / j^2 = 0.02)
    pytest.param(0.1, 0.5, 0.5, 5.0,
                 0.1 / _v_peak_case2(0.1, 0.5, 5.0) + _v_peak_case2(0.1, 0.5, 5.0) / 0.5 + 0.1,
                 _v_peak_case2(0.1, 0.5, 5.0), 0.5, id="v-not-reached"),
    # very short: neither reached, 4 (D / (2 j))^(1/3)
    pytest.param(0.01, 0.5, 0.5, 5.0, 4 * (0.01 / 10.0) ** (1 / 3),
                 5.0 * (0.01 / 10.0) ** (2 / 3), 5.0 * (0.01 / 10.0) ** (1 / 3),
                 id="neither-reached"),
    pytest.param(0.0, 0.5, 0.5, 5.0, 0.0, 0.0, 0.0, id="zero-distance"),
]


@pytest.mark.parametrize(("d", "v", "a", "j", "T", "v_peak", "a_peak"), SCURVE_CASES)
def test_scurve_exact(d, v, a, j, T, v_peak, a_peak):
    assert_allclose(scurve_duration(d, v, a, j), T, rtol=RTOL_EXACT, atol=0)
    if d == 0:
        return
    # by symmetry the peak speed is at T/2, half way
    s, sd, _ = scurve_profile(T / 2, d, v, a, j)
    assert_allclose(s, d / 2, rtol=RTOL_EXACT)
    assert_allclose(sd, v_peak, rtol=RTOL_EXACT)
    _, _, sdd = scurve_profile(np.linspace(0, T, 20001), d, v, a, j)
    # the grid (step T / 20000) samples the flat or triangular peak of the acceleration within
    # j * step of its top
    assert_allclose(sdd.max(), a_peak, rtol=0, atol=j * T / 20000 + 1e-12)
    assert sdd.max() <= a_peak * (1 + RTOL_LIMIT)


def test_scurve_case_boundaries_continuous():
    """Durations are continuous where the case changes (2 a^3 / j^2 and v T_acc(v))."""
    v, a, j = 0.5, 0.5, 5.0
    for d in (2 * a**3 / j**2, v * (a / j + v / a)):
        lo, hi = scurve_duration(d * (1 - 1e-9), v, a, j), scurve_duration(d * (1 + 1e-9), v, a, j)
        # a relative change of 1e-9 in d moves T by at most ~1e-9 T
        assert_allclose(lo, hi, rtol=1e-8)


def test_profiles_keep_the_shape_of_t():
    t = np.linspace(-1, 5, 12).reshape(3, 4)
    for out in (trapezoid_profile(t, 1, 0.5, 0.5), scurve_profile(t, 1, 0.5, 0.5, 5)):
        assert all(x.shape == (3, 4) for x in out)
    s, sd, sdd = trapezoid_profile(0.5, 1, 0.5, 0.5)
    assert np.ndim(s) == 0
    # +-inf clamps like any time outside
    s, sd, sdd = trapezoid_profile([-np.inf, np.inf], 1, 0.5, 0.5)
    assert s.tolist() == [0.0, 1.0] and sd.tolist() == [0.0, 0.0] and sdd.tolist() == [0.0, 0.0]


# --------------------------------------------------------------------------------------------
# 1-D profiles: properties
# --------------------------------------------------------------------------------------------

distances = st.one_of(st.just(0.0), st.floats(1e-4, 2.0))
speeds = st.floats(0.01, 1.0)
accels = st.floats(0.01, 2.0)
jerks = st.floats(0.1, 50.0)


def _profile_properties(prof, T, d, v, a, j=None):
    t = np.linspace(-0.1 * T - 1e-3, 1.1 * T + 1e-3, 3001)
    s, sd, sdd = prof(t)
    # boundary conditions: at rest at 0 before, at rest at d after
    assert np.all(s[t < 0] == 0) and np.all(s[t >= T] == d)
    assert np.all(sd[(t < 0) | (t >= T)] == 0) and np.all(sdd[(t < 0) | (t >= T)] == 0)
    # limits
    assert np.all(np.abs(sd) <= v * (1 + RTOL_LIMIT))
    assert np.all(np.abs(sdd) <= a * (1 + RTOL_LIMIT))
    # monotonic progress (rounding of order eps * d allowed)
    assert np.all(np.diff(s) >= -4 * EPS * max(d, 1e-300))
    assert np.all(sd >= -4 * EPS * v)
    # symmetry: s(T - t) = d - s(t); the phase integration rounds at ~1e-16 relative
    inside = t[(t >= 0) & (t <= T)]
    s1, _, _ = prof(inside)
    s2, _, _ = prof(T - inside)
    assert_allclose(s1 + s2, d, rtol=0, atol=1e-12 * max(d, 1.0))
    if T == 0:
        return
    # derivatives against central differences
    h = 1e-5 * T
    tt = np.linspace(h, T - h, 1500)
    # rounding: values carry eps * (|f| + |f'| t), since the time itself is rounded to eps * t
    rnd = 8 * EPS * (max(d, 1.0) + v * T) / h
    rnd_v = 8 * EPS * (v + a * T) / h
    assert np.all(
        fd_velocity_error(lambda x: prof(x)[0], lambda x: prof(x)[1], tt, h) <= a * h / 2 + rnd
    )
    if j is None:
        # velocity is piecewise linear: central differences are exact away from the switches
        sw = trapezoid_switch_times(d, v, a)
        far = np.min(np.abs(tt[:, None] - sw[None, :]), axis=1) > h
        err = fd_velocity_error(lambda x: prof(x)[1], lambda x: prof(x)[2], tt[far], h)
        assert np.all(err <= rnd_v)
    else:
        # acceleration is C0 with |jerk| <= j: central differences within j h / 2
        err = fd_velocity_error(lambda x: prof(x)[1], lambda x: prof(x)[2], tt, h)
        assert np.all(err <= j * h / 2 + rnd_v)
        # jerk limit: acceleration moves by at most j per second
        _, _, a_grid = prof(tt)
        assert np.all(np.abs(np.diff(a_grid)) <= j * (tt[1] - tt[0]) * (1 + 1e-6) + 1e-12 * a)


@HYPO
@given(d=distances, v=speeds, a=accels)
def test_trapezoid_properties(d, v, a):
    T = trapezoid_duration(d, v, a)
    assert_allclose(T, trapezoid_switch_times(d, v, a)[-1] if d > 0 else 0.0, rtol=RTOL_EXACT)
    _profile_properties(lambda t: trapezoid_profile(t, d, v, a), T, d, v, a)


@HYPO
@given(d=distances, v=speeds, a=accels, j=jerks)
def test_scurve_properties(d, v, a, j):
    T = scurve_duration(d, v, a, j)
    _profile_properties(lambda t: scurve_profile(t, d, v, a, j), T, d, v, a, j)
    # never faster than the trapezoid with the same v, a (the jerk limit only adds time)
    assert T >= trapezoid_duration(d, v, a) * (1 - RTOL_EXACT)


# --------------------------------------------------------------------------------------------
# straight lines
# --------------------------------------------------------------------------------------------


def test_paper_case_duration_and_boundaries():
    tr = trapezoid(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A)
    assert isinstance(tr, LineTrajectory) and tr.profile_kind == "trapezoid"
    assert_allclose(tr.duration, PAPER_D / PAPER_V + PAPER_V / PAPER_A, rtol=RTOL_EXACT)
    assert_allclose(tr.length, PAPER_D, rtol=RTOL_EXACT)
    ends = tr.evaluate([-1.0, 0.0, tr.duration, tr.duration + 1.0])
    assert np.array_equal(ends.pose[0], PAPER_START) and np.array_equal(ends.pose[1], PAPER_START)
    assert np.array_equal(ends.pose[2], PAPER_GOAL) and np.array_equal(ends.pose[3], PAPER_GOAL)
    assert np.all(ends.velocity == 0)
    assert np.all(ends.acceleration[[0, 2, 3]] == 0)
    u = (PAPER_GOAL - PAPER_START)[:2] / PAPER_D
    assert_allclose(ends.acceleration[1, :2], PAPER_A * u, rtol=RTOL_EXACT)  # right-continuous


@pytest.mark.parametrize(
    ("make", "v", "a", "j"),
    [
        pytest.param(lambda: trapezoid(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A),
                     PAPER_V, PAPER_A, None, id="trapezoid-paper"),
        pytest.param(lambda: trapezoid([0.5, 0.1, 0], [0.1, 0.6, 0], 0.05, 0.008),
                     0.05, 0.008, None, id="trapezoid-test1"),
        pytest.param(lambda: trapezoid([0.3, 0.3, 0], [0.31, 0.3, 0.2], 0.05, 0.1),
                     0.05, 0.1, None, id="trapezoid-triangular-with-theta"),
        pytest.param(lambda: scurve(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A, 0.5),
                     PAPER_V, PAPER_A, 0.5, id="scurve-paper"),
    ],
)
def test_line_limits_derivatives_progress(make, v, a, j):
    tr = make()
    smp = tr.sample(500)
    assert np.all(smp.speed <= v * (1 + RTOL_LIMIT))
    assert np.all(np.hypot(*smp.acceleration[:, :2].T) <= a * (1 + RTOL_LIMIT))
    d_xy = tr.goal[:2] - tr.start[:2]
    D = np.hypot(*d_xy)
    # on the segment, in order, theta proportional to the distance covered
    along = (smp.pose[:, :2] - tr.start[:2]) @ (d_xy / D)
    assert np.all(np.diff(along) >= -4 * EPS)
    across = (smp.pose[:, :2] - tr.start[:2]) @ np.array([-d_xy[1], d_xy[0]]) / D
    assert_allclose(across, 0, atol=4 * EPS)
    dth = tr.goal[2] - tr.start[2]
    assert_allclose(smp.pose[:, 2], tr.start[2] + along / D * dth, rtol=0, atol=1e-14)
    # derivatives: |pose''| <= a |dq/ds|, jerk 0 (trapezoid) or j |dq/ds| (S-curve)
    slope = np.abs(np.array([d_xy[0] / D, d_xy[1] / D, dth / D]))
    jump = check_derivatives(tr, a * slope, (j or 0.0) * slope)
    if j is not None:
        assert not jump.any()  # an S-curve's acceleration is continuous
        da = np.diff(smp.acceleration[:, :2], axis=0)
        assert np.all(np.hypot(*da.T) <= j * np.diff(smp.t) * (1 + 1e-6))


def test_start_equals_goal():
    p = [0.3, 0.3, 0.1]
    for tr in (trapezoid(p, p, 0.05, 0.1), scurve(p, p, 0.05, 0.1, 1.0)):
        assert tr.duration == 0.0
        smp = tr.sample(100)
        assert smp.t.tolist() == [0.0]
        assert smp.pose.tolist() == [p] and np.all(smp.velocity == 0)
        assert np.all(tr.evaluate([-1.0, 0.0, 2.0]).pose == p)


def test_pure_rotation():
    start, goal = [0.3, 0.3, 0.0], [0.3, 0.3, 1.0]
    w, al = 0.5, 1.0
    tr = trapezoid(start, goal, 0.05, 0.1, omega_max=w, alpha_max=al)
    # the profile runs on theta: 1 rad at 0.5 rad/s, 1 rad/s^2 -> 1/0.5 + 0.5/1 s
    assert_allclose(tr.duration, 1.0 / w + w / al, rtol=RTOL_EXACT)
    smp = tr.sample(1000)
    assert np.all(smp.pose[:, :2] == [0.3, 0.3])
    assert np.all(np.abs(smp.velocity[:, 2]) <= w * (1 + RTOL_LIMIT))
    assert np.all(np.abs(smp.acceleration[:, 2]) <= al * (1 + RTOL_LIMIT))
    assert_allclose(np.abs(smp.velocity[:, 2]).max(), w, rtol=RTOL_EXACT)
    check_derivatives(tr, [0, 0, al], [0, 0, 0])
    # clockwise works the same way
    back = trapezoid(goal, start, 0.05, 0.1, omega_max=w, alpha_max=al)
    assert_allclose(back.evaluate(back.duration / 2).pose[2], 0.5, rtol=RTOL_EXACT)
    # S-curve rotation: all three angular limits
    sc = scurve(start, goal, 0.05, 0.1, 1.0, omega_max=w, alpha_max=al, angular_jerk_max=10.0)
    assert_allclose(sc.duration, scurve_duration(1.0, w, al, 10.0), rtol=RTOL_EXACT)


def test_angular_limits_slow_a_line_down():
    # 0.1 m with 1 rad: at 0.05 m/s theta would turn at 0.5 rad/s; omega_max = 0.1 rad/s wins
    start, goal = [0.2, 0.3, 0.0], [0.3, 0.3, 1.0]
    tr = trapezoid(start, goal, 0.05, 0.1, omega_max=0.1, alpha_max=10.0)
    smp = tr.sample(1000)
    assert_allclose(np.abs(smp.velocity[:, 2]).max(), 0.1, rtol=RTOL_EXACT)
    assert_allclose(tr.duration, trapezoid_duration(0.1, 0.1 * 0.1, 0.1), rtol=RTOL_EXACT)
    free = trapezoid(start, goal, 0.05, 0.1)  # the paper's profile: no angular limit
    assert_allclose(free.duration, trapezoid_duration(0.1, 0.05, 0.1), rtol=RTOL_EXACT)


def test_scurve_line_duration():
    tr = scurve(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A, 0.5)
    assert tr.profile_kind == "scurve"
    assert_allclose(tr.duration, PAPER_D / PAPER_V + PAPER_V / PAPER_A + PAPER_A / 0.5,
                    rtol=RTOL_EXACT)


# --------------------------------------------------------------------------------------------
# evaluate and sample
# --------------------------------------------------------------------------------------------


def test_evaluate_shapes_and_read_only():
    tr = trapezoid(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A)
    one = tr.evaluate(1.0)
    assert isinstance(one, TrajectorySample)
    assert one.t.shape == () and one.pose.shape == (3,) and one.velocity.shape == (3,)
    grid = tr.evaluate(np.zeros((2, 5)))
    assert grid.pose.shape == (2, 5, 3) and grid.acceleration.shape == (2, 5, 3)
    with pytest.raises(ValueError, match="read-only"):
        grid.pose[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    ("distance", "rate", "n"),
    [
        pytest.param(1.0, 10.0, 31, id="end-on-grid"),  # duration exactly 3.0 s
        pytest.param(1.0, 6.5, 21, id="end-off-grid"),  # 0, 1/6.5, ..., 19/6.5, then 3.0
    ],
)
def test_sample_grid(distance, rate, n):
    tr = trapezoid([0.1, 0.3, 0], [0.1 + distance, 0.3, 0], 0.5, 0.5)
    smp = tr.sample(rate)
    assert smp.t.shape == (n,) and smp.pose.shape == (n, 3)
    assert smp.t[0] == 0.0 and smp.t[-1] == tr.duration
    steps = np.diff(smp.t)
    assert_allclose(steps[:-1], 1 / rate, rtol=1e-12)  # arange(n) / rate: exact to rounding
    assert 0 < steps[-1] <= 1 / rate * (1 + 1e-12)


# --------------------------------------------------------------------------------------------
# waypoints
# --------------------------------------------------------------------------------------------

SQUARE = np.array([[0.1, 0.1, 0.0], [0.4, 0.1, 0.0], [0.4, 0.5, 0.0], [0.1, 0.5, 0.0]])


def test_waypoints_without_blend_stop_at_each_waypoint():
    pts = SQUARE.copy()
    pts[:, 2] = [0.0, 0.3, -0.2, 0.1]
    wp = waypoints(pts, 0.05, 0.1)
    assert isinstance(wp, WaypointTrajectory)
    assert wp.stops.tolist() == [1, 2]
    seg = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    durations = [trapezoid_duration(s, 0.05, 0.1) for s in seg]
    assert_allclose(wp.duration, sum(durations), rtol=RTOL_EXACT)
    arrive = np.cumsum([0.0, *durations])
    at = wp.evaluate(arrive)
    assert_allclose(at.pose, pts, rtol=0, atol=1e-14)  # exactly through each pose
    assert_allclose(at.velocity, 0, atol=1e-15)
    # each segment equals the corresponding single trapezoid
    for i in range(3):
        single = trapezoid(pts[i], pts[i + 1], 0.05, 0.1)
        tt = np.linspace(0, durations[i], 50)
        assert_allclose(wp.evaluate(arrive[i] + tt).pose, single.evaluate(tt).pose,
                        rtol=0, atol=1e-13)
    check_derivatives(wp, [0.1, 0.1, 0.1 * 0.5 / 0.3], [0, 0, 0])


def test_two_waypoints_equal_trapezoid():
    wp = waypoints([PAPER_START, PAPER_GOAL], PAPER_V, PAPER_A, blend_radius=0.05)
    tr = trapezoid(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A)
    t = np.linspace(-1, tr.duration + 1, 301)
    assert_allclose(wp.duration, tr.duration, rtol=RTOL_EXACT)
    assert_allclose(wp.evaluate(t).pose, tr.evaluate(t).pose, rtol=0, atol=1e-14)
    assert_allclose(wp.evaluate(t).velocity, tr.evaluate(t).velocity, rtol=0, atol=1e-15)


def test_waypoints_blended_geometry():
    R = 0.05
    wp = waypoints(SQUARE, 0.05, 0.1, blend_radius=R)
    assert wp.stops.size == 0
    assert_allclose(wp.blend_radii, [0, R, R, 0], rtol=RTOL_EXACT)
    # each 90 degree corner: the path passes R (sqrt 2 - 1) from the corner, at the knot
    nearest = wp.pose_at(wp.waypoint_arclength)
    dist = np.hypot(*(nearest[:, :2] - SQUARE[:, :2]).T)
    assert_allclose(dist, [0, R * (math.sqrt(2) - 1), R * (math.sqrt(2) - 1), 0], atol=1e-14)
    # length: the straight parts shortened by R at each corner, plus quarter circles
    seg = 0.3 + 0.4 + 0.3
    assert_allclose(wp.length, seg - 4 * R + 2 * (math.pi / 2) * R, rtol=RTOL_EXACT)
    # a dense pass never comes closer than that to the corners, and stays on the polygon's
    # inside (the corner cut): every point within [0.1, 0.4] x [0.1, 0.5]
    path = wp.pose_at(np.linspace(0, wp.length, 20001))
    assert np.all((path[:, 0] >= 0.1 - 1e-15) & (path[:, 0] <= 0.4 + 1e-15))
    assert np.all((path[:, 1] >= 0.1 - 1e-15) & (path[:, 1] <= 0.5 + 1e-15))
    d1 = np.hypot(*(path[:, :2] - SQUARE[1, :2]).T).min()
    assert_allclose(d1, R * (math.sqrt(2) - 1), rtol=1e-6)  # grid step 5e-5 m on a flat min


def test_waypoints_blend_reduced_on_short_segments():
    pts = [[0.1, 0.1, 0], [0.4, 0.1, 0], [0.4, 0.14, 0], [0.1, 0.14, 0]]
    wp = waypoints(pts, 0.05, 0.1, blend_radius=0.05)
    # 90 degree corners on a 0.04 m segment: at most half of it, 0.02 m, tan(45 deg) = 1
    assert_allclose(wp.blend_radii, [0, 0.02, 0.02, 0], rtol=RTOL_EXACT)
    # the middle segment is then all arcs: two quarter circles of 0.02 m back to back
    assert_allclose(wp.length, (0.3 - 0.02) * 2 + math.pi * 0.02, rtol=RTOL_EXACT)


def test_waypoints_speed_cap_and_accelerations():
    R, v, a = 0.01, 0.05, 0.1  # sqrt(a R) = 0.0316 m/s < v
    wp = waypoints(SQUARE, v, a, blend_radius=R)
    cap = math.sqrt(a * R)
    smp = wp.sample(2000)
    assert_allclose(smp.speed.max(), cap, rtol=RTOL_EXACT)
    # tangential and centripetal components, each within a_max
    vel, acc = smp.velocity[:, :2], smp.acceleration[:, :2]
    moving = smp.speed > 1e-9
    tangent = vel[moving] / smp.speed[moving, None]
    a_t = np.sum(acc[moving] * tangent, axis=1)
    a_n = tangent[:, 0] * acc[moving, 1] - tangent[:, 1] * acc[moving, 0]
    assert np.all(np.abs(a_t) <= a * (1 + RTOL_LIMIT))
    assert np.all(np.abs(a_n) <= a * (1 + RTOL_LIMIT))
    assert_allclose(np.abs(a_n).max(), a, rtol=RTOL_EXACT)  # on the arcs at the capped speed
    # tangency: velocity continuous, changing by at most |a| dt (|a| <= sqrt 2 a_max)
    dv = np.hypot(*np.diff(vel, axis=0).T)
    assert np.all(dv <= math.sqrt(2) * a * np.diff(smp.t) * (1 + 1e-6))
    # derivatives: |q''| <= sqrt 2 a; jerk on the arcs <= v^3/R^2 + 3 v a / R (see helper)
    J = cap**3 / R**2 + 3 * cap * a / R
    check_derivatives(wp, [math.sqrt(2) * a] * 2 + [0.0], [J, J, 0.0])


def test_waypoints_theta_is_continuous_and_hits_values_without_blend():
    pts = SQUARE.copy()
    pts[:, 2] = [0.0, 0.4, 0.1, 0.3]
    wp = waypoints(pts, 0.05, 0.1, blend_radius=0.05)
    smp = wp.sample(1000)
    # C1: theta' changes by at most |theta''| dt between samples
    dth_dot = np.abs(np.diff(smp.velocity[:, 2]))
    bound = np.abs(smp.acceleration[:, 2]).max()
    assert np.all(dth_dot <= bound * np.diff(smp.t) * (1 + 1e-6))
    # theta stays within the range of the waypoint values (a parabola does not overshoot
    # between two slopes), and ends exactly at the last one
    assert smp.pose[:, 2].min() >= -1e-15 and smp.pose[:, 2].max() <= 0.4 + 1e-15
    assert smp.pose[-1, 2] == 0.3
    # against differences. x, y: |q''| <= sqrt 2 a, jerk on arcs <= v^3/R^2 + 3 v a / R.
    # theta: |theta_dot_dot| bounded by its sampled maximum with a margin of 2 (the samples
    # may miss the true supremum slightly); its jerk 3 |theta''| v a with |theta''| about
    # bound / v^2, again with a margin of 2.
    v, a, R = 0.05, 0.1, 0.05
    J = v**3 / R**2 + 3 * v * a / R
    check_derivatives(wp, [math.sqrt(2) * a] * 2 + [2 * bound],
                      [J, J, 2 * 3 * (bound / v**2) * v * a])


@pytest.mark.parametrize(
    ("points", "inside"),
    [
        # a right turn (clockwise): the rounded corner lies below the apex
        pytest.param([[0.1, 0.1, 0], [0.3, 0.3, 0], [0.5, 0.1, 0]], (0.3, 0.3 - 1e-3),
                     id="right-turn"),
        # a left turn (counter-clockwise): the rounded corner lies above the dip
        pytest.param([[0.1, 0.3, 0], [0.3, 0.1, 0], [0.5, 0.3, 0]], (0.3, 0.1 + 1e-3),
                     id="left-turn"),
    ],
)
def test_waypoints_turn_sides(points, inside):
    R = 0.05
    wp = waypoints(points, 0.05, 0.1, blend_radius=R)
    knot = wp.pose_at(wp.waypoint_arclength[1])
    # 90 degree turn: the middle of the arc is R (sqrt 2 - 1) from the corner, straight towards
    # the inside point
    corner = np.array(points[1][:2])
    assert_allclose(np.hypot(*(knot[:2] - corner)), R * (math.sqrt(2) - 1), rtol=RTOL_EXACT)
    toward = (np.array(inside) - corner) / np.hypot(*(np.array(inside) - corner))
    assert_allclose((knot[:2] - corner) @ toward, R * (math.sqrt(2) - 1), rtol=RTOL_EXACT)
    smp = wp.sample(1000)
    dv = np.hypot(*np.diff(smp.velocity[:, :2], axis=0).T)
    assert np.all(dv <= math.sqrt(2) * 0.1 * np.diff(smp.t) * (1 + 1e-6))


@st.composite
def polygons(draw):
    """3 to 5 waypoints, each 0.02 to 0.3 m from the previous one in any direction."""
    k = draw(st.integers(3, 5))
    steps = draw(st.lists(st.tuples(st.floats(0.02, 0.3), st.floats(-math.pi, math.pi)),
                          min_size=k - 1, max_size=k - 1))
    xy = np.cumsum([[0.3, 0.3]] + [[r * math.cos(q), r * math.sin(q)] for r, q in steps], axis=0)
    th = draw(st.lists(st.floats(-0.5, 0.5), min_size=k, max_size=k))
    return np.column_stack([xy, th])


@HYPO
@given(pts=polygons(), R=st.one_of(st.just(0.0), st.floats(0.005, 0.08)),
       v=st.floats(0.02, 0.1), a=st.floats(0.05, 0.5))
# collinear waypoints, theta blends touching; the 200 Hz grid hits a knot exactly (a slope
# convention bug at x = 0 once gave a spike in theta_dot there)
@example(pts=np.array([[0.3, 0.3, 0], [0.55, 0.3, 0], [0.8, 0.3, 0], [1.05, 0.3, 0.5]]),
         R=0.0625, v=0.02, a=0.5)
@example(pts=np.array([[0.3, 0.3, 0], [0.55, 0.3, 0], [0.675, 0.3, 0.5], [0.925, 0.3, 0]]),
         R=0.0625, v=0.0625, a=0.5)
def test_waypoints_properties(pts, R, v, a):
    wp = waypoints(pts, v, a, blend_radius=R)
    ends = wp.evaluate([0.0, wp.duration])
    assert np.array_equal(ends.pose, pts[[0, -1]]) and np.all(ends.velocity == 0)
    dt = 1 / 200
    smp = wp.sample(1 / dt)
    steps = np.diff(smp.t)[:, None]
    # limits: speed, tangential and centripetal acceleration
    assert np.all(smp.speed <= v * (1 + RTOL_LIMIT))
    acc = smp.acceleration[:, :2]
    assert np.all(np.hypot(*acc.T) <= math.sqrt(2) * a * (1 + RTOL_LIMIT))
    # continuity of pose and velocity (no jumps: the arcs are tangent to the segments)
    assert np.all(np.hypot(*np.diff(smp.pose[:, :2], axis=0).T) <= v * steps[:, 0] * (1 + 1e-9))
    dv = np.hypot(*np.diff(smp.velocity[:, :2], axis=0).T)
    assert np.all(dv <= math.sqrt(2) * a * steps[:, 0] * (1 + 1e-6) + 1e-15)
    # theta continuous with a continuous rate (C1). The sampled maxima may miss the suprema
    # between samples: |theta_dot| by at most max|theta_ddot| dt / 2, and |theta_ddot| (a
    # piecewise-smooth function) is given a margin of 2.
    al = np.abs(smp.acceleration[:, 2]).max()
    w_sup = np.abs(smp.velocity[:, 2]).max() + 2 * al * dt
    assert np.all(np.abs(np.diff(smp.pose[:, 2])) <= w_sup * steps[:, 0] * (1 + 1e-9) + 1e-15)
    assert np.all(np.abs(np.diff(smp.velocity[:, 2])) <= 2 * al * steps[:, 0] + 1e-12)
    # corner geometry, recomputed here: radius used and distance of the path from the corner
    seg = np.diff(pts[:, :2], axis=0)
    L = np.hypot(*seg.T)
    u = seg / L[:, None]
    for c in range(1, len(pts) - 1):
        phi = abs(math.atan2(u[c - 1, 0] * u[c, 1] - u[c - 1, 1] * u[c, 0], u[c - 1] @ u[c]))
        if R == 0:
            assert c in wp.stops
            assert_allclose(wp.pose_at(wp.waypoint_arclength[c]), pts[c], atol=1e-14)
            continue
        if c in wp.stops or phi < 1e-9:
            continue
        rc = min(R, 0.5 * min(L[c - 1], L[c]) / math.tan(phi / 2))
        assert_allclose(wp.blend_radii[c], rc, rtol=1e-9)
        gap = np.hypot(*(wp.pose_at(wp.waypoint_arclength[c])[:2] - pts[c, :2]))
        assert_allclose(gap, rc * (1 / math.cos(phi / 2) - 1), rtol=1e-9, atol=1e-13)
    # the centripetal cap: speed at most sqrt(a R_c) for the smallest radius used
    used = wp.blend_radii[wp.blend_radii > 0]
    if used.size and not wp.stops.size:
        assert smp.speed.max() <= math.sqrt(a * used.min()) * (1 + RTOL_LIMIT)


def test_waypoints_reversal_stops():
    pts = [[0.1, 0.3, 0], [0.4, 0.3, 0], [0.2, 0.3, 0]]
    wp = waypoints(pts, 0.05, 0.1, blend_radius=0.05)
    assert wp.stops.tolist() == [1]
    smp = wp.sample(1000)
    assert_allclose(smp.pose[:, 0].max(), 0.4, rtol=RTOL_EXACT)
    expected = trapezoid_duration(0.3, 0.05, 0.1) + trapezoid_duration(0.2, 0.05, 0.1)
    assert_allclose(wp.duration, expected, rtol=RTOL_EXACT)


# --------------------------------------------------------------------------------------------
# arcs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a0", "a1", "R", "v", "a"),
    [
        pytest.param(0.0, math.pi, 0.1, 0.05, 0.1, id="ccw-half-turn"),
        pytest.param(math.pi / 2, -math.pi / 4, 0.15, 0.05, 0.1, id="cw"),
        pytest.param(0.0, 2 * math.pi, 0.01, 0.05, 0.1, id="full-circle-speed-capped"),
    ],
)
def test_arc_geometry_and_limits(a0, a1, R, v, a):
    c = np.array([0.3, 0.35])
    tr = arc(c, R, a0, a1, v, a, theta_start=0.1, theta_end=-0.2)
    assert isinstance(tr, ArcTrajectory)
    cap = min(v, math.sqrt(a * R))
    L = R * abs(a1 - a0)
    assert_allclose(tr.speed, cap, rtol=RTOL_EXACT)
    assert_allclose(tr.duration, trapezoid_duration(L, cap, a), rtol=RTOL_EXACT)
    assert_allclose(tr.start, [c[0] + R * math.cos(a0), c[1] + R * math.sin(a0), 0.1],
                    atol=1e-15)
    assert_allclose(tr.goal, [c[0] + R * math.cos(a1), c[1] + R * math.sin(a1), -0.2],
                    atol=1e-15)
    smp = tr.sample(1000)
    rel = smp.pose[:, :2] - c
    # on the circle (cos/sin times R: rounding ~1e-16 m)
    assert_allclose(np.hypot(*rel.T), R, rtol=0, atol=1e-15)
    # tangency: velocity perpendicular to the radius (positions of order |c| round at
    # eps |c|, so the dot product at eps |c| v)
    assert_allclose(np.sum(rel * smp.velocity[:, :2], axis=1), 0,
                    atol=8 * EPS * (np.hypot(*c) + R) * v)
    # angular position monotonic in the commanded sense
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert np.all(np.sign(a1 - a0) * np.diff(ang) >= -1e-12)
    # speed and centripetal acceleration within limits; the cap is reached
    assert np.all(smp.speed <= cap * (1 + RTOL_LIMIT))
    assert_allclose(smp.speed.max(), cap, rtol=RTOL_EXACT)
    a_n = -np.sum(rel / R * smp.acceleration[:, :2], axis=1)
    assert_allclose(a_n, smp.speed**2 / R, rtol=0, atol=1e-12 * a)
    assert np.all(a_n <= a * (1 + RTOL_LIMIT))
    # theta linear in arc length
    s, _, _ = tr.progress(smp.t)
    assert_allclose(smp.pose[:, 2], 0.1 + (-0.3) * s / L, rtol=0, atol=1e-14)
    J = cap**3 / R**2 + 3 * cap * a / R
    A = math.sqrt(2) * a
    check_derivatives(tr, [A, A, a * 0.3 / L], [J, J, 0.0])


def test_arc_zero_length_and_default_theta():
    tr = arc([0.3, 0.3], 0.1, 1.0, 1.0, 0.05, 0.1)
    assert tr.duration == 0.0
    tr = arc([0.3, 0.3], 0.1, 0.0, 1.0, 0.05, 0.1, theta_start=0.2)
    assert np.all(tr.sample(50).pose[:, 2] == 0.2)


# --------------------------------------------------------------------------------------------
# frame check
# --------------------------------------------------------------------------------------------


def test_frame_check_accepts_paper_moves(rig):
    trapezoid(PAPER_START, PAPER_GOAL, PAPER_V, PAPER_A, rig=rig)
    trapezoid([0.5, 0.1, 0], [0.1, 0.6, 0], 0.05, 0.008, rig="paper")  # Test 1
    waypoints(SQUARE, 0.05, 0.1, blend_radius=0.05, rig=rig)
    arc([0.3, 0.35], 0.1, 0.0, math.pi, 0.05, 0.1, rig=rig)


def test_frame_check_names_first_time_and_pose(rig):
    # left edge of the platform reaches x = 0 when the centre reaches b/2 = 0.079 m
    start, goal = [0.3, 0.3, 0.0], [0.03, 0.3, 0.0]
    with pytest.raises(TrajectoryError, match=r"leaves the frame at t = ") as exc:
        trapezoid(start, goal, 0.05, 0.1, rig=rig)
    m = re.search(r"t = ([0-9.]+) s, pose \(([^,]+), ([^,]+), ([^)]+)\) m, m, rad", str(exc.value))
    assert m is not None, str(exc.value)
    t_fail, x_fail = float(m.group(1)), float(m.group(2))
    free = trapezoid(start, goal, 0.05, 0.1)
    tt = np.linspace(0, free.duration, 200001)
    x = free.evaluate(tt).pose[:, 0]
    t_cross = tt[np.argmax(x < rig.platform_width / 2)]
    # first sample outside lies within one sampling period (1/200 s) after the crossing; the
    # message rounds t to 1 ms
    assert t_cross - 1e-3 <= t_fail <= t_cross + 1 / 200 + 1e-3
    assert x_fail < rig.platform_width / 2 and x_fail > rig.platform_width / 2 - 0.05 / 200 - 1e-3
    # the reported corner really is outside (cross-check through kinematics)
    corners = platform_corners(rig, free.evaluate(t_fail + 1e-3).pose)
    assert corners[:, 0].min() < 0


def test_frame_check_rotation_and_zero_duration(rig):
    with pytest.raises(TrajectoryError, match=r"leaves the frame at t = 0\.[0-9]+ s"):
        trapezoid([0.3, 0.016, 0.0], [0.3, 0.016, 0.6], 0.05, 0.1, omega_max=0.5,
                  alpha_max=1.0, rig=rig)
    with pytest.raises(TrajectoryError, match=r"at t = 0\.000 s, pose \(0\.01, 0\.3, 0\)"):
        trapezoid([0.01, 0.3, 0], [0.01, 0.3, 0], 0.05, 0.1, rig=rig)
    with pytest.raises(TrajectoryError, match="leaves the frame"):
        arc([0.3, 0.35], 0.3, 0.0, math.pi, 0.05, 0.1, rig=rig)
    tr = trapezoid([0.3, 0.3, 0], [0.7, 0.3, 0], 0.05, 0.1)
    with pytest.raises(TrajectoryError, match="0.6 x 0.7 m frame"):
        check_inside_frame(tr, rig)


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------

P0, P1 = [0.1, 0.1, 0.0], [0.3, 0.6, 0.0]

BAD_REQUESTS = [
    pytest.param(lambda: trapezoid(P0, P1, -0.1, 0.1),
                 r"^v_max: must be positive, got -0\.1 m/s$", id="v-negative"),
    pytest.param(lambda: trapezoid(P0, P1, 0.0, 0.1), r"v_max: must be positive, got 0 m/s",
                 id="v-zero"),
    pytest.param(lambda: trapezoid(P0, P1, float("nan"), 0.1), r"v_max: must be finite, got nan",
                 id="v-nan"),
    pytest.param(lambda: trapezoid(P0, P1, math.inf, 0.1), r"v_max: must be finite, got inf",
                 id="v-inf"),
    pytest.param(lambda: trapezoid(P0, P1, "fast", 0.1), r"v_max: expected a number in m/s, got "
                 r"str", id="v-string"),
    pytest.param(lambda: trapezoid(P0, P1, True, 0.1), r"v_max: expected a number", id="v-bool"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, -1), r"a_max: must be positive, got -1 m/s\^2",
                 id="a-negative"),
    pytest.param(lambda: scurve(P0, P1, 0.05, 0.1, 0), r"j_max: must be positive, got 0 m/s\^3",
                 id="j-zero"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, 0.1, omega_max=-1),
                 r"omega_max: must be positive, got -1 rad/s", id="omega-negative"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, 0.1, alpha_max=math.nan),
                 r"alpha_max: must be finite", id="alpha-nan"),
    pytest.param(lambda: trapezoid([0.1, 0.1], P1, 0.05, 0.1),
                 r"start: expected a pose \(x, y, theta\) of shape \(3,\).*got shape \(2,\)",
                 id="start-shape"),
    pytest.param(lambda: trapezoid(P0, [0.3, math.nan, 0], 0.05, 0.1), r"goal: must be finite",
                 id="goal-nan"),
    pytest.param(lambda: trapezoid(P0, "here", 0.05, 0.1), r"goal: expected a pose",
                 id="goal-string"),
    pytest.param(lambda: trapezoid(P0, [0.1, 0.1, 1.0], 0.05, 0.1),
                 r"omega_max: required for a rotation in place .*give omega_max, alpha_max",
                 id="rotation-needs-omega"),
    pytest.param(lambda: trapezoid(P0, [0.1, 0.1, 1.0], 0.05, 0.1, omega_max=1.0),
                 r"alpha_max: required for a rotation in place", id="rotation-needs-alpha"),
    pytest.param(lambda: scurve(P0, [0.1, 0.1, 1.0], 0.05, 0.1, 1.0, omega_max=1.0,
                                alpha_max=1.0),
                 r"angular_jerk_max: required for a rotation in place", id="rotation-needs-jerk"),
    pytest.param(lambda: LineTrajectory(P0, P1, 0.05, 0.1, angular_jerk_max=1.0),
                 r"angular_jerk_max: only an S-curve", id="jerk-without-scurve"),
    pytest.param(lambda: arc([0.3, 0.3], -0.1, 0, 1, 0.05, 0.1),
                 r"radius: must be positive, got -0\.1 m", id="radius-negative"),
    pytest.param(lambda: arc([0.3], 0.1, 0, 1, 0.05, 0.1), r"center: expected a point",
                 id="center-shape"),
    pytest.param(lambda: arc([0.3, 0.3], 0.1, 0, math.inf, 0.05, 0.1),
                 r"end_angle: must be finite", id="angle-inf"),
    pytest.param(lambda: arc([0.3, 0.3], 0.1, 1, 1, 0.05, 0.1, theta_end=0.5),
                 r"end_angle: equals start_angle", id="arc-no-length-but-turn"),
    pytest.param(lambda: waypoints([P0], 0.05, 0.1), r"points: need at least 2 waypoints, got 1",
                 id="one-waypoint"),
    pytest.param(lambda: waypoints([[0.1, 0.1], [0.2, 0.2]], 0.05, 0.1),
                 r"points: expected waypoint poses of shape \(k, 3\)", id="waypoint-shape"),
    pytest.param(lambda: waypoints([P0, [0.1, 0.1, 0.5], P1], 0.05, 0.1),
                 r"points: waypoints 0 and 1 .* same position", id="waypoint-repeat"),
    pytest.param(lambda: waypoints([P0, P1], 0.05, 0.1, blend_radius=-0.01),
                 r"blend_radius: must not be negative, got -0\.01 m", id="blend-negative"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, 0.1).sample(0), r"rate: must be positive, "
                 r"got 0 Hz", id="rate-zero"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, 0.1).sample(1e12), r"rate: .* more than",
                 id="rate-too-many-samples"),
    pytest.param(lambda: trapezoid(P0, P1, 0.05, 0.1).evaluate([0.0, math.nan]),
                 r"t: must not contain NaN", id="t-nan"),
    pytest.param(lambda: trapezoid_profile(1.0, -1.0, 0.5, 0.5),
                 r"distance: must not be negative", id="distance-negative"),
    pytest.param(lambda: scurve_duration(1.0, 0.5, 0.5, -5.0), r"j_max: must be positive",
                 id="profile-jerk"),
]


@pytest.mark.parametrize(("call", "match"), BAD_REQUESTS)
def test_bad_requests_are_refused(call, match):
    with pytest.raises(TrajectoryError, match=match):
        call()


def test_error_names_the_field():
    with pytest.raises(TrajectoryError) as exc:
        trapezoid(P0, P1, 0.05, -0.1)
    assert exc.value.field == "a_max"
    assert isinstance(exc.value, ValueError)
