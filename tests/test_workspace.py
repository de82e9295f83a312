"""Workspace maps and the refusal of motions that cannot be held."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from cablescaffold.cli import app
from cablescaffold.errors import InfeasibleMotionError, InputError
from cablescaffold.model.kinematics import platform_corners
from cablescaffold.model.rig import load_rig
from cablescaffold.model.statics import REASONS, tensions
from cablescaffold.model.workspace import (
    OUTSIDE_FRAME,
    check_poses,
    evaluate_poses,
    inside_frame,
    workspace_map,
)

RIG = load_rig("paper")
HB, HA = 0.158 / 2, 0.028 / 2  # half platform length and height, m
B, A = 0.60, 0.70


def test_map_shapes():
    m = workspace_map(RIG, resolution=(30, 20))
    assert m.x.shape == (30,) and m.y.shape == (20,)
    for grid in (m.feasible, m.wrench_closure, m.margin, m.slack, m.inside):
        assert grid.shape == (20, 30)
    assert m.thetas.shape == (1,)
    assert m.x[0] == 0.0 and m.x[-1] == B and m.y[0] == 0.0 and m.y[-1] == A
    d = m.to_dict()
    assert d["resolution"] == [30, 20] and d["rig"] == "paper"
    assert 0.0 < d["feasible_fraction"] < 1.0 and 0.0 < d["wrench_closure_fraction"] < 1.0
    assert m.feasible_fraction == float(np.mean(m.feasible))


def test_explicit_grid():
    m = workspace_map(RIG, x=[0.1, 0.2, 0.3], y=[0.2, 0.4])
    assert m.feasible.shape == (2, 3)
    assert m.feasible.all()


def test_theta0_map_centre_feasible_and_outside_frame_infeasible():
    m = workspace_map(RIG, resolution=121)
    X, Y = np.meshgrid(m.x, m.y)
    # independent geometry at theta = 0: the platform leaves the frame when its centre is
    # closer than half its size to a side (cells within 1e-9 m of the limit left out)
    out = (X < HB - 1e-9) | (X > B - HB + 1e-9) | (Y < HA - 1e-9) | (Y > A - HA + 1e-9)
    inside = (X > HB + 1e-9) & (X < B - HB - 1e-9) & (Y > HA + 1e-9) & (Y < A - HA - 1e-9)
    assert out.any() and inside.any()
    assert not m.inside[out].any() and not m.feasible[out].any()
    assert m.inside[inside].all()
    assert np.all(m.margin[out] == -np.inf)
    assert np.all(m.slack[out] == -1)
    # the centre and its surroundings are feasible
    centre = (np.abs(X - 0.3) <= 0.1) & (np.abs(Y - 0.35) <= 0.15)
    assert m.feasible[centre].all() and m.wrench_closure[centre].all()
    # slack cable (docs/paper-notes.md §3): 4 in the left half, 3 in the right half
    left = m.feasible & (X < 0.3 - 1e-9)
    right = m.feasible & (X > 0.3 + 1e-9)
    assert np.all(m.slack[left] == 4) and np.all(m.slack[right] == 3)


def test_map_agrees_with_pointwise_statics():
    m = workspace_map(RIG, resolution=25)
    X, Y = np.meshgrid(m.x, m.y)
    res = tensions(RIG, np.stack([X, Y, np.zeros_like(X)], -1))
    np.testing.assert_array_equal(m.feasible, m.inside & res.feasible)
    np.testing.assert_array_equal(m.wrench_closure, m.inside & res.wrench_closure)


def test_theta_range_is_a_subset_of_each_theta():
    rng = workspace_map(RIG, theta_range=(-0.3, 0.3), n_theta=5, resolution=61)
    np.testing.assert_allclose(rng.thetas, np.linspace(-0.3, 0.3, 5), rtol=0, atol=0)
    for th in rng.thetas:
        one = workspace_map(RIG, theta=th, resolution=61)
        assert not np.any(rng.feasible & ~one.feasible)
        assert not np.any(rng.wrench_closure & ~one.wrench_closure)
        assert np.all(rng.margin <= one.margin)
    assert rng.feasible.sum() < workspace_map(RIG, theta=0.0, resolution=61).feasible.sum()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        pytest.param({"resolution": 1}, r"resolution: need at least 2", id="resolution-1"),
        pytest.param({"resolution": (10, 1)}, r"resolution", id="resolution-10x1"),
        pytest.param({"theta_range": (0.3, -0.3)}, r"theta_range", id="reversed-range"),
        pytest.param({"theta_range": (0.0, 0.3), "n_theta": 0}, r"n_theta", id="n-theta-0"),
        pytest.param({"theta": float("nan")}, r"theta: must be finite", id="nan-theta"),
    ],
)
def test_map_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        workspace_map(RIG, **kwargs)


# --------------------------------------------------------------------------------------------
# poses along a motion
# --------------------------------------------------------------------------------------------


def _line(n=101):
    """From the centre to the right side of the frame in 1 s, theta = 0."""
    times = np.linspace(0.0, 1.0, n)
    poses = np.stack([0.3 + 0.3 * times, np.full(n, 0.35), np.zeros(n)], -1)
    return times, poses


def test_evaluate_poses_first_failure_is_where_the_platform_leaves():
    times, poses = _line()
    ev = evaluate_poses(RIG, poses)
    # independent: the right edge x + b/2 passes B = 0.6 m
    expected = int(np.flatnonzero(poses[:, 0] + HB > B)[0])
    assert ev.first_failure == expected
    assert ev.feasible[:expected].all() and not ev.feasible[expected]
    assert int(ev.reason[expected]) == OUTSIDE_FRAME
    assert ev.why(expected) == "the platform leaves the frame"
    assert not ev.ok
    assert ev.tensions.shape == (101, 4) and ev.slack.shape == (101, 4)


def test_check_poses_raises_at_the_first_failing_time_and_pose():
    times, poses = _line()
    k = int(np.flatnonzero(poses[:, 0] + HB > B)[0])
    with pytest.raises(InfeasibleMotionError) as info:
        check_poses(RIG, times, poses)
    err = info.value
    assert err.time == times[k]
    assert err.pose == tuple(poses[k])
    assert err.reason == "the platform leaves the frame"
    msg = str(err)
    assert f"t = {times[k]:.3f} s" in msg
    assert f"({poses[k, 0]:.4f} m, {poses[k, 1]:.4f} m, {poses[k, 2]:.4f} rad)" in msg
    assert "leaves the frame" in msg
    assert isinstance(err, InputError)


def test_check_poses_names_a_tension_failure():
    n = 50
    times = np.linspace(0.0, 2.0, n)
    poses = np.stack([np.full(n, 0.3), np.linspace(0.3, 0.4, n), np.zeros(n)], -1)
    wrenches = np.tile(RIG.weight, (n, 1))
    wrenches[17:, 1] = 1000.0  # from sample 17 on, a huge upward force
    with pytest.raises(InfeasibleMotionError, match=r"t = 0\.694 s") as info:
        check_poses(RIG, times, poses, wrenches)
    assert info.value.time == times[17]
    assert info.value.pose == tuple(poses[17])
    assert info.value.reason == REASONS[1]


def test_check_poses_returns_the_evaluation_when_all_feasible():
    times, poses = _line()
    ev = check_poses(RIG, times[:50], poses[:50])
    assert ev.ok and ev.first_failure is None


def test_evaluate_poses_bad_shape():
    with pytest.raises(InputError, match=r"poses: expected shape"):
        evaluate_poses(RIG, [0.3, 0.35])


def test_workspace_png_via_cli(tmp_path):
    out = tmp_path / "ws.png"
    result = CliRunner().invoke(app, ["workspace", "--out", str(out), "--resolution", "40"])
    assert result.exit_code == 0, result.output
    assert out.is_file() and out.stat().st_size > 1000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "statically feasible" in result.output


def test_inside_frame_is_every_corner_inside():
    """The rotated platform's extent gives the same answer as its four corners, on poses
    scattered over and past the frame at any angle (none within 1e-9 m of an edge, where the
    two roundings could differ)."""
    rng = np.random.default_rng(11)
    poses = np.stack([rng.uniform(-0.1, B + 0.1, 20000), rng.uniform(-0.1, A + 0.1, 20000),
                      rng.uniform(-np.pi, np.pi, 20000)], -1)
    c = platform_corners(RIG, poses)
    gap = np.min(np.abs(np.stack([c[..., 0], B - c[..., 0], c[..., 1], A - c[..., 1]])),
                 axis=(0, 2))
    poses = poses[gap > 1e-9]
    c = c[gap > 1e-9]
    by_corners = np.all((c[..., 0] >= 0) & (c[..., 0] <= B) & (c[..., 1] >= 0)
                        & (c[..., 1] <= A), axis=-1)
    got = inside_frame(RIG, poses)
    np.testing.assert_array_equal(got, by_corners)
    assert 0.2 < np.mean(got) < 0.9  # both answers well represented


def test_evaluation_without_details_is_the_same_verdict():
    """The motion check's lean path (no tensions kept) gives the full evaluation's verdict,
    margin and reasons pose for pose: feasible, infeasible, outside the frame, under gravity
    and under random wrenches (exactly: the same kernel)."""
    rng = np.random.default_rng(12)
    poses = np.stack([rng.uniform(-0.05, B + 0.05, 5000), rng.uniform(-0.05, A + 0.05, 5000),
                      rng.uniform(-1.0, 1.0, 5000)], -1)
    for w in (None, RIG.weight + rng.normal(0.0, 0.5, (5000, 3))):
        full = evaluate_poses(RIG, poses, w)
        lean = evaluate_poses(RIG, poses, w, details=False)
        assert lean.tensions is None and lean.slack is None
        for field in ("inside", "feasible", "wrench_closure", "margin", "reason"):
            np.testing.assert_array_equal(getattr(lean, field), getattr(full, field))
        assert 0.1 < np.mean(full.feasible) < 0.9
        assert len(set(full.reason.tolist())) >= 3
