"""The compiled tension distribution for any number of cables (model/tension_lp.py) against
the scipy (HiGHS) programs it replaces, on random rigs of 4 to 10 cables and random poses;
degenerate cases (rank-deficient W, ties, a single feasible point, infeasible poses, fixed
cables); the n = 4 exact kernel beside it; the closed loop specialised per cable count and
loaded from numba's cache in a fresh process."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from cablescaffold import statics as S
from cablescaffold.model.kinematics import structure_matrix
from cablescaffold.model.rig import load_rig, rig_from_dict, rig_to_dict
from cablescaffold.model.workspace import check_motion, evaluate_poses

PAPER = load_rig("paper")
# Margins and minimum-tension objectives: HiGHS returns a vertex recomputed from its basis,
# as does the kernel; both are round-off (~1e-13 N for tensions below 1e2 N) from the exact
# value. 1e-9 relative, with 1e-9 N as the floor for values near zero (no relative scale).
REL = 1e-9
FLOOR = 1e-9
EQ_TOL = 1e-9  # N: W t + w residual allowed
# Poses whose HiGHS margin is this close to the feasibility threshold (-TENSION_TOL) are not
# compared on the verdict: HiGHS's own feasibility tolerance is 1e-7.
VERDICT_BAND = 1e-7


def close(a, b):
    return abs(a - b) <= REL * max(abs(a), abs(b)) + FLOOR


def rig_with_cables(n: int):
    """The paper rig with ``n`` cables (4 to 10): the four corner cords, then mid-side and
    upper anchors with attachments on the platform's edges (benchmarks/bench_cables.py has
    the same helper)."""
    d = copy.deepcopy(rig_to_dict(PAPER))
    w, h = d["frame"]["width"], d["frame"]["height"]
    extra_a = [[0.0, h / 2], [w, h / 2], [w / 2, h], [w / 2, 0.0], [0.0, 0.85 * h],
               [w, 0.85 * h]]
    extra_c = [[-0.079, 0.0], [0.079, 0.0], [0.0, 0.014], [0.0, -0.014], [-0.05, 0.014],
               [0.05, 0.014]]
    d["cables"]["anchors"] = [list(v) for v in d["cables"]["anchors"]] + extra_a[:n - 4]
    d["cables"]["attachments"] = [list(v) for v in d["cables"]["attachments"]] + extra_c[:n - 4]
    d["name"] = f"paper-{n}"
    return rig_from_dict(d)


def random_rig(n: int, rng):
    """A rig-like namespace (what statics reads) with ``n`` anchors spread over the frame's
    border and attachments on the platform's rectangle, t in [0, 80] N."""
    perim = np.sort(rng.uniform(0.0, 2.6, n))  # along the border of the 0.6 x 0.7 frame
    anchors = np.empty((n, 2))
    for i, u in enumerate(perim):
        if u < 0.6:
            anchors[i] = (u, 0.0)
        elif u < 1.3:
            anchors[i] = (0.6, u - 0.6)
        elif u < 1.9:
            anchors[i] = (1.9 - u, 0.7)
        else:
            anchors[i] = (0.0, 2.6 - u)
    attach = np.column_stack([rng.uniform(-0.079, 0.079, n), rng.uniform(-0.014, 0.014, n)])
    return namespace_rig(anchors, attach)


def namespace_rig(anchors, attachments, t_min=0.0, t_max=80.0):
    n = len(anchors)
    return SimpleNamespace(n=n, anchors=np.ascontiguousarray(anchors, float),
                           attachments=np.ascontiguousarray(attachments, float),
                           t_min=np.full(n, float(t_min)), t_max=np.full(n, float(t_max)),
                           tension_limit=np.full(n, float(t_max)), sagging=False,
                           weight=PAPER.weight.copy())


