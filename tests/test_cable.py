"""The cable kernels (model/cable.py) against the elastic catenary's closed forms and limits,
and the sag-aware inverse and forward kinematics (model/equilibrium.py) against the
platform's equilibrium."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cablescaffold.model import cable as C
from cablescaffold.model import equilibrium as E
from cablescaffold.model.rig import GRAVITY, load_rig

FT = 0.3048
LBF = 4.4482216152605
FACADE = load_rig("facade")
PAPER = load_rig("paper")


def solve(h, v, L0, EA, w, warm=(-1.0, 0.0)):
    Fx, Fz, status, _ = C.catenary_solve(h, v, L0, EA, w, *warm)
    return Fx, Fz, status


def end_point(Fx, Fz, L0, EA, w):
    return C.catenary_offsets(Fx, Fz, L0, EA, w)[:2]


# --------------------------------------------------------------------------------------------
# closed forms and limits
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("w", [0.0, 1e-12, 1e-11])
@pytest.mark.parametrize("geom", [(3.0, 4.0, 4.99), (8.0, -6.0, 9.99), (0.5, 12.0, 12.01)],
                         ids=["up", "down", "steep"])
def test_weightless_limit_is_the_straight_elastic_cable(geom, w):
    """w -> 0: the end force is the straight cable's T u with T = EA (c - L0) / L0, to 1e-9
    relative (the catenary's weight changes it by w L0 / (2 T), at most 2e-11 here)."""
    h, v, L0 = geom
    EA = 1e5
    c = math.hypot(h, v)
    T = EA * (c - L0) / L0
    Fx, Fz, status = solve(h, v, L0, EA, w)
    assert status == C.OK
    np.testing.assert_allclose([Fx, Fz], [T * h / c, T * v / c], rtol=1e-9)
    out = np.empty(C.END_STATE_SIZE)
    out_s = np.empty(C.END_STATE_SIZE)
    C.end_state(C.CATENARY, 0.0, 0.0, h, v, L0, EA, w, -1.0, 0.0, out)
    C.end_state(C.STRAIGHT, 0.0, 0.0, h, v, L0, EA, w, -1.0, 0.0, out_s)
    # forces on platform and anchor, both tensions, and the stiffness
    for j in (0, 1, 2, 3, 4, 5, 9, 10, 11):
        assert out[j] == pytest.approx(out_s[j], rel=1e-9, abs=1e-9 * T), j


def test_symmetric_span_shares_the_weight():
    """A level span: each end carries half the cable's weight, w L0 / 2 (exactly: the
    catenary is symmetric about its middle)."""
    w, L0, EA = 35.0, 52.0, 2e6
    Fx, Fz, status = solve(50.0, 0.0, L0, EA, w)
    assert status == C.OK
    assert Fz == pytest.approx(w * L0 / 2, rel=1e-12)
    out = np.empty(C.END_STATE_SIZE)
    C.end_state(C.CATENARY, 0.0, 10.0, 50.0, 10.0, L0, EA, w, -1.0, 0.0, out)
    assert out[4] == pytest.approx(out[5], rel=1e-12)  # equal end tensions
    # the anchor's vertical reaction is the other half
    assert -out[3] == pytest.approx(w * L0 / 2, rel=1e-12)


def _sag_of(h, L0, EA, w):
    Fx, Fz, status = solve(h, 0.0, L0, EA, w)
    assert status == C.OK
    return C.catenary_sag(h, 0.0, Fx, Fz, L0, EA, w), Fx


def _length_for_sag(h, sag, EA, w):
    from scipy.optimize import brentq

    return brentq(lambda L: _sag_of(h, L, EA, w)[0] - sag, h * (1 + 1e-9), h * 1.5, xtol=1e-14,
                  rtol=1e-15)


def test_textbook_inextensible_span():
    """Span 200 ft, w = 10 lb/ft, sag 25 ft (the textbook case, DESIGN.md): H = 2040.4 lb and
    L = 208.10 ft. EA = 1e15 N makes the cable inextensible to 1e-12."""
    h, w = 200 * FT, 10 * LBF / FT
    L0 = _length_for_sag(h, 25 * FT, 1e15, w)
    _, H = _sag_of(h, L0, 1e15, w)
    assert H / LBF == pytest.approx(2040.4, abs=0.05)
    assert L0 / FT == pytest.approx(208.10, abs=0.005)


@pytest.mark.parametrize("ratio", [0.04, 0.02, 0.01])
def test_inextensible_flat_span_approaches_the_parabola(ratio):
    """The flat catenary is a parabola: H -> w h^2 / (8 d) and L0 -> h (1 + 8/3 (d/h)^2).
    The catenary's horizontal force exceeds the parabola's by (4/3) (d/h)^2 to leading order
    (its load, per arc length, is heavier near the ends): the relative difference divided by
    (d/h)^2 tends to 4/3, within 1.5 % at d/h = 0.04 and closer below; the length's error is
    of order (d/h)^4."""
    h, w, EA = 100.0, 20.0, 1e15
    d = ratio * h
    L0 = _length_for_sag(h, d, EA, w)
    _, H = _sag_of(h, L0, EA, w)
    H_par = w * h * h / (8 * d)
    assert (H / H_par - 1) / ratio**2 == pytest.approx(4 / 3, rel=10 * ratio**2)
    assert abs(L0 / (h * (1 + 8 / 3 * ratio**2)) - 1) < 6 * ratio**4


def test_elastic_stretch_of_a_hanging_cable():
    """A vertical cable hanging from its anchor with the platform end free of load stretches
    by w L0^2 / (2 EA) (its own weight, linearly from the free end)."""
    L0, EA, w = 20.0, 1e5, 50.0
    reach = L0 + w * L0 * L0 / (2 * EA)
    # a vertical taut cable pulled down at B with a force of 0 + epsilon: at the reach
    Fx, Fz, status = solve(0.0, -(reach + 1e-9), L0, EA, w)
    assert status == C.OK and abs(Fz) < 1e-3


def test_compliance_and_stiffness_are_the_derivatives():
    """The 2x2 compliance and d/dL0 of catenary_offsets, and end_state's stiffness dF/dB,
    against central differences (step 1e-6 relative: error ~1e-9 relative)."""
    Fx, Fz, L0, EA, w = 900.0, 350.0, 12.0, 5e6, 4.0
    _, _, Jxx, Jxz, Jzz, gx, gz, _, _ = C.catenary_offsets(Fx, Fz, L0, EA, w)
    eps = 1e-6 * 1000.0
    fd = []
    for dF in ((eps, 0.0), (0.0, eps)):
        p = np.array(end_point(Fx + dF[0], Fz + dF[1], L0, EA, w))
        m = np.array(end_point(Fx - dF[0], Fz - dF[1], L0, EA, w))
        fd.append((p - m) / (2 * eps))
    np.testing.assert_allclose([[Jxx, Jxz], [Jxz, Jzz]], np.array(fd).T, rtol=1e-7)
    e = 1e-6 * L0
    p = np.array(end_point(Fx, Fz, L0 + e, EA, w))
    m = np.array(end_point(Fx, Fz, L0 - e, EA, w))
    np.testing.assert_allclose([gx, gz], (p - m) / (2 * e), rtol=1e-7)
    # the global stiffness of the end force at B, for a cable leaving the anchor leftwards
    out = np.empty(C.END_STATE_SIZE)
    op = np.empty(C.END_STATE_SIZE)
    om = np.empty(C.END_STATE_SIZE)
    A, B, L = (10.0, 15.0), (4.0, 7.0), 9.95
    C.end_state(C.CATENARY, *A, *B, L, EA, w, -1.0, 0.0, out)
    K = np.array([[out[9], out[10]], [out[10], out[11]]])
    h = 1e-6
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        C.end_state(C.CATENARY, *A, B[0] + d[0], B[1] + d[1], L, EA, w, -1.0, 0.0, op)
        C.end_state(C.CATENARY, *A, B[0] - d[0], B[1] - d[1], L, EA, w, -1.0, 0.0, om)
        # F on the cable at B is minus the force on the platform
        dF = -(op[0:2] - om[0:2]) / (2 * h)
        np.testing.assert_allclose(K[:, j], dF, rtol=1e-6)


def test_inverse_for_a_tension_round_trips():
    """catenary_for_tension's length gives back the tension through catenary_solve, and its
    sensitivity dF/dT matches differences."""
    h, v, T, EA, w = 8.0, -6.0, 2500.0, 7e6, 5.65
    L0, Fx, Fz, dFx, dFz, status, _ = C.catenary_for_tension(h, v, T, EA, w, 0.0, -1.0)
    assert status == C.OK
    Fx2, Fz2, s2 = solve(h, v, L0, EA, w)
    assert s2 == C.OK
    np.testing.assert_allclose([Fx2, Fz2], [Fx, Fz], rtol=1e-10)
    assert math.hypot(Fx, Fz) == pytest.approx(T, rel=1e-14)
    e = 1e-3
    _, Fxp, Fzp, *_ = C.catenary_for_tension(h, v, T + e, EA, w, 0.0, -1.0)
    _, Fxm, Fzm, *_ = C.catenary_for_tension(h, v, T - e, EA, w, 0.0, -1.0)
    np.testing.assert_allclose([dFx, dFz], [(Fxp - Fxm) / (2 * e), (Fzp - Fzm) / (2 * e)],
                               rtol=1e-6)


def test_too_low_a_tension_cannot_span_the_ends():
    """A level 100 m span of 50 N/m needs a tension of the order of its weight: 10 N at the
    end is no catenary at all, a clear failure (no NaN)."""
    L0, Fx, Fz, _, _, status, _ = C.catenary_for_tension(100.0, 0.0, 10.0, 1e7, 50.0, 0.0, -1.0)
    assert status == C.FAILED
    assert all(math.isfinite(v) for v in (L0, Fx, Fz))


def test_slack_limits_are_flagged_not_nan():
    # a straight chord shorter than the cable carries nothing
    assert solve(3.0, 4.0, 5.5, 1000.0, 0.0) == (0.0, 0.0, C.SLACK)
    # a vertical chord shorter than a heavy cable: it folds; the fold's limit w (L0 + v) / 2
    Fx, Fz, status = solve(0.0, 10.0, 12.0, 1e6, 3.0)
    assert status == C.SLACK and Fx == 0.0 and Fz == pytest.approx(3.0 * 22.0 / 2)
    # nearly vertical and folded: a tiny horizontal force, finite
    Fx, Fz, status = solve(1e-6, 10.0, 10.01, 5e6, 3.4)
    assert status in (C.OK, C.SLACK) and math.isfinite(Fx) and math.isfinite(Fz)
    assert Fz == pytest.approx(3.4 * 20.01 / 2, rel=1e-3)


geometry = st.tuples(
    st.floats(0.0, 30.0),            # horizontal span h, m
    st.floats(-30.0, 30.0),          # height of B over the anchor v, m
    st.floats(0.90, 1.3),            # L0 / chord
    st.floats(1e3, 1e8),             # EA, N
    st.sampled_from([0.0, 1e-8, 0.05, 3.9, 60.0]),  # w, N/m
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(geometry)
def test_solve_reaches_the_end_point_or_flags_it(g):
    """Over spans that leave the anchor upwards, downwards, nearly vertical, taut (w L / T
    down to 1e-12) and slack: the solve is finite, and an OK one puts the end on B to 1e-9 of
    the cable's size."""
    h, v, ratio, EA, w = g
    c = math.hypot(h, v)
    if c < 0.05:
        return
    L0 = ratio * c
    Fx, Fz, status = solve(h, v, L0, EA, w)
    assert math.isfinite(Fx) and math.isfinite(Fz)
    assert status in (C.OK, C.SLACK)
    if status == C.OK and Fx > 0:
        x, z = end_point(Fx, Fz, L0, EA, w)
        assert math.hypot(x - h, z - v) <= 1e-9 * (c + L0)
    # and the whole state is finite, whatever the status
    out = np.empty(C.END_STATE_SIZE)
    C.end_state(C.CATENARY, 0.0, 0.0, h, v, L0, EA, w, -1.0, 0.0, out)
    assert np.all(np.isfinite(out))


@settings(max_examples=200, deadline=None)
@given(geometry, st.floats(-0.2, 0.2))
def test_warm_start_gives_the_cold_answer(g, jump):
    """A warm start from a neighbouring solution (a step along a path, up to 20 % of the
    span) converges to the same end force: to 1e-9 of it, or, for a cable whose end force
    the end point barely fixes (nearly slack: its compliance huge), to what the solve's
    end-point tolerance allows, the stiffness times twice that tolerance."""
    h, v, ratio, EA, w = g
    c = math.hypot(h, v)
    if c < 0.05 or h < 1e-3 * c:
        return
    L0 = ratio * c
    cold = solve(h, v, L0, EA, w)
    near = solve(h * (1 + jump), v, L0, EA, w)
    if cold[2] != C.OK or near[2] != C.OK or near[0] <= 0:
        return
    warm = solve(h, v, L0, EA, w, warm=near[:2])
    assert warm[2] == C.OK
    scale = math.hypot(cold[0], cold[1]) + w * L0
    _, _, Jxx, Jxz, Jzz, *_ = C.catenary_offsets(cold[0], cold[1], L0, EA, w)
    stiffness = np.max(np.linalg.eigvalsh(np.linalg.inv([[Jxx, Jxz], [Jxz, Jzz]])))
    tol = C.NEWTON_RTOL * (c + L0)
    np.testing.assert_allclose(warm[:2], cold[:2], rtol=0,
                               atol=1e-9 * scale + 2 * stiffness * tol)


def test_shape_ends_on_the_attachment_and_hangs_below_the_chord():
    out = np.empty(C.END_STATE_SIZE)
    A, B = (0.0, 15.0), (4.8, 8.0)
    C.end_state(C.CATENARY, *A, *B, 8.45, 7e6, 5.65, -1.0, 0.0, out)
    pts = np.empty((50, 2))
    C.shape_points(C.CATENARY, *A, *B, 8.45, 7e6, 5.65, out[12], out[13], 50, pts)
    np.testing.assert_allclose(pts[0], A, atol=1e-12)
    np.testing.assert_allclose(pts[-1], B, atol=1e-9)
    # every point at or below the chord, the farthest at the sag
    d = np.array(B) - np.array(A)
    dist = ((pts - A) @ np.array([d[1], -d[0]])) / np.hypot(*d)
    assert np.all(dist >= -1e-9)
    assert dist.max() == pytest.approx(out[6], rel=1e-3)  # 50 points: the peak within 0.1 %


# --------------------------------------------------------------------------------------------
# inverse and forward kinematics with sag
# --------------------------------------------------------------------------------------------


def _residual_ok(eq, rig):
    weight = rig.mass * GRAVITY
    assert np.all(eq.residual[eq.statics.feasible] < 1e-9 * weight)


def test_facade_centre_by_symmetry():
    eq = E.solve_inverse(FACADE, [6.0, 7.5, 0.0])
    assert bool(eq.statics.feasible) and bool(eq.converged)
    t = eq.cables.tension_platform
    assert t[0] == pytest.approx(t[1], rel=1e-12) and t[2] == pytest.approx(t[3], rel=1e-12)
    # min tension: the lower ropes sit at the floor at their anchors (their lower end), to
    # the fixed point's tolerance (1e-13 of the largest tension, 3 kN, per iteration)
    np.testing.assert_allclose(eq.cables.tension_anchor[2:], FACADE.t_min[2:], rtol=1e-11)
    # a rope hanging down from the platform: heavier at the top, by about w times the drop
    dz = 7.5 - 0.5 - 0.0
    assert t[2] - eq.cables.tension_anchor[2] == pytest.approx(FACADE.cable_weight[2] * dz,
                                                                rel=1e-3)
    # vertical balance: the upper ropes carry the weight and the lower ropes' pull
    _residual_ok(eq, FACADE)


def test_sag_changes_lengths_and_directions_not_the_balance():
    """With sag the unstrained lengths are shorter than the straight model's (the sag eats
    length) and the platform's balance still holds exactly."""
    poses = np.array([[4.0, 3.0, 0.0], [6.0, 10.0, 0.02], [8.0, 6.0, -0.03]])
    sag = E.solve_inverse(FACADE, poses)
    straight = E.solve_inverse(FACADE.with_(cable_model="straight"), poses)
    assert np.all(sag.statics.feasible) and np.all(straight.statics.feasible)
    assert np.all(sag.cables.sag > 0) and np.all(straight.cables.sag == 0)
    _residual_ok(sag, FACADE)
    # the catenary is longer than its chord by the sag's arc-length excess (8/3) d^2 / c (the
    # parabola's), and stretched by its mean tension instead of the straight one:
    # L0_straight - L0_sag = c (T_mean - T_straight) / EA - excess
    c = sag.cables.chord_length
    excess = 8 / 3 * sag.cables.sag**2 / c
    t_mean = 0.5 * (sag.cables.tension_platform + sag.cables.tension_anchor)
    stretch = c * (t_mean - straight.cables.tension_platform) / FACADE.stiffness
    dl = straight.cables.unstrained_length - sag.cables.unstrained_length
    np.testing.assert_allclose(dl, stretch - excess, rtol=0,
                               atol=0.02 * np.max(np.abs(excess) + np.abs(stretch)))


def test_ik_fk_round_trip_facade():
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(4, 8, 200), rng.uniform(1.5, 10, 200),
                             rng.uniform(-0.03, 0.03, 200)])
    eq = E.solve_inverse(FACADE, poses)
    ok = eq.statics.feasible
    assert ok.mean() > 0.9
    _residual_ok(eq, FACADE)
    fw = E.solve_forward(FACADE, eq.cables.unstrained_length[ok])
    assert np.all(fw.converged)
    np.testing.assert_allclose(fw.pose, poses[ok], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fw.cables.tension_platform, eq.cables.tension_platform[ok],
                               rtol=1e-7)


