"""Kinematics: the paper's numbers, FK o IK = identity, derivatives against finite differences,
the structure matrix against a hand computation, broadcasting and sign conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cablescaffold import kinematics as K
from cablescaffold.errors import InputError, KinematicsError
from cablescaffold.model.rig import load_rig

RIG = load_rig("paper")
EPS = np.finfo(float).eps
SETTINGS = settings(max_examples=150, deadline=None)


def floats(lo, hi):
    """Finite floats in [lo, hi] without subnormals (no physical input is one; they
    would only test the loss of precision of subnormal arithmetic)."""
    return st.floats(lo, hi, allow_subnormal=False)


# the workspace of the properties
poses = st.tuples(
    floats(0.12, 0.48), floats(0.05, 0.65), floats(-0.5, 0.5)
).map(np.array)
# velocities (m/s, m/s, rad/s) and accelerations (m/s^2, m/s^2, rad/s^2)
V_LIN, V_ROT, A_LIN, A_ROT = 0.5, 1.0, 2.0, 5.0
velocities = st.tuples(
    floats(-V_LIN, V_LIN), floats(-V_LIN, V_LIN), floats(-V_ROT, V_ROT)
).map(np.array)
accelerations = st.tuples(
    floats(-A_LIN, A_LIN), floats(-A_LIN, A_LIN), floats(-A_ROT, A_ROT)
).map(np.array)


def hand_lengths(pose):
    """Cable lengths written out for the paper rig, corner by corner (docs/conventions.md,
    cord table)."""
    x, y, th = pose
    A, B, a, b = 0.70, 0.60, 0.028, 0.158
    c, s = math.cos(th), math.sin(th)
    corners = [(-b / 2, a / 2), (b / 2, a / 2), (-b / 2, -a / 2), (b / 2, -a / 2)]
    anchors = [(0.0, A), (B, A), (0.0, 0.0), (B, 0.0)]
    out = []
    for (cx, cy), (ax, ay) in zip(corners, anchors, strict=True):
        px, py = x + c * cx - s * cy, y + s * cx + c * cy
        out.append(math.hypot(ax - px, ay - py))
    return np.array(out)


# --------------------------------------------------------------------------------------------
# analytic cases
# --------------------------------------------------------------------------------------------


def test_symmetric_pose_gives_equal_lengths():
    L = K.cable_lengths(RIG, [0.30, 0.35, 0.0])
    expected = math.hypot(0.30 - 0.079, 0.35 - 0.014)
    # one subtraction and one hypot per cable: a few ulps of 0.4 m
    np.testing.assert_allclose(L, expected, rtol=0, atol=1e-15)


def test_paper_cord_1_at_the_start_and_the_end_of_fig_6():
    # the paper: cord 1 is about 0.59 m at (0.10, 0.10) and about 0.24 m at (0.30, 0.60)
    l_start = K.cable_lengths(RIG, [0.10, 0.10, 0.0])
    l_end = K.cable_lengths(RIG, [0.30, 0.60, 0.0])
    assert round(float(l_start[0]), 2) == 0.59
    assert round(float(l_end[0]), 2) == 0.24
    # exact values by hand: attachment 1 at (x - b/2, y + a/2), anchor 1 at (0, A)
    hand_start = [
        math.sqrt((0.1 - 0.079) ** 2 + (0.7 - 0.114) ** 2),
        math.sqrt((0.6 - 0.179) ** 2 + (0.7 - 0.114) ** 2),
        math.sqrt((0.1 - 0.079) ** 2 + 0.086**2),
        math.sqrt((0.6 - 0.179) ** 2 + 0.086**2),
    ]
    hand_end = [
        math.sqrt((0.3 - 0.079) ** 2 + (0.7 - 0.614) ** 2),
        math.sqrt((0.6 - 0.379) ** 2 + (0.7 - 0.614) ** 2),
        math.sqrt((0.3 - 0.079) ** 2 + 0.586**2),
        math.sqrt((0.6 - 0.379) ** 2 + 0.586**2),
    ]
    # the decimal literals above (0.114 = 0.1 + 0.014, ...) differ from the code's sums by an
    # ulp or two of 0.1 m, so 1e-15 m
    np.testing.assert_allclose(l_start, hand_start, rtol=0, atol=1e-15)
    np.testing.assert_allclose(l_end, hand_end, rtol=0, atol=1e-15)


@SETTINGS
@given(poses)
def test_lengths_match_hand_formula(pose):
    # same formula, different order of operations: a few ulps of lengths below 1 m
    np.testing.assert_allclose(K.cable_lengths(RIG, pose), hand_lengths(pose), rtol=0,
                               atol=1e-15)


def test_platform_corners_are_the_attachments():
    pose = [0.21, 0.44, 0.3]
    corners = K.platform_corners(RIG, pose)  # lower left, lower right, upper right, upper left
    att = K.attachment_points(RIG, pose)  # cables 1 (upper left), 2, 3 (lower left), 4
    # the same rotation applied to the same points
    np.testing.assert_allclose(corners, att[[2, 3, 1, 0]], rtol=0, atol=1e-16)


@SETTINGS
@given(poses)
def test_vectors_and_unit_vectors(pose):
    d = K.cable_vectors(RIG, pose)
    u = K.unit_vectors(RIG, pose)
    L = K.cable_lengths(RIG, pose)
    # d = anchor - attachment, exactly the same subtraction
    np.testing.assert_allclose(d, RIG.anchors - K.attachment_points(RIG, pose), rtol=0, atol=0)
    # unit length and direction: a few ulps
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(u * L[:, None], d, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------------------------
# forward kinematics
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(poses)
def test_forward_inverts_lengths_all_cables(pose):
    got = K.forward(RIG, K.cable_lengths(RIG, pose))
    # the solver stops when its steps fall below 1e-13 m (FK_STEP_TOL); 1e-9 m leaves room for
    # the conditioning of the pose (the Jacobian's smallest singular value is above 0.01 here)
    np.testing.assert_allclose(got, pose, rtol=0, atol=1e-9)


def _sigma_min(pose, cables):
    W = K.structure_matrix(RIG, pose)[:, list(cables)]
    return np.linalg.svd(W, compute_uv=False)[-1]


@SETTINGS
@given(
    poses,
    st.tuples(*[floats(-0.03, 0.03)] * 3).map(np.array),
    st.sampled_from([(0, 1, 2), (0, 1, 3)]),
)
def test_forward_from_three_cables_with_a_guess(pose, offset, cables):
    # Three cables have several assembly modes. Near a singular three-cable configuration two
    # of them come within a centimetre of each other (found while writing this test: e.g.
    # (0.218, 0.472, 0.372) and (0.217, 0.473, 0.384) share l1, l2, l3), and no guess a few cm
    # off can tell them apart. Keep the poses where the three-cable Jacobian is well
    # conditioned (smallest singular value >= 0.02; the failures seen were all below 0.007).
    assume(_sigma_min(pose, cables) >= 0.02)
    L = K.cable_lengths(RIG, pose)[list(cables)]
    got = K.forward(RIG, L, cables=list(cables), guess=pose + offset)
    # as for four cables: convergence far below 1e-9 m
    np.testing.assert_allclose(got, pose, rtol=0, atol=1e-9)


def test_forward_kinematics_result_fields():
    pose = np.array([0.2, 0.3, 0.1])
    res = K.forward_kinematics(RIG, K.cable_lengths(RIG, pose))
    assert res.cables == (0, 1, 2, 3)
    assert bool(res.consistent)
    assert res.residual.shape == (4,)
    # residual of a converged solve: round-off of lengths below 1 m
    np.testing.assert_allclose(res.residual, 0.0, rtol=0, atol=1e-12)
    assert float(res.rms) <= 1e-12


@pytest.mark.parametrize(
    "lengths",
    [
        pytest.param([0.1, 0.1, 0.1, 0.1], id="all-0.1m"),
        pytest.param([0.3, 0.3, 0.3, 2.0], id="one-too-long"),
    ],
)
def test_forward_inconsistent_lengths(lengths):
    with pytest.raises(KinematicsError, match=r"no pose fits these cable lengths") as info:
        K.forward(RIG, lengths)
    assert info.value.field == "lengths"
    assert not bool(K.forward_kinematics(RIG, lengths).consistent)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        pytest.param({"lengths": [0.3, 0.3, 0.3]}, r"expected 4 values per pose", id="3-of-4"),
        pytest.param({"lengths": [0.3, 0.3, 0.3, 0.3, 0.3]}, r"expected 4 values",
                     id="5-of-4"),
        pytest.param({"lengths": 0.3}, r"expected 4 values", id="scalar"),
        pytest.param({"lengths": [0.3, -0.3, 0.3, 0.3]}, r"finite and positive",
                     id="negative"),
        pytest.param({"lengths": [0.3, np.nan, 0.3, 0.3]}, r"finite and positive", id="nan"),
        pytest.param({"lengths": [0.3, 0.3], "cables": [0, 1]}, r"at least 3 distinct",
                     id="two-cables"),
        pytest.param({"lengths": [0.3, 0.3, 0.3], "cables": [0, 0, 1]}, r"at least 3 distinct",
                     id="repeated-cable"),
        pytest.param({"lengths": [0.3, 0.3, 0.3], "cables": [0, 1, 4]}, r"indices must be in",
                     id="cable-out-of-range"),
    ],
)
def test_forward_bad_input(kwargs, match):
    with pytest.raises(KinematicsError, match=match):
        K.forward(RIG, **kwargs)


# --------------------------------------------------------------------------------------------
# derivatives against central finite differences
# --------------------------------------------------------------------------------------------


def _path_derivative_bounds(v, a, h):
    """Bounds D1..D4 on |d^k/dt^k| of a cable vector d(t) = anchor - p(t) - R(theta(t)) c
    over |t| <= h along p(t) = p0 + v t + a t^2 / 2 (theta likewise), |c| <= c_max."""
    c_max = float(np.max(np.linalg.norm(RIG.attachments, axis=-1)))
    w = abs(v[2]) + abs(a[2]) * h  # |theta'| on the interval
    al = abs(a[2])
    lin1 = math.hypot(v[0], v[1]) + math.hypot(a[0], a[1]) * h
    lin2 = math.hypot(a[0], a[1])
    # derivatives of R(theta(t)) c with theta'' = al, theta''' = 0
    r1, r2, r3, r4 = w, al + w**2, 3 * w * al + w**3, 3 * al**2 + 6 * w**2 * al + w**4
    return lin1 + c_max * r1, lin2 + c_max * r2, c_max * r3, c_max * r4


def _norm_third(D1, D2, D3, lmin):
    """Bound on |l'''| for l = |d(t)| (Faa di Bruno with |f''| <= 1/l, |f'''| <= 3/l^2)."""
    return 3 * D1**3 / lmin**2 + 3 * D1 * D2 / lmin + D3


def _norm_fourth(D1, D2, D3, D4, lmin):
    """Bound on |l''''| (|f''''| <= 15/l^3)."""
    return (15 * D1**4 / lmin**3 + 18 * D1**2 * D2 / lmin**2
            + (3 * D2**2 + 4 * D1 * D3) / lmin + D4)