def highs(rig, poses, wrenches, method="min", previous=None, lo=None, hi=None):
    lo = rig.t_min if lo is None else lo
    hi = rig.t_max if hi is None else hi
    W = structure_matrix(rig, poses)
    return S._tensions_highs(W, np.broadcast_to(wrenches, (*W.shape[:-2], 3)), lo, hi, method,
                             previous)


def assert_balanced_within_bounds(rig, poses, res, wrenches):
    W = structure_matrix(rig, poses)
    T = res.tensions
    f = np.asarray(res.feasible)
    resid = np.einsum("...ij,...j->...i", W, T) + wrenches
    assert np.all(np.abs(resid[f]) <= EQ_TOL)
    assert np.all(T[f] >= rig.t_min) and np.all(T[f] <= rig.t_max)


def random_case(n, seed, count=8):
    rng = np.random.default_rng(seed)
    rig = random_rig(n, rng)
    poses = np.column_stack([rng.uniform(0.15, 0.45, count), rng.uniform(0.15, 0.55, count),
                             rng.uniform(-0.3, 0.3, count)])
    # gravity plus an extra wrench of up to a few newtons, tens of N mm
    wr = PAPER.weight + rng.normal(0.0, 1.0, (count, 3)) * np.array([3.0, 3.0, 0.05])
    return rig, poses, wr


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(4, 10), seed=st.integers(0, 2**32 - 1))
def test_against_highs_on_random_rigs(n, seed):
    rig, poses, wr = random_case(n, seed)
    res = S._tensions_any(rig, poses, wr, rig.t_min, rig.t_max, "min", None)
    ref = highs(rig, poses, wr)
    for k in range(len(poses)):
        assert int(res.reason[k]) in S.REASONS
        if int(ref.reason[k]) == 4:
            assert int(res.reason[k]) == 4
            continue
        assert close(res.margin[k], ref.margin[k]), (k, res.margin[k], ref.margin[k])
        if abs(ref.margin[k] + S.TENSION_TOL) > VERDICT_BAND:
            assert bool(res.feasible[k]) == bool(ref.feasible[k])
        assert bool(res.wrench_closure[k]) == bool(ref.wrench_closure[k])
        if res.feasible[k] and ref.feasible[k]:
            assert close(res.tensions[k].sum(), ref.tensions[k].sum())
    assert_balanced_within_bounds(rig, poses, res, wr)
    # the slack cables come from the one threshold, as for every n
    np.testing.assert_array_equal(
        res.slack, res.feasible[:, None] & S.at_lower_bound(res.tensions, rig.t_min,
                                                            rig.t_max))