def _random_rig(rng, n, sagging=True):
    B, A = rng.uniform(6, 30), rng.uniform(6, 30)
    b, a = rng.uniform(0.5, 3), rng.uniform(0.3, 1.5)
    corners = [[0, A], [B, A], [0, 0], [B, 0]]
    att = [[-b / 2, a / 2], [b / 2, a / 2], [-b / 2, -a / 2], [b / 2, -a / 2]]
    anchors = [list(c) for c in corners]
    for k in range(n - 4):  # more cables along the top and bottom edges
        top = k % 2 == 0
        anchors.append([B * rng.uniform(0.3, 0.7), A if top else 0.0])
        att.append([rng.uniform(-b / 4, b / 4), a / 2 if top else -a / 2])
    mu = rng.uniform(0.1, 1.5)
    return FACADE.with_(
        name="random", frame_width=B, frame_height=A, platform_width=b, platform_height=a,
        anchors=anchors, attachments=att, mass=rng.uniform(50, 800), inertia=100.0,
        cable_model="catenary" if sagging else "straight", mass_per_length=mu,
        stiffness=rng.uniform(1e6, 2e7), t_min=rng.uniform(200, 1500), breaking_load=1e6,
        t_max=1e5)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.sampled_from([4, 5, 8]))
def test_ik_fk_round_trip_random_rigs(seed, n):
    """Random sagging rigs of 4, 5 and 8 cables at random poses near their centre: the
    inverse balances the platform to 1e-9 of its weight, and the forward problem from its
    unstrained lengths finds the pose again."""
    rng = np.random.default_rng(seed)
    rig = _random_rig(rng, n)
    B, A = rig.frame_width, rig.frame_height
    poses = np.column_stack([rng.uniform(0.35, 0.65, 20) * B, rng.uniform(0.3, 0.6, 20) * A,
                             rng.uniform(-0.05, 0.05, 20)])
    eq = E.solve_inverse(rig, poses)
    ok = eq.statics.feasible & eq.converged
    if not np.any(ok):
        return
    _residual_ok(eq, rig)
    if n > 4:  # redundant beyond one: the unstrained lengths still fix the equilibrium
        pass
    fw = E.solve_forward(rig, eq.cables.unstrained_length[ok], guess=poses[ok])
    assert np.all(fw.converged)
    np.testing.assert_allclose(fw.pose, poses[ok], rtol=0, atol=1e-8 * max(A, B))