def _lmin(pose, v, a, h):
    """Smallest cable length over |t| <= h (the length moves by at most D1 h)."""
    D1 = _path_derivative_bounds(v, a, h)[0]
    return float(np.min(K.cable_lengths(RIG, pose))) - D1 * h


@SETTINGS
@given(poses, velocities)
def test_length_rates_equal_central_differences(pose, v):
    h = 1e-5  # s
    fd = (K.cable_lengths(RIG, pose + h * v) - K.cable_lengths(RIG, pose - h * v)) / (2 * h)
    rates = K.length_rates(RIG, pose, v)
    # central difference error: h^2/6 * max|l'''| (truncation) + 2 eps l / (2h) (round-off of
    # two lengths below 1 m), with |l'''| bounded from the path's derivatives and the
    # smallest length (about 0.06 m over this workspace)
    D1, D2, D3, _ = _path_derivative_bounds(v, np.zeros(3), h)
    tol = h**2 / 6 * _norm_third(D1, D2, D3, _lmin(pose, v, np.zeros(3), h)) + 2 * EPS / h
    np.testing.assert_allclose(rates, fd, rtol=0, atol=tol)


@SETTINGS
@given(poses, velocities, accelerations)
def test_length_accelerations_equal_central_differences(pose, v, a):
    h = 1e-5  # s
    # the motion p(t) = p0 + v t + a t^2 / 2, velocity v + a t; difference the exact rates

    def rate(t):
        return K.length_rates(RIG, pose + v * t + 0.5 * a * t * t, v + a * t)

    fd = (rate(h) - rate(-h)) / (2 * h)
    acc = K.length_accelerations(RIG, pose, v, a)
    # truncation h^2/6 * max|l''''|; round-off: rates of size <= D1 with a few ulps each
    D1, D2, D3, D4 = _path_derivative_bounds(v, a, h)
    lmin = _lmin(pose, v, a, h)
    tol = h**2 / 6 * _norm_fourth(D1, D2, D3, D4, lmin) + 8 * EPS * D1 / h
    # an acceleration near the smallest normal float (2e-308) gives rates that underflow
    # into subnormals, which keep few digits: 1e-290 m/s^2 is far below any physical one
    tol += 1e-290
    np.testing.assert_allclose(acc, fd, rtol=0, atol=tol)