@settings(max_examples=15, deadline=None)
@given(n=st.integers(5, 8), seed=st.integers(0, 2**32 - 1))
def test_closest_is_the_projection(n, seed):
    """Closest to a previous solution: feasible, balanced, and no farther from the target
    than SLSQP's answer (an approximate method: 1e-6 N^2 of slack on the objective)."""
    rig, poses, wr = random_case(n, seed, count=4)
    rng = np.random.default_rng(seed + 1)
    prev = rng.uniform(0.0, 60.0, (len(poses), n))
    res = S._tensions_any(rig, poses, wr, rig.t_min, rig.t_max, "closest", prev)
    assert_balanced_within_bounds(rig, poses, res, wr)
    W = structure_matrix(rig, poses)
    for k in np.flatnonzero(res.feasible):
        ours = 0.5 * np.sum((res.tensions[k] - prev[k]) ** 2)
        cons = [{"type": "eq", "fun": lambda t, k=k: W[k] @ t + wr[k], "jac": lambda t, k=k: W[k]}]
        r = minimize(lambda t, k=k: 0.5 * np.sum((t - prev[k]) ** 2), res.tensions[k],
                     jac=lambda t, k=k: t - prev[k], bounds=list(zip(rig.t_min, rig.t_max,
                                                                     strict=True)),
                     constraints=cons, method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        assert ours <= r.fun + 1e-6 * max(1.0, r.fun)


@pytest.mark.parametrize("n", [5, 6, 8], ids=["n5", "n6", "n8"])
def test_closest_keeps_a_feasible_previous(n):
    rig = rig_with_cables(n)
    pose = np.array([0.3, 0.35, 0.0])
    prev = S.tensions(rig, pose, method="mid").tensions
    res = S.tensions(rig, pose, method="closest", previous=prev)
    np.testing.assert_allclose(res.tensions, prev, rtol=0, atol=1e-9)  # round-off of t_p + N lam


@pytest.mark.parametrize("n", [5, 6, 8, 10], ids=["n5", "n6", "n8", "n10"])
@pytest.mark.parametrize("method", ["min", "mid", "closest"])
def test_methods_on_extended_paper_rigs(n, method):
    rig = rig_with_cables(n)
    rng = np.random.default_rng(n)
    poses = np.column_stack([rng.uniform(0.15, 0.45, 30), rng.uniform(0.15, 0.55, 30),
                             rng.uniform(-0.3, 0.3, 30)])
    prev = rng.uniform(0.0, 20.0, (30, n))
    res = S.tensions(rig, poses, method=method, previous=prev)
    ref = highs(rig, poses, rig.weight)
    assert res.feasible.all() and ref.feasible.all()
    assert all(close(a, b) for a, b in zip(res.margin, ref.margin, strict=True))
    np.testing.assert_array_equal(res.wrench_closure, ref.wrench_closure)
    assert_balanced_within_bounds(rig, poses, res, rig.weight)
    if method == "mid":  # the max-margin solution: its distance to the bounds is the margin
        d = np.min(np.minimum(res.tensions - rig.t_min, rig.t_max - res.tensions), -1)
        np.testing.assert_allclose(d, res.margin, rtol=0, atol=1e-9)
    if method == "min":
        assert all(close(a, b) for a, b in zip(res.tensions.sum(-1), ref.tensions.sum(-1),
                                               strict=True))


def test_batch_order_does_not_change_the_answers():
    """Warm starts along a batch: the same margins and objectives as pose by pose."""
    rig = rig_with_cables(8)
    s = np.linspace(0.0, 1.0, 200)
    poses = np.column_stack([0.1 + 0.2 * s, 0.1 + 0.5 * s, 0.2 * np.sin(6 * s)])
    res = S.tensions(rig, poses)
    one = [S.tensions(rig, p) for p in poses[::17]]
    for k, r in zip(range(0, 200, 17), one, strict=True):
        assert close(res.margin[k], r.margin) and close(res.tensions[k].sum(), r.tensions.sum())
        assert bool(res.wrench_closure[k]) == bool(r.wrench_closure)


def test_general_kernel_matches_the_exact_n4_kernel():
    """n = 4 keeps its exact kernel; the general one agrees with it on margins, objectives,
    feasibility and closure."""
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(0.12, 0.48, 400), rng.uniform(0.05, 0.65, 400),
                             rng.uniform(-0.5, 0.5, 400)])
    exact = S.tensions(PAPER, poses)
    general = S._tensions_any(PAPER, poses, np.broadcast_to(PAPER.weight, poses.shape),
                              PAPER.t_min, PAPER.t_max, "min", None)
    np.testing.assert_array_equal(exact.feasible, general.feasible)
    np.testing.assert_array_equal(exact.wrench_closure, general.wrench_closure)
    np.testing.assert_allclose(general.margin, exact.margin, rtol=REL, atol=FLOOR)
    f = exact.feasible
    np.testing.assert_allclose(general.tensions[f].sum(-1), exact.tensions[f].sum(-1),
                               rtol=REL, atol=FLOOR)
    assert np.all(np.isnan(exact.interval).sum() == 0)  # n = 4 still reports its interval


# --------------------------------------------------------------------------------------------
# degenerate cases: no exception, a clear reason
# --------------------------------------------------------------------------------------------

