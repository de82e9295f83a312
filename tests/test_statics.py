"""Statics: equilibrium within bounds, optimality against an LP, the null-space interval
against an independent numpy computation, slack cables, wrench closure, margins, n = 3 and
n = 5 rigs."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from cablescaffold import statics as S
from cablescaffold.errors import InputError
from cablescaffold.model.kinematics import structure_matrix
from cablescaffold.model.rig import _preset_text, load_rig, rig_from_dict

RIG = load_rig("paper")
LO, HI = RIG.t_min, RIG.t_max
SETTINGS = settings(max_examples=150, deadline=None)


def floats(lo, hi):
    """Finite floats in [lo, hi] without subnormals (no physical input is one; they
    would only test the loss of precision of subnormal arithmetic)."""
    return st.floats(lo, hi, allow_subnormal=False)

EQ_TOL = 1e-9  # N: equilibrium residual allowed (round-off is ~1e-13 N for tensions < 100 N)

poses = st.tuples(
    floats(0.12, 0.48), floats(0.05, 0.65), floats(-0.5, 0.5)
).map(np.array)
# gravity plus a moderate extra wrench (N, N, N m)
extra_wrenches = st.tuples(
    floats(-2.0, 2.0), floats(-2.0, 2.0), floats(-0.05, 0.05)
).map(np.array)


def rig_with_cables(anchors, attachments):
    data = copy.deepcopy(tomllib.loads(_preset_text("paper")))
    data["cables"]["anchors"] = anchors
    data["cables"]["attachments"] = attachments
    return rig_from_dict(data, source="test")


PAPER_ANCHORS = [[0.0, 0.7], [0.6, 0.7], [0.0, 0.0], [0.6, 0.0]]
PAPER_ATTACH = [[-0.079, 0.014], [0.079, 0.014], [-0.079, -0.014], [0.079, -0.014]]
RIG5 = rig_with_cables(PAPER_ANCHORS + [[0.3, 0.7]], PAPER_ATTACH + [[0.0, 0.014]])
RIG3 = rig_with_cables(PAPER_ANCHORS[:3], PAPER_ATTACH[:3])


def reference4(W, w, lo, hi):
    """Independent n = 4 solution with numpy: null vector from the SVD, minimum-norm
    particular solution from lstsq, and the interval of the null-space coordinate."""
    h = np.linalg.svd(W)[2][-1]
    if h.sum() < 0:
        h = -h
    tp = np.linalg.lstsq(W, -w, rcond=None)[0]
    with np.errstate(divide="ignore"):
        a, b = (lo - tp) / h, (hi - tp) / h
    lam_lo = np.max(np.where(h > 0, a, b))
    lam_hi = np.min(np.where(h > 0, b, a))
    return h, tp, lam_lo, lam_hi


def assert_equilibrium_within_bounds(W, t, w, lo, hi):
    np.testing.assert_allclose(W @ t + w, 0.0, rtol=0, atol=EQ_TOL)  # see EQ_TOL
    assert np.all(t >= lo - S.TENSION_TOL) and np.all(t <= hi + S.TENSION_TOL)


# --------------------------------------------------------------------------------------------
# equilibrium and bounds
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(poses, extra_wrenches, st.sampled_from(["min", "mid"]))
def test_feasible_results_balance_the_wrench_within_bounds(pose, extra, method):
    w = RIG.weight + extra
    res = S.tensions(RIG, pose, wrench=w, method=method)
    assume(bool(res.feasible))
    assert_equilibrium_within_bounds(structure_matrix(RIG, pose), res.tensions, w, LO, HI)
    assert res.margin >= -S.TENSION_TOL


def test_gravity_is_the_default_wrench():
    pose = [0.2, 0.4, 0.1]
    a, b = S.tensions(RIG, pose), S.tensions(RIG, pose, wrench=S.platform_wrench(RIG))
    np.testing.assert_array_equal(a.tensions, b.tensions)
    assert S.platform_wrench(RIG)[1] == -RIG.mass * 9.81


@SETTINGS
@given(poses, extra_wrenches)
def test_min_has_least_total_tension(pose, extra):
    w = RIG.weight + extra
    res = S.tensions(RIG, pose, wrench=w, method="min")
    W = structure_matrix(RIG, pose)
    lp = linprog(np.ones(4), A_eq=W, b_eq=-w, bounds=list(zip(LO, HI, strict=True)),
                 method="highs")
    if abs(float(res.margin)) < 1e-6:
        return  # on the feasibility boundary the two tolerances may disagree
    assert bool(res.feasible) == (lp.status == 0)
    if lp.status == 0:
        # HiGHS solves to ~1e-9 N of primal feasibility; totals are a few N, so 1e-7 N
        np.testing.assert_allclose(res.tensions.sum(), lp.fun, rtol=0, atol=1e-7)
        # the least-total solution sits at an end of the interval: a cable at a bound
        t = res.tensions
        assert min(np.min(t - LO), np.min(HI - t)) <= 1e-9
        assert res.slack.any() == (np.min(t - LO) <= S.SLACK_RTOL * 80.0)


@SETTINGS
@given(poses, extra_wrenches)
def test_kernel_agrees_with_numpy_null_space(pose, extra):
    w = RIG.weight + extra
    W = structure_matrix(RIG, pose)
    h, tp, lam_lo, lam_hi = reference4(W, w, LO, HI)
    assume(np.min(np.abs(h)) > 1e-6)  # no null-space component at zero (handled apart)
    res_min = S.tensions(RIG, pose, wrench=w, method="min")
    res_mid = S.tensions(RIG, pose, wrench=w, method="mid")
    # unit null vectors from the cofactors and from the SVD: both accurate to ~1e-15
    np.testing.assert_allclose(res_min.null_vector, h, rtol=0, atol=1e-12)
    # the interval ends are (bound - tp_i) / h_i with h_i >= 1e-6: 1e-15 N / 1e-6 scale
    np.testing.assert_allclose(res_min.interval, [lam_lo, lam_hi], rtol=1e-9, atol=1e-9)
    assert bool(res_min.wrench_closure) == bool(np.all(h > 0))
    if lam_lo > lam_hi + 1e-9:
        assert not res_min.feasible
        return
    assume(lam_lo < lam_hi - 1e-9)
    assert res_min.feasible and res_mid.feasible
    # 'min': sum(h) >= 0, so the least total is at lam_lo; 'mid': at the interval midpoint.
    # Tensions are tp + lam h with |lam| up to ~1e3 N: 1e-9 N covers the round-off
    np.testing.assert_allclose(res_min.tensions, tp + lam_lo * h, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res_mid.tensions, tp + 0.5 * (lam_lo + lam_hi) * h, rtol=0,
                               atol=1e-9)


@SETTINGS
@given(poses)
def test_mid_is_the_interval_midpoint(pose):
    res_min = S.tensions(RIG, pose, method="min")
    res_mid = S.tensions(RIG, pose, method="mid")
    assume(bool(res_min.feasible))
    lam_lo, lam_hi = res_min.interval
    h = res_min.null_vector
    half = 0.5 * (lam_hi - lam_lo)
    # mid = min solution moved half the interval along h (the min solution is at lam_lo)
    np.testing.assert_allclose(res_mid.tensions, res_min.tensions + half * h, rtol=0,
                               atol=1e-9)  # as above: round-off of tp + lam h
    # half an interval either way reaches a bound exactly (within round-off)
    for t in (res_mid.tensions + half * h, res_mid.tensions - half * h):
        assert np.all(t >= LO - 1e-9) and np.all(t <= HI + 1e-9)
        assert np.min(np.minimum(t - LO, HI - t)) <= 1e-9


@SETTINGS
@given(poses, floats(0.0, 1.0))
def test_closest_returns_a_feasible_previous_solution(pose, frac):
    res = S.tensions(RIG, pose, method="min")
    assume(bool(res.feasible))
    lam_lo, lam_hi = res.interval
    prev = res.tensions + frac * (lam_hi - lam_lo) * res.null_vector  # feasible by construction
    got = S.tensions(RIG, pose, method="closest", previous=prev)
    assert got.feasible
    # the projection of a solution onto the solution line is itself: round-off only
    np.testing.assert_allclose(got.tensions, prev, rtol=0, atol=1e-9)


@SETTINGS
@given(poses, st.tuples(*[floats(0.0, 5.0)] * 4).map(np.array))
def test_closest_projects_an_infeasible_previous(pose, prev):
    res = S.tensions(RIG, pose, method="min")
    assume(bool(res.feasible))
    W = structure_matrix(RIG, pose)
    h, tp, lam_lo, lam_hi = reference4(W, RIG.weight, LO, HI)
    got = S.tensions(RIG, pose, method="closest", previous=prev)
    # nearest point of the feasible segment: lam = clip(h . (prev - tp)) (h is a unit vector)
    lam = np.clip(h @ (prev - tp), lam_lo, lam_hi)
    np.testing.assert_allclose(got.tensions, tp + lam * h, rtol=0, atol=1e-9)  # round-off
    assert_equilibrium_within_bounds(W, got.tensions, RIG.weight, LO, HI)


# --------------------------------------------------------------------------------------------
# which cable is slack (docs/paper-notes.md §3)
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(floats(0.12, 0.29), floats(0.05, 0.65))
def test_left_half_slackens_cable_4(x, y):
    res = S.tensions(RIG, [x, y, 0.0])
    assert res.feasible
    assert res.slack_cables == [4]


@SETTINGS
@given(floats(0.31, 0.48), floats(0.05, 0.65))
def test_right_half_slackens_cable_3(x, y):
    res = S.tensions(RIG, [x, y, 0.0])
    assert res.feasible
    assert res.slack_cables == [3]


def test_centre_line_slackens_both_lower_cables():
    res = S.tensions(RIG, [0.3, 0.35, 0.0])
    assert res.slack_cables == [3, 4]
    # symmetric: the upper cables share the weight equally (a few ulps of 0.6 N)
    np.testing.assert_allclose(res.tensions[0], res.tensions[1], rtol=0, atol=1e-14)


def test_batch_slack_cables():
    res = S.tensions(RIG, [[0.2, 0.35, 0.0], [0.4, 0.35, 0.0]])
    assert res.slack_cables == [[4], [3]]
    assert res.why == ["feasible", "feasible"]


# --------------------------------------------------------------------------------------------
# wrench closure and the paper's test-2 end pose (docs/paper-notes.md §5)
# --------------------------------------------------------------------------------------------


def test_test2_end_pose_feasible_but_not_wrench_closure():
    pose = [0.50, 0.30, np.deg2rad(45.0)]
    res = S.tensions(RIG, pose)
    assert bool(res.feasible)
    assert not bool(res.wrench_closure)
    assert not bool(S.wrench_closure(RIG, pose))
    # independently: the SVD null vector has components of both signs there
    h = np.linalg.svd(structure_matrix(RIG, pose))[2][-1]
    assert h.min() < 0 < h.max()
    assert_equilibrium_within_bounds(structure_matrix(RIG, pose), res.tensions, RIG.weight,
                                     LO, HI)


def test_centre_is_in_wrench_closure():
    assert bool(S.wrench_closure(RIG, [0.3, 0.35, 0.1]))


# --------------------------------------------------------------------------------------------
# margin against brute force
# --------------------------------------------------------------------------------------------


def _brute_margin(W, w, lo, hi):
    """max over lam of min_i min(t_i - lo_i, hi_i - t_i), t = tp + lam h, on grids."""
    h = np.linalg.svd(W)[2][-1]
    tp = np.linalg.lstsq(W, -w, rcond=None)[0]

    def g(lam):
        t = tp + lam[:, None] * h
        return np.min(np.minimum(t - lo, hi - t), axis=1)

    # the maximum of this concave piecewise-linear function is a crossing of two of its
    # lines, which lies within the largest |breakpoint| (bound - tp_i) / h_i
    R = np.max(np.abs(np.concatenate([(lo - tp) / h, (hi - tp) / h]))) * 1.01
    coarse = np.linspace(-R, R, 200_001)
    k = int(np.argmax(g(coarse)))
    step = coarse[1] - coarse[0]
    # concave: the true maximiser lies within one coarse step of the coarse maximiser
    fine = np.linspace(coarse[k] - step, coarse[k] + step, 200_001)
    return float(np.max(g(fine))), fine[1] - fine[0], float(np.max(np.abs(h)))


@settings(max_examples=40, deadline=None)
@given(poses, st.one_of(st.just(80.0), floats(0.2, 3.0)))
def test_margin_equals_brute_force_maximum(pose, t_max):
    hi = np.full(4, t_max)
    res = S.tensions(RIG, pose, t_max=hi)
    W = structure_matrix(RIG, pose)
    best, dlam, hmax = _brute_margin(W, RIG.weight, LO, hi)
    # the grid misses the peak by at most half a fine step times the steepest slope |h_i|;
    # plus round-off of tensions below 100 N
    tol = 0.5 * dlam * hmax + 1e-12
    assert best <= float(res.margin) + 1e-12
    np.testing.assert_allclose(float(res.margin), best, rtol=0, atol=tol)
    # the sign of the margin is the feasibility (away from the boundary)
    if abs(float(res.margin)) > 1e-9:
        assert bool(res.feasible) == (float(res.margin) > 0)


# --------------------------------------------------------------------------------------------
# infeasible results say why
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        pytest.param({"wrench": [0.0, 1000.0, 0.0]}, 1, id="huge-upward-force"),
        pytest.param({"wrench": [500.0, 0.0, 0.0]}, 1, id="huge-sideways-force"),
        pytest.param({"t_max": 0.1}, 1, id="tight-t-max"),
        pytest.param({"t_min": 79.0, "t_max": 80.0, "wrench": [0.0, -50.0, 0.0]}, 1,
                     id="narrow-band"),
    ],
)
def test_infeasible_results_say_why(kwargs, reason):
    res = S.tensions(RIG, [0.3, 0.35, 0.0], **kwargs)
    assert not bool(res.feasible)
    assert int(res.reason) == reason
    assert res.why == S.REASONS[reason] and res.why != "feasible"
    assert float(res.margin) < 0
    assert not res.slack.any()
    assert np.all(np.isfinite(res.tensions))  # the least-violating choice is still given


def test_infeasible_batch_reasons():
    res = S.tensions(RIG, [[0.3, 0.35, 0.0], [0.3, 0.35, 0.0]],
                     wrench=[[0.0, -0.981, 0.0], [0.0, 1000.0, 0.0]])
    assert res.feasible.tolist() == [True, False]
    assert res.why == [S.REASONS[0], S.REASONS[1]]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        pytest.param({"method": "max"}, r"method: must be one of min, mid, closest",
                     id="unknown-method"),
        pytest.param({"method": "closest"}, r"previous: method 'closest' needs",
                     id="closest-without-previous"),
        pytest.param({"t_min": 5.0, "t_max": 5.0}, r"t_min/t_max", id="empty-bounds"),
        pytest.param({"t_min": np.nan}, r"t_min/t_max", id="nan-bound"),
        pytest.param({"wrench": [0.0, 1.0]}, r"wrench: expected shape", id="bad-wrench"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        S.tensions(RIG, [0.3, 0.35, 0.0], **kwargs)


@pytest.mark.parametrize("pose", [[0.3, 0.35], 0.3, np.zeros((2, 4))], ids=["2", "0d", "2x4"])
def test_bad_pose_shape(pose):
    with pytest.raises(InputError, match=r"pose: expected shape"):
        S.tensions(RIG, pose)


# --------------------------------------------------------------------------------------------
# n = 5 (LP/QP path) and n = 3 (unique solution)
# --------------------------------------------------------------------------------------------

POSES_5 = [[0.2, 0.3, 0.1], [0.4, 0.5, -0.2], [0.3, 0.35, 0.0], [0.15, 0.55, 0.1],
           [0.5, 0.3, np.pi / 4], [0.45, 0.1, -0.4]]


@pytest.mark.parametrize("method", ["min", "mid", "closest"])
def test_five_cables_qp_path(method):
    P = np.array(POSES_5)
    prev = np.full((len(P), 5), 1.0) if method == "closest" else None
    res = S.tensions(RIG5, P, method=method, previous=prev)
    assert res.tensions.shape == (len(P), 5)
    assert res.feasible.all()
    W = structure_matrix(RIG5, P)
    for k in range(len(P)):
        assert_equilibrium_within_bounds(W[k], res.tensions[k], RIG5.weight, RIG5.t_min,
                                         RIG5.t_max)
    assert np.all(np.isnan(res.null_vector)) and np.all(np.isnan(res.interval))


def test_five_cables_min_total_and_margin():
    P = np.array(POSES_5)
    res_min = S.tensions(RIG5, P, method="min")
    res_mid = S.tensions(RIG5, P, method="mid")
    assert np.all(res_min.tensions.sum(-1) <= res_mid.tensions.sum(-1) + 1e-9)
    # 'mid' is the max-margin solution: its distance to the bounds equals the margin
    d = np.min(np.minimum(res_mid.tensions - RIG5.t_min, RIG5.t_max - res_mid.tensions), -1)
    np.testing.assert_allclose(d, res_mid.margin, rtol=0, atol=1e-7)  # HiGHS tolerance
    # the centre pose is in wrench closure with the fifth cable too; test 2's end pose is not
    assert res_min.wrench_closure[2] and not res_min.wrench_closure[4]


@settings(max_examples=15, deadline=None)
@given(poses)
def test_fifth_cable_never_loses_feasibility(pose):
    # with t_min = 0 the fifth cable may carry nothing, so every n = 4 solution is one for n = 5
    if S.tensions(RIG, pose).feasible:
        res = S.tensions(RIG5, pose)
        assert res.feasible
        assert_equilibrium_within_bounds(structure_matrix(RIG5, pose), res.tensions,
                                         RIG5.weight, RIG5.t_min, RIG5.t_max)


def test_five_cables_infeasible():
    res = S.tensions(RIG5, [0.3, 0.35, 0.0], wrench=[0.0, 2000.0, 0.0])
    assert not bool(res.feasible)
    assert int(res.reason) != 0 and res.why != "feasible"


@pytest.mark.parametrize("pose", [[0.3, 0.35, 0.0], [0.2, 0.3, 0.1], [0.4, 0.5, -0.2]])
def test_three_cables_unique_solution(pose):
    W = structure_matrix(RIG3, pose)
    t_exact = np.linalg.solve(W, -RIG3.weight)
    results = [S.tensions(RIG3, pose, method=m, previous=np.ones(3))
               for m in ("min", "mid", "closest")]
    for res in results:
        # one 3x3 solve each, different LAPACK paths: round-off of ~1 N
        np.testing.assert_allclose(res.tensions, t_exact, rtol=0, atol=1e-12)
        np.testing.assert_allclose(W @ res.tensions + RIG3.weight, 0.0, rtol=0, atol=EQ_TOL)
        assert not bool(res.wrench_closure)  # three cables never close a planar wrench
        assert bool(res.feasible) == bool(np.all(t_exact >= -S.TENSION_TOL))
    if not results[0].feasible:
        assert int(results[0].reason) == 2  # a cable would have to push


def test_three_cables_reports_a_pushing_cable():
    res = S.tensions(RIG3, [0.4, 0.5, -0.2])
    assert not res.feasible and int(res.reason) == 2
    assert res.margin < 0