@SETTINGS
@given(poses, velocities)
def test_length_rates_are_minus_w_transpose_v(pose, v):
    W = K.structure_matrix(RIG, pose)
    # two ways of rounding the same products, rates below 1 m/s
    np.testing.assert_allclose(K.length_rates(RIG, pose, v), -W.T @ v, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------------------------
# structure matrix
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(poses, st.tuples(*[floats(0.0, 10.0)] * 4).map(np.array))
def test_structure_matrix_is_force_and_moment(pose, t):
    W = K.structure_matrix(RIG, pose)
    assert W.shape == (3, 4)
    # independent: attachment r_i = R c_i, force along the cable towards the anchor,
    # moment about the platform centre M = sum r_i x F_i
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    F = np.zeros(2)
    M = 0.0
    for i in range(4):
        cx, cy = RIG.attachments[i]
        r = np.array([c * cx - s * cy, s * cx + c * cy])
        d = RIG.anchors[i] - (np.array([x, y]) + r)
        Fi = t[i] * d / np.linalg.norm(d)
        F += Fi
        M += r[0] * Fi[1] - r[1] * Fi[0]
    # tensions up to 10 N times unit vectors: round-off about 10 * 4 * eps, so 1e-13 N
    np.testing.assert_allclose(W @ t, [F[0], F[1], M], rtol=0, atol=1e-13)


# --------------------------------------------------------------------------------------------
# broadcasting and shapes
# --------------------------------------------------------------------------------------------


def test_broadcasting_over_leading_axes():
    rng = np.random.default_rng(7)
    P = np.stack([rng.uniform(0.12, 0.48, (5, 7)), rng.uniform(0.05, 0.65, (5, 7)),
                  rng.uniform(-0.5, 0.5, (5, 7))], -1)
    V = rng.uniform(-0.5, 0.5, (5, 7, 3))
    Acc = rng.uniform(-2.0, 2.0, (5, 7, 3))
    L = K.cable_lengths(RIG, P)
    W = K.structure_matrix(RIG, P)
    rates = K.length_rates(RIG, P, V)
    acc = K.length_accelerations(RIG, P, V, Acc)
    assert L.shape == (5, 7, 4)
    assert W.shape == (5, 7, 3, 4)
    assert rates.shape == acc.shape == (5, 7, 4)
    assert K.unit_vectors(RIG, P).shape == (5, 7, 4, 2)
    assert K.cable_vectors(RIG, P).shape == (5, 7, 4, 2)
    assert K.attachment_points(RIG, P).shape == (5, 7, 4, 2)
    assert K.platform_corners(RIG, P).shape == (5, 7, 4, 2)
    assert K.rotation(P[..., 2]).shape == (5, 7, 2, 2)
    # one velocity for all poses broadcasts too
    assert K.length_rates(RIG, P, [0.1, 0.0, 0.0]).shape == (5, 7, 4)
    for i in range(5):
        for j in range(7):
            # same formula per element; SIMD and scalar sin/cos may differ by an ulp
            np.testing.assert_allclose(L[i, j], K.cable_lengths(RIG, P[i, j]), rtol=0,
                                       atol=1e-15)
            np.testing.assert_allclose(W[i, j], K.structure_matrix(RIG, P[i, j]), rtol=0,
                                       atol=1e-15)
            np.testing.assert_allclose(rates[i, j], K.length_rates(RIG, P[i, j], V[i, j]),
                                       rtol=0, atol=1e-15)
            np.testing.assert_allclose(
                acc[i, j], K.length_accelerations(RIG, P[i, j], V[i, j], Acc[i, j]),
                rtol=0, atol=1e-13,  # accelerations up to ~100 m/s^2: a few ulps of that
            )
    fk = K.forward_kinematics(RIG, L)
    assert fk.pose.shape == (5, 7, 3) and fk.rms.shape == (5, 7)
    # as in the single-pose FK test
    np.testing.assert_allclose(fk.pose, P, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "bad",
    [
        pytest.param([0.1, 0.2], id="two-values"),
        pytest.param(0.3, id="scalar"),
        pytest.param(np.zeros((5, 2)), id="shape-5x2"),
        pytest.param(np.zeros((3, 4)), id="shape-3x4"),
    ],
)
@pytest.mark.parametrize(
    "func",
    [
        pytest.param(lambda p: K.cable_lengths(RIG, p), id="cable_lengths"),
        pytest.param(lambda p: K.structure_matrix(RIG, p), id="structure_matrix"),
        pytest.param(lambda p: K.unit_vectors(RIG, p), id="unit_vectors"),
        pytest.param(lambda p: K.attachment_points(RIG, p), id="attachment_points"),
        pytest.param(lambda p: K.platform_corners(RIG, p), id="platform_corners"),
        pytest.param(lambda p: K.length_rates(RIG, [0.3, 0.3, 0.0], p), id="length_rates-v"),
        pytest.param(lambda p: K.length_rates(RIG, p, [0.0, 0.0, 0.0]), id="length_rates-p"),
        pytest.param(lambda p: K.length_accelerations(RIG, [0.3, 0.3, 0], [0, 0, 0], p),
                     id="length_accelerations-a"),
    ],
)
def test_bad_pose_shapes_raise(func, bad):
    with pytest.raises(KinematicsError, match=r"expected shape \(\.\.\., 3\)") as info:
        func(bad)
    assert isinstance(info.value, InputError)


# --------------------------------------------------------------------------------------------
# pulleys: the sign convention (winding in increases q)
# --------------------------------------------------------------------------------------------


def test_pulley_angle_grows_when_winding_in():
    l0 = K.cable_lengths(RIG, [0.3, 0.35, 0.0])
    shorter = l0 - 0.01  # 1 cm of every cable wound in
    q = K.pulley_angles(RIG, shorter, l0)
    # q = 0.01 m / 0.025 m = 0.4 rad; two roundings
    np.testing.assert_allclose(q, 0.4, rtol=1e-14, atol=0)
    assert np.all(K.pulley_angles(RIG, l0 + 0.01, l0) < 0)  # paying out: q falls
    np.testing.assert_array_equal(K.pulley_angles(RIG, l0, l0), 0.0)


def test_pulley_rates_and_accelerations_sign():
    # moving towards anchor 1 (up and left) shortens cable 1: its pulley winds in, q rises
    pose, v = np.array([0.3, 0.35, 0.0]), np.array([-0.1, 0.1, 0.0])
    rates = K.length_rates(RIG, pose, v)
    assert rates[0] < 0
    q_dot = K.pulley_rates(RIG, rates)
    assert q_dot[0] > 0
    # dq/dt = -(dl/dt) / r exactly
    np.testing.assert_allclose(q_dot, -rates / 0.025, rtol=1e-15, atol=0)
    np.testing.assert_allclose(K.pulley_accelerations(RIG, [-0.05, 0.05, 0, 0]),
                               [2.0, -2.0, 0, 0], rtol=1e-15, atol=0)  # one division
    # and the rate is the time derivative of the angle: q(t) = (l0 - l(t)) / r
    h = 1e-6
    l0 = K.cable_lengths(RIG, pose)
    q_fd = (K.pulley_angles(RIG, K.cable_lengths(RIG, pose + h * v), l0)
            - K.pulley_angles(RIG, K.cable_lengths(RIG, pose - h * v), l0)) / (2 * h)
    # |l'''| <= 3 D1^3 / l^2 ~ 3 * 0.15^3 / 0.4^2 ~ 0.07 m/s^3: truncation h^2/6 * 0.07 / r is
    # negligible; round-off 2 eps * 0.4 m / (2 h r) ~ 4e-9 rad/s dominates, so 1e-8 rad/s
    np.testing.assert_allclose(q_fd, q_dot, rtol=0, atol=1e-8)