def test_rank_deficient_structure_matrix():
    # a point platform (every attachment at the centre): no moment, W has rank 2
    anchors = [[0.0, 0.7], [0.6, 0.7], [0.0, 0.0], [0.6, 0.0], [0.3, 0.7]]
    rig = namespace_rig(anchors, np.zeros((5, 2)))
    res = S.tensions(rig, [0.3, 0.35, 0.0], wrench=PAPER.weight)
    assert not res.feasible and int(res.reason) == 4 and "singular" in res.why
    assert np.all(np.isnan(res.tensions)) and res.margin == -np.inf
    assert not res.wrench_closure


def test_ties_between_doubled_cables():
    # a doubled corner cable (same anchor, same attachment): the split between the two is
    # arbitrary, margin and objective are not
    anchors = PAPER.anchors.tolist() + [PAPER.anchors[0].tolist()]
    attach = PAPER.attachments.tolist() + [PAPER.attachments[0].tolist()]
    rig = namespace_rig(anchors, attach)
    poses = np.array([[0.3, 0.35, 0.0], [0.2, 0.3, 0.1], [0.4, 0.5, -0.2]])
    for method in ("min", "mid", "closest"):
        res = S.tensions(rig, poses, wrench=PAPER.weight, method=method,
                         previous=np.full((3, 5), 3.0))
        ref = highs(rig, poses, PAPER.weight)
        assert res.feasible.all()
        assert all(close(a, b) for a, b in zip(res.margin, ref.margin, strict=True))
        assert_balanced_within_bounds(rig, poses, res, PAPER.weight)
        if method == "min":
            np.testing.assert_allclose(res.tensions.sum(-1), ref.tensions.sum(-1), rtol=REL,
                                       atol=FLOOR)


@pytest.mark.parametrize("n", [4, 5, 7], ids=["n4", "n5", "n7"])
def test_a_single_feasible_point(n):
    """Every anchor above the platform (a suspended rig): no non-negative null-space vector,
    so with the wrench -W t_min the one feasible solution is t = t_min, margin 0."""
    anchors = np.column_stack([np.linspace(0.0, 0.6, n), np.full(n, 0.7)])
    attach = np.column_stack([np.linspace(-0.07, 0.07, n), np.full(n, 0.014)])
    rig = namespace_rig(anchors, attach, t_min=2.0)
    pose = np.array([0.3, 0.3, 0.05])
    W = structure_matrix(rig, pose)
    w = -W @ rig.t_min
    res = S.tensions(rig, pose, wrench=w, t_min=2.0)
    assert bool(res.feasible) and int(res.reason) == 0
    assert abs(float(res.margin)) <= 1e-9  # the feasible set is one point
    np.testing.assert_allclose(res.tensions, rig.t_min, rtol=0, atol=1e-9)
    assert not bool(res.wrench_closure)
    assert res.slack.all()  # every cable at its lower bound
    # a little less weight to hold (cables can only pull up) and no solution at all
    res2 = S.tensions(rig, pose, wrench=w - [0.0, -1.0, 0.0], t_min=2.0)
    assert not bool(res2.feasible) and res2.margin < 0 and int(res2.reason) != 0


@pytest.mark.parametrize("n", [5, 6, 8], ids=["n5", "n6", "n8"])
def test_infeasible_poses_say_why(n):
    rig = rig_with_cables(n)
    res = S.tensions(rig, [[0.3, 0.35, 0.0], [0.3, 0.35, 0.0]],
                     wrench=[[0.0, 2000.0, 0.0], [0.0, -5000.0, 0.0]])
    ref = highs(rig, np.array([[0.3, 0.35, 0.0]] * 2),
                np.array([[0.0, 2000.0, 0.0], [0.0, -5000.0, 0.0]]))
    assert not res.feasible.any()
    assert list(res.reason) == [1, 1] and res.why[0].startswith("empty interval")
    assert all(close(a, b) for a, b in zip(res.margin, ref.margin, strict=True))
    assert np.all(np.isfinite(res.tensions))  # the least-violating (max-margin) choice
    assert not res.slack.any()