def test_straight_rig_states_are_the_straight_statics():
    from cablescaffold.model.statics import tensions

    pose = [0.2, 0.4, 0.1]
    eq = E.solve_inverse(PAPER, pose)
    res = tensions(PAPER, pose)
    np.testing.assert_array_equal(eq.statics.tensions, res.tensions)
    np.testing.assert_array_equal(eq.cables.tension_anchor, eq.cables.tension_platform)
    assert np.all(eq.cables.sag == 0)
    from cablescaffold.model.kinematics import cable_lengths

    L = cable_lengths(PAPER, pose)
    np.testing.assert_allclose(eq.cables.unstrained_length, L / (1 + res.tensions / 1000.0),
                               rtol=1e-14)


def test_catenary_without_weight_is_the_straight_rig():
    light = FACADE.with_(mass_per_length=0.0)
    assert not light.sagging
    straight = FACADE.with_(cable_model="straight")
    pose = [5.0, 6.0, 0.01]
    a, b = E.solve_inverse(light, pose), E.solve_inverse(straight, pose)
    np.testing.assert_array_equal(a.statics.tensions, b.statics.tensions)


def test_encoder_poses_follow_the_unstrained_lengths():
    """What the encoders count (the unstrained lengths' change since home) gives the pose
    back with sag."""
    from cablescaffold.model.kinematics import cable_lengths
    from cablescaffold.model.statics import resting_tensions

    home = np.array([6.0, 2.0, 0.0])
    target = np.array([[6.5, 4.0, 0.0], [5.0, 8.0, 0.01]])
    L0_home = E.unstrained_lengths(FACADE, home, resting_tensions(FACADE, home, 800.0))
    eq = E.solve_inverse(FACADE, target, t_min=800.0)
    enc = cable_lengths(FACADE, home) + (eq.cables.unstrained_length - L0_home)
    got = E.encoder_poses(FACADE, enc, home, target + [0.01, -0.01, 0.0], pretension=800.0)
    np.testing.assert_allclose(got, target, atol=1e-9)