@pytest.mark.parametrize(("moment", "reason"), [(0.05, 2), (-10.0, 3)],
                         ids=["fixed-cable-below", "fixed-cable-above"])
def test_a_cable_fixed_by_the_statics(moment, reason):
    # four cables through the platform centre carry no moment: the fifth's tension is fixed by
    # the moment alone (t5 = -m / moment arm), as a cable with h_i = 0 for n = 4
    anchors = [[0.0, 0.7], [0.6, 0.7], [0.0, 0.0], [0.6, 0.0], [0.3, 0.7]]
    attach = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.07, 0.0]]
    rig = namespace_rig(anchors, attach)  # (a Rig refuses shared attachment points)
    res = S.tensions(rig, [0.3, 0.35, 0.0], wrench=[0.0, -1.0, moment])
    assert not res.feasible and int(res.reason) == reason
    assert not res.wrench_closure


def test_non_finite_pose_gives_a_reason():
    rig = rig_with_cables(6)
    res = S.tensions(rig, [[np.nan, 0.3, 0.0], [0.3, 0.35, 0.0]])
    assert list(res.feasible) == [False, True]
    assert int(res.reason[0]) in (4, 5) and np.all(np.isnan(res.tensions[0]))


# --------------------------------------------------------------------------------------------
# the workspace check and the closed loop for any n
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [5, 8], ids=["n5", "n8"])
def test_motion_check_agrees_with_the_full_distribution(n):
    rig = rig_with_cables(n)
    s = np.linspace(0.0, 1.0, 300)
    poses = np.column_stack([0.05 + 0.5 * s, 0.1 + 0.5 * s, 0.3 * np.sin(4 * s)])
    quick = evaluate_poses(rig, poses, details=False)
    full = evaluate_poses(rig, poses)
    np.testing.assert_array_equal(quick.feasible, full.feasible)
    np.testing.assert_array_equal(quick.wrench_closure, full.wrench_closure)
    np.testing.assert_array_equal(quick.reason, full.reason)
    np.testing.assert_allclose(quick.margin, full.margin, rtol=REL, atol=FLOOR)
    verdict = check_motion(rig, s, poses)
    assert verdict.min_margin == pytest.approx(float(np.min(full.margin)), rel=REL, abs=FLOOR)


COLD = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {here!r})
    import cablescaffold as cs
    from cablescaffold.packs import STATE
    from cablescaffold.sim import loop
    from cablescaffold.sim.scenario import load_scenario
    from test_tensions_any_n import rig_with_cables
    out = {{}}
    for n in (5, 8):
        sc = load_scenario("paper-sim").with_(rig=rig_with_cables(n), duration=0.5)
        res = cs.simulate(sc)
        st = loop.run_for(STATE.size(n)).stats
        out[n] = [sum(st.cache_hits.values()), sum(st.cache_misses.values()),
                  res.metrics["rms_error"]["l1"]]
    print(json.dumps(out))
""")


def test_closed_loop_per_cable_count_loads_from_the_cache():
    """A 5- and an 8-cable run each have their own specialised loop, and a fresh process
    loads both from numba's cache (the first process may compile them)."""
    from pathlib import Path

    code = COLD.format(here=str(Path(__file__).resolve().parent))
    runs = [json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                      text=True, check=True).stdout) for _ in range(2)]
    for n in ("5", "8"):
        hits, misses, rms = runs[1][n]
        assert hits >= 1 and misses == 0, runs
        assert rms == runs[0][n][2]  # the same run either way


@pytest.mark.parametrize("n", [5, 8], ids=["n5", "n8"])
def test_specialised_loop_matches_the_generic_loop(n):
    import cablescaffold as cs
    from cablescaffold.packs import STATE
    from cablescaffold.sim import loop
    from cablescaffold.sim.scenario import load_scenario

    sc = load_scenario("paper-sim").with_(rig=rig_with_cables(n), duration=0.3)
    res = cs.simulate(sc)
    key = (STATE.size(n), False)  # straight cables: the loop without the catenary's branch
    assert key in loop._RUNS
    generic = loop._make_run(0, loop._STAMP)
    spec = loop.run_for(STATE.size(n))
    assert generic is not spec
    # same arithmetic: the pose logs agree exactly with those of the specialised loop
    original = loop._RUNS[key]
    loop._RUNS[key] = generic
    try:
        again = cs.simulate(sc)
    finally:
        loop._RUNS[key] = original
    np.testing.assert_array_equal(res.pose, again.pose)


# --------------------------------------------------------------------------------------------
# cold poses in tension space (the pair scan for margin and closure, the dual simplex for the
# minimum tension): every pose from scratch, against HiGHS
# --------------------------------------------------------------------------------------------

def cold_kernel(rig, poses, wrenches, method="min", lo=None, hi=None):
    from cablescaffold.model.kernels import METHOD_CODES
    from cablescaffold.model.tension_lp import tensions_batch

    lo = rig.t_min if lo is None else np.asarray(lo, float)
    hi = rig.t_max if hi is None else np.asarray(hi, float)
    N, n = len(poses), rig.n
    T = np.empty((N, n))
    out = SimpleNamespace(feasible=np.empty(N, bool), wrench_closure=np.empty(N, bool),
                          reason=np.empty(N, np.int64), margin=np.empty(N),
                          iters=np.empty(N, np.int64), tensions=T)
    tensions_batch(np.ascontiguousarray(poses, float),
                   np.ascontiguousarray(np.broadcast_to(wrenches, (N, 3)), float),
                   rig.anchors, rig.attachments, lo, hi, METHOD_CODES[method],
                   np.zeros((1, n)), True, False, T, out.feasible, out.wrench_closure,
                   out.reason, out.margin, out.iters)
    return out


def assert_matches_highs(rig, poses, wr, res, ref, lo, hi):
    for k in range(len(poses)):
        if int(ref.reason[k]) == 4:
            assert int(res.reason[k]) == 4
            continue
        assert close(res.margin[k], ref.margin[k]), (k, res.margin[k], ref.margin[k])
        if abs(ref.margin[k] + S.TENSION_TOL) > VERDICT_BAND:
            assert bool(res.feasible[k]) == bool(ref.feasible[k])
            assert int(res.reason[k]) == int(ref.reason[k])
        assert bool(res.wrench_closure[k]) == bool(ref.wrench_closure[k])
        if res.feasible[k] and ref.feasible[k]:
            assert close(res.tensions[k].sum(), ref.tensions[k].sum())
    f = res.feasible
    W = structure_matrix(rig, poses)
    resid = np.einsum("...ij,...j->...i", W, res.tensions) + wr
    assert np.all(np.abs(resid[f]) <= EQ_TOL)
    assert np.all(res.tensions[f] >= lo) and np.all(res.tensions[f] <= hi)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(5, 10), seed=st.integers(0, 2**32 - 1))
def test_cold_poses_against_highs(n, seed):
    rig, poses, wr = random_case(n, seed, count=12)
    res = cold_kernel(rig, poses, wr)
    ref = highs(rig, poses, wr)
    assert_matches_highs(rig, poses, wr, res, ref, rig.t_min, rig.t_max)
    mid = cold_kernel(rig, poses, wr, method="mid")
    np.testing.assert_array_equal(mid.margin, res.margin)
    d = np.min(np.minimum(mid.tensions - rig.t_min, rig.t_max - mid.tensions), -1)
    np.testing.assert_allclose(d, mid.margin, rtol=0, atol=1e-9)