@pytest.mark.parametrize("kind", ["random", "path"])
def test_four_cable_path_driver_agrees_with_the_batch_driver(kind):
    """The compiled pose-by-pose driver of four cables (warm from the previous pose) and the
    batch driver of any cable count reach the same fixed point: the same verdicts, tensions
    within the fixed point's tolerance (1e-10 of 10 kN) and lengths to 1e-10 m."""
    rng = np.random.default_rng(11)
    if kind == "random":
        poses = np.column_stack([rng.uniform(1.5, 10.5, 3000), rng.uniform(0.6, 13.0, 3000),
                                 rng.uniform(-0.05, 0.05, 3000)])
    else:
        s = np.linspace(0.0, 1.0, 3000)
        poses = np.column_stack([2.5 + 6.0 * s, 1.5 + 9.0 * s, 0.02 * np.sin(7 * s)])
    a = E.solve_inverse(FACADE, poses)
    b = E.solve_inverse(FACADE, poses, batch_only=True)
    np.testing.assert_array_equal(a.statics.feasible, b.statics.feasible)
    f = a.statics.feasible
    np.testing.assert_allclose(a.statics.tensions[f], b.statics.tensions[f], rtol=0,
                               atol=2e-6)
    np.testing.assert_allclose(a.cables.unstrained_length[f], b.cables.unstrained_length[f],
                               rtol=0, atol=1e-10)