@pytest.mark.parametrize("n", [5, 6, 8], ids=["n5", "n6", "n8"])
@pytest.mark.parametrize("width", [0.3, 1.0, 4.0])
def test_cold_poses_with_narrow_bounds(n, width):
    """Bounds a few newtons wide: margins near the half-width (a cable's other bound in the
    margin program), many infeasible poses, minimum tensions at upper bounds."""
    rig = rig_with_cables(n)
    rng = np.random.default_rng(17 * n)
    poses = np.column_stack([rng.uniform(0.12, 0.48, 40), rng.uniform(0.05, 0.65, 40),
                             rng.uniform(-0.5, 0.5, 40)])
    lo = np.full(n, 0.5)
    hi = lo + width
    wr = rig.weight * (1.0 + 3.0 * rng.uniform(size=(40, 1)))
    res = cold_kernel(rig, poses, wr, lo=lo, hi=hi)
    ref = highs(rig, poses, wr, lo=lo, hi=hi)
    assert_matches_highs(rig, poses, wr, res, ref, lo, hi)


def test_cold_and_warm_batches_agree_on_many_poses():
    """1e4 random poses on the 8-cable rig: from scratch and with warm starts, the same
    margins, verdicts and objectives."""
    rig = rig_with_cables(8)
    rng = np.random.default_rng(8)
    poses = np.column_stack([rng.uniform(0.12, 0.48, 10_000), rng.uniform(0.05, 0.65, 10_000),
                             rng.uniform(-0.5, 0.5, 10_000)])
    cold = cold_kernel(rig, poses, rig.weight)
    warm = S.tensions(rig, poses)
    np.testing.assert_array_equal(cold.feasible, warm.feasible)
    np.testing.assert_array_equal(cold.wrench_closure, warm.wrench_closure)
    np.testing.assert_allclose(cold.margin, warm.margin, rtol=REL, atol=FLOOR)
    f = cold.feasible
    np.testing.assert_allclose(cold.tensions[f].sum(-1), warm.tensions[f].sum(-1), rtol=REL,
                               atol=FLOOR)
    sub = slice(0, 10_000, 100)
    ref = highs(rig, poses[sub], rig.weight)
    assert_matches_highs(rig, poses[sub], rig.weight,
                         SimpleNamespace(**{k: getattr(cold, k)[sub] for k in
                                            ("feasible", "wrench_closure", "reason", "margin",
                                             "tensions")}),
                         ref, rig.t_min, rig.t_max)


@pytest.mark.parametrize("seed", [0, 3, 34])
def test_warm_margin_check_respects_the_other_bound(seed):
    """Unequal narrow bounds: a warm margin vertex whose cable at distance s from one bound
    would cross the other (s above its half-width) is refused, so the max-margin tensions
    keep their distance to the bounds equal to the margin, and the margin matches HiGHS."""
    rng = np.random.default_rng(seed)
    n = 5 + seed % 2
    rig = random_rig(n, rng)
    lo = rng.uniform(0.0, 2.0, n)
    rig.t_min, rig.t_max = lo, lo + rng.uniform(0.2, 6.0, n)
    rig.tension_limit = rig.t_max
    poses = np.column_stack([rng.uniform(0.1, 0.5, 2000), rng.uniform(0.05, 0.65, 2000),
                             rng.uniform(-0.6, 0.6, 2000)])
    res = S.tensions(rig, poses, method="mid")  # warm starts along the batch
    f = res.feasible
    d = np.min(np.minimum(res.tensions - rig.t_min, rig.t_max - res.tensions), -1)
    np.testing.assert_allclose(d[f], res.margin[f], rtol=0, atol=1e-9)
    sub = np.flatnonzero(f)[::40]
    ref = highs(rig, poses[sub], rig.weight)
    assert all(close(a, b) for a, b in zip(res.margin[sub], ref.margin, strict=True))
