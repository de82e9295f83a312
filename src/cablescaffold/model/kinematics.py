"""Kinematics of a planar cable robot: pure functions over arrays.

The paper's equations 1-12 generalised to ``n`` cables. A pose is ``(x, y, theta)`` (m, m, rad)
with shape ``(..., 3)``; per-cable results have shape ``(..., n)``. Every function broadcasts
over the leading axes.

For cable ``i`` with frame anchor ``a_i`` and platform attachment ``c_i`` (platform frame), the
attachment in the frame is ``p + R(theta) c_i`` and the cable vector, from attachment to anchor,
is ``d_i = a_i - p - R(theta) c_i``; the length is ``l_i = |d_i|`` and the unit vector
``u_i = d_i / l_i``. The structure matrix ``W`` has columns ``(u_i, (R c_i) x u_i)``: the wrench
on the platform per newton of tension, so ``W t + w_ext = 0`` at equilibrium, and the length
rates are ``dl/dt = -W^T (v_x, v_y, omega)``.

Pulley angles follow the project's sign convention: ``q`` grows when a cable is wound in,
``dq/dt = -(dl/dt) / r`` (the paper's eq 11 with ``omega = dq/dt``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KinematicsError
from .rig import Rig

__all__ = [
    "rotation",
    "attachment_points",
    "platform_corners",
    "inside_frame",
    "geometry",
    "cable_vectors",
    "cable_lengths",
    "unit_vectors",
    "structure_matrix",
    "length_rates",
    "lengths_and_rates",
    "length_accelerations",
    "pulley_angles",
    "pulley_rates",
    "pulley_accelerations",
    "forward",
    "forward_kinematics",
    "FKResult",
    "FK_TOLERANCE",
]

# Largest RMS length residual, m, at which a set of lengths counts as consistent with one pose.
# 1 um: two orders of magnitude below one encoder count of the paper's rig (19.6 um), far above
# the solver's convergence (about 1e-12 m).
FK_TOLERANCE = 1e-6
# Levenberg-Marquardt settings of the forward solver.
FK_MAX_ITER = 60
FK_DAMPING = 1e-9  # m^2, regularises J^T J near singular poses
FK_STEP_TOL = 1e-13  # m, stop when every step is below this


def _poses(poses) -> np.ndarray:
    p = np.asarray(poses, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise KinematicsError(f"poses: expected shape (..., 3) of (x, y, theta), got {p.shape}")
    return p


def rotation(theta) -> np.ndarray:
    """Rotation matrices ``R(theta)``.

    Parameters
    ----------
    theta : array_like, shape (...), rad

    Returns
    -------
    ndarray, shape (..., 2, 2)
    """
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th), np.sin(th)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _world_offsets_pm(points: np.ndarray, theta, out=None) -> tuple[np.ndarray, np.ndarray]:
    """``R(theta) c`` for platform points ``c`` (k, 2): x and y parts, each point-major
    ``(k, ...)`` (contiguous along the leading axes of ``theta``); into ``out`` (2, k, ...) if
    given. ``c x - s y`` and ``s x + c y``, computed in place (no temporaries but one)."""
    theta = np.asarray(theta)
    c = np.cos(theta)
    s = np.sin(theta)
    shape = (-1,) + (1,) * theta.ndim
    px, py = points[:, 0].reshape(shape), points[:, 1].reshape(shape)
    if out is None:
        out = np.empty((2, points.shape[0]) + theta.shape)
    ox, oy = out[0], out[1]
    tmp = np.multiply(s, py)
    np.multiply(c, px, out=ox)
    np.subtract(ox, tmp, out=ox)
    np.multiply(c, py, out=tmp)
    np.multiply(s, px, out=oy)
    np.add(oy, tmp, out=oy)
    return ox, oy


def _world_offsets(points: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R(theta) c`` for platform points ``c`` (k, 2): x and y parts, each (..., k).

    Computed point-major, ``(k, ...)``, and returned as ``(..., k)`` views: the arithmetic is
    the same, element by element, but numpy's inner loops then run over the long time axis
    instead of the k = 4 points (several times faster for time series), and every array
    derived from these offsets keeps that memory order.
    """
    ox, oy = _world_offsets_pm(points, theta)
    return np.moveaxis(ox, 0, -1), np.moveaxis(oy, 0, -1)


def _frame_points(p: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``p + R(theta) c`` for platform points ``c`` (k, 2) at poses ``p`` (..., 3): (..., k, 2).

    Built coordinate- and point-major, ``(2, k, ...)``, and returned as a ``(..., k, 2)``
    view (same numbers as stacking ``(..., k)`` parts, without the slow short inner axes).
    """
    out = np.empty((2, points.shape[0]) + p.shape[:-1])
    ox, oy = _world_offsets_pm(points, p[..., 2], out)
    np.add(p[..., 0], ox, out=ox)
    np.add(p[..., 1], oy, out=oy)
    return np.moveaxis(out, (0, 1), (-1, -2))


def attachment_points(rig: Rig, poses) -> np.ndarray:
    """Attachment points of the cables in the frame.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., n, 2), m
    """
    return _frame_points(_poses(poses), rig.attachments)


def platform_corners(rig: Rig, poses) -> np.ndarray:
    """Corners of the rectangular platform in the frame, counter-clockwise from lower left.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., 4, 2), m
    """
    p = _poses(poses)
    hb, ha = rig.platform_width / 2, rig.platform_height / 2
    local = np.array([[-hb, -ha], [hb, -ha], [hb, ha], [-hb, ha]])
    return _frame_points(p, local)


def inside_frame(rig: Rig, poses, tol: float = 1e-12) -> np.ndarray:
    """Whether the whole platform (every corner) lies inside the frame at each pose.

    The rotated rectangle reaches ``|cos| b/2 + |sin| a/2`` to either side of its centre in
    x and ``|sin| b/2 + |cos| a/2`` in y (b, a: platform width, height), so its four corners
    are inside exactly when that box is (as :func:`platform_corners` would show, with four
    times the work).

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)
    tol : float, m
        Slack allowed at the frame's edges.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    p = np.asarray(poses, float)
    x, y, th = p[..., 0], p[..., 1], p[..., 2]
    c = np.abs(np.cos(th))
    s = np.abs(np.sin(th))
    hb, ha = rig.platform_width / 2, rig.platform_height / 2
    ex = c * hb + s * ha
    ey = s * hb + c * ha
    return ((x - ex >= -tol) & (x + ex <= rig.frame_width + tol)
            & (y - ey >= -tol) & (y + ey <= rig.frame_height + tol))


def geometry(anchors, attachments, poses) -> tuple[np.ndarray, ...]:
    """The cable geometry over arrays: the one array form (the compiled per-pose form is
    :func:`cablescaffold.model.kernels.cable_geometry`, the same formulas).

    Parameters
    ----------
    anchors, attachments : ndarray, shape (k, 2), m
        Frame anchors and platform attachments of ``k`` cables (all of a rig, or a subset).
    poses : ndarray, shape (..., 3), (m, m, rad)

    Returns
    -------
    dx, dy : ndarray, shape (..., k), m
        Cable vectors, attachment to anchor.
    ox, oy : ndarray, shape (..., k), m
        Attachment offsets ``R(theta) c`` in the frame.
    """
    p = np.asarray(poses, float)
    ox, oy = _world_offsets(attachments, p[..., 2])
    dx = anchors[:, 0] - (p[..., 0, None] + ox)
    dy = anchors[:, 1] - (p[..., 1, None] + oy)
    return dx, dy, ox, oy


def _vectors(rig: Rig, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cable vectors (dx, dy) and world attachment offsets (ox, oy), each (..., n)."""
    return geometry(rig.anchors, rig.attachments, p)


def cable_vectors(rig: Rig, poses) -> np.ndarray:
    """Vectors from each attachment point to its anchor.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., n, 2), m
    """
    dx, dy, _, _ = _vectors(rig, _poses(poses))
    return np.stack([dx, dy], -1)


def cable_lengths(rig: Rig, poses) -> np.ndarray:
    """Geometric cable lengths, anchor to attachment (inverse kinematics).

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., n), m

    Examples
    --------
    >>> from cablescaffold import load_rig
    >>> rig = load_rig("paper")
    >>> round(float(cable_lengths(rig, [0.10, 0.10, 0.0])[0]), 3)  # the paper's Fig 6c start
    0.587
    """
    dx, dy, _, _ = _vectors(rig, _poses(poses))
    return np.sqrt(dx * dx + dy * dy)


def lengths_and_rates(rig: Rig, poses, velocities=None):
    """Cable lengths and, given velocities, their rates, in one compiled pass.

    The same numbers as :func:`cable_lengths` and :func:`length_rates` (the same formulas in
    the same order of operations, see :func:`cablescaffold.model.kernels.lengths_rates_batch`),
    several times faster on long time series and with no temporaries.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)
    velocities : array_like, shape (..., 3), (m/s, m/s, rad/s), optional

    Returns
    -------
    lengths : ndarray, shape (..., n), m
    rates : ndarray, shape (..., n), m/s
        Only when ``velocities`` is given.
    """
    from .kernels import lengths_rates_batch

    p = _poses(poses)
    batch = p.shape[:-1]
    cols = p.reshape(-1, 3).T
    # contiguous and writeable (read-only inputs would compile a second kernel signature)
    x, y, th = (np.require(c, float, ["C", "W"]) for c in cols)
    c, s = np.cos(th), np.sin(th)  # numpy's, as _world_offsets
    N = x.size
    L = np.empty((rig.n, N))
    if velocities is None:
        lengths_rates_batch(rig.anchors, rig.attachments, x, y, c, s, x, y, x, False, L, L)
        return np.moveaxis(L.reshape((rig.n, *batch)), 0, -1)
    v = np.broadcast_to(_poses(velocities), p.shape).reshape(-1, 3).T
    vx, vy, om = (np.require(c, float, ["C", "W"]) for c in v)
    Ld = np.empty((rig.n, N))
    lengths_rates_batch(rig.anchors, rig.attachments, x, y, c, s, vx, vy, om, True, L, Ld)
    return (np.moveaxis(L.reshape((rig.n, *batch)), 0, -1),
            np.moveaxis(Ld.reshape((rig.n, *batch)), 0, -1))


def unit_vectors(rig: Rig, poses) -> np.ndarray:
    """Unit vectors from each attachment point towards its anchor.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., n, 2)
    """
    dx, dy, _, _ = _vectors(rig, _poses(poses))
    length = np.sqrt(dx * dx + dy * dy)
    return np.stack([dx / length, dy / length], -1)


def structure_matrix(rig: Rig, pose) -> np.ndarray:
    """Structure matrix ``W``: column i is the wrench (fx, fy, mz) per newton in cable i.

    Parameters
    ----------
    rig : Rig
    pose : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray, shape (..., 3, n), rows in (1, 1, m)
        At equilibrium ``W @ t + w_ext = 0``.
    """
    dx, dy, ox, oy = _vectors(rig, _poses(pose))
    length = np.sqrt(dx * dx + dy * dy)
    ux, uy = dx / length, dy / length
    return np.stack([ux, uy, ox * uy - oy * ux], -2)


def length_rates(rig: Rig, poses, velocities) -> np.ndarray:
    """Cable length rates from the pose velocity (the paper's eq 9 for every cable).

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)
    velocities : array_like, shape (..., 3), (m/s, m/s, rad/s)

    Returns
    -------
    ndarray, shape (..., n), m/s
        ``dl/dt = -W^T (vx, vy, omega)``.
    """
    p = _poses(poses)
    v = _poses(velocities)
    dx, dy, ox, oy = _vectors(rig, p)
    length = np.sqrt(dx * dx + dy * dy)
    # d(d)/dt = -(v + omega x (R c))
    ddx = -(v[..., 0, None] - v[..., 2, None] * oy)
    ddy = -(v[..., 1, None] + v[..., 2, None] * ox)
    return (dx * ddx + dy * ddy) / length


def length_accelerations(rig: Rig, poses, velocities, accelerations) -> np.ndarray:
    """Cable length accelerations (the paper's eq 10 for every cable).

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)
    velocities : array_like, shape (..., 3), (m/s, m/s, rad/s)
    accelerations : array_like, shape (..., 3), (m/s^2, m/s^2, rad/s^2)

    Returns
    -------
    ndarray, shape (..., n), m/s^2
        ``d2l/dt2 = (|dd/dt|^2 + d . d2d/dt2 - (dl/dt)^2) / l``.
    """
    p = _poses(poses)
    v = _poses(velocities)
    a = _poses(accelerations)
    dx, dy, ox, oy = _vectors(rig, p)
    length = np.sqrt(dx * dx + dy * dy)
    w = v[..., 2, None]
    al = a[..., 2, None]
    ddx = -(v[..., 0, None] - w * oy)
    ddy = -(v[..., 1, None] + w * ox)
    # d2(Rc)/dt2 = alpha x (Rc) - omega^2 (Rc)
    dddx = -(a[..., 0, None] - al * oy - w * w * ox)
    dddy = -(a[..., 1, None] + al * ox - w * w * oy)
    rate = (dx * ddx + dy * ddy) / length
    return (ddx * ddx + ddy * ddy + dx * dddx + dy * dddy - rate * rate) / length


def pulley_angles(rig: Rig, lengths, zero_lengths) -> np.ndarray:
    """Pulley angles for given cable lengths (positive = wound in).

    Parameters
    ----------
    rig : Rig
    lengths : array_like, shape (..., n), m
        Cable lengths.
    zero_lengths : array_like, shape (n,) or (..., n), m
        Lengths at which each pulley angle is zero.

    Returns
    -------
    ndarray, shape (..., n), rad
        ``q = (l_zero - l) / r``.
    """
    return (np.asarray(zero_lengths, float) - np.asarray(lengths, float)) / rig.pulley_radius


def pulley_rates(rig: Rig, rates) -> np.ndarray:
    """Pulley angular velocities from cable length rates (the paper's eq 11).

    Parameters
    ----------
    rig : Rig
    rates : array_like, shape (..., n), m/s

    Returns
    -------
    ndarray, shape (..., n), rad/s
        ``dq/dt = -(dl/dt) / r``.
    """
    return -np.asarray(rates, float) / rig.pulley_radius


def pulley_accelerations(rig: Rig, accelerations) -> np.ndarray:
    """Pulley angular accelerations from cable length accelerations (the paper's eq 12).

    Parameters
    ----------
    rig : Rig
    accelerations : array_like, shape (..., n), m/s^2

    Returns
    -------
    ndarray, shape (..., n), rad/s^2
    """
    return -np.asarray(accelerations, float) / rig.pulley_radius


# --------------------------------------------------------------------------------------------
# forward kinematics
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FKResult:
    """Result of :func:`forward_kinematics`.

    Attributes
    ----------
    pose : ndarray, shape (..., 3), (m, m, rad)
        Best pose found.
    residual : ndarray, shape (..., k), m
        Model length minus given length for each cable used.
    rms : ndarray, shape (...), m
        RMS of the residual.
    consistent : ndarray of bool, shape (...)
        ``rms <= tol``.
    cables : tuple of int
        0-based indices of the cables used.
    tol : float
        Tolerance applied, m.
    """

    pose: np.ndarray
    residual: np.ndarray
    rms: np.ndarray
    consistent: np.ndarray
    cables: tuple
    tol: float


def _starts(rig: Rig) -> np.ndarray:
    """Initial guesses spread over the frame, shape (S, 3)."""
    xs = rig.frame_width * np.array([0.25, 0.5, 0.75])
    ys = rig.frame_height * np.array([0.25, 0.5, 0.75])
    ths = np.array([0.0, -0.6, 0.6])
    g = np.stack(np.meshgrid(xs, ys, ths, indexing="ij"), -1).reshape(-1, 3)
    return g


def _solve(rig: Rig, sel: np.ndarray, target: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """Levenberg-Marquardt on ``l_sel(pose) = target`` from ``guess``; (..., 3) -> (..., 3)."""
    pose = guess.copy()
    sub_anchor = rig.anchors[sel]
    sub_attach = rig.attachments[sel]
    mu = np.full(pose.shape[:-1], 1e-3)
    for _ in range(FK_MAX_ITER):
        dx, dy, ox, oy = geometry(sub_anchor, sub_attach, pose)
        length = np.sqrt(dx * dx + dy * dy)
        r = length - target
        ux, uy = dx / length, dy / length
        # d l / d pose = -W^T
        J = -np.stack([ux, uy, ox * uy - oy * ux], -1)  # (..., k, 3)
        JtJ = np.einsum("...ki,...kj->...ij", J, J)
        Jtr = np.einsum("...ki,...k->...i", J, r)
        A = JtJ + (mu[..., None, None] + FK_DAMPING) * np.eye(3)
        step = -np.linalg.solve(A, Jtr[..., None])[..., 0]
        trial = pose + step
        dx2, dy2, _, _ = geometry(sub_anchor, sub_attach, trial)
        r2 = np.sqrt(dx2 * dx2 + dy2 * dy2) - target
        better = np.sum(r2 * r2, -1) <= np.sum(r * r, -1)
        pose = np.where(better[..., None], trial, pose)
        mu = np.where(better, mu * 0.1, mu * 10.0)
        mu = np.clip(mu, 1e-12, 1e6)
        if np.all(np.abs(step) < FK_STEP_TOL):
            break
    pose[..., 2] = (pose[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return pose


def forward_kinematics(
    rig: Rig, lengths, cables=None, guess=None, tol: float = FK_TOLERANCE
) -> FKResult:
    """Pose from cable lengths: least squares over all given cables, or exact from three.

    Parameters
    ----------
    rig : Rig
    lengths : array_like, shape (..., n) or (..., k), m
        Lengths of all cables, or of the ``k`` cables named by ``cables``.
    cables : sequence of int, optional
        0-based indices of the cables whose lengths are given (at least 3). Default: all.
    guess : array_like, shape (3,) or (..., 3), optional
        Starting pose. Without one the solver starts from poses spread over the frame and keeps
        the best solution inside the frame (closest to theta = 0 among equals).
    tol : float, optional
        Largest RMS residual, m, for the lengths to count as consistent.

    Returns
    -------
    FKResult
    """
    L = np.asarray(lengths, dtype=float)
    sel = np.arange(rig.n) if cables is None else np.asarray(cables, dtype=int)
    if sel.ndim != 1 or sel.size < 3 or len(set(sel.tolist())) != sel.size:
        raise KinematicsError("cables: need at least 3 distinct cable indices", "cables")
    if np.any(sel < 0) or np.any(sel >= rig.n):
        raise KinematicsError(f"cables: indices must be in 0..{rig.n - 1}", "cables")
    if L.ndim == 0 or L.shape[-1] != sel.size:
        raise KinematicsError(
            f"lengths: expected {sel.size} values per pose, got shape {L.shape}", "lengths"
        )
    if not np.all(np.isfinite(L)) or np.any(L <= 0):
        raise KinematicsError("lengths: must be finite and positive", "lengths")
    batch = L.shape[:-1]
    if guess is not None:
        g = np.broadcast_to(np.asarray(guess, float), (*batch, 3))[..., None, :]
        starts = np.concatenate([g, np.broadcast_to(_starts(rig), (*batch, *_starts(rig).shape))],
                                axis=-2)
    else:
        starts = np.broadcast_to(_starts(rig), (*batch, *_starts(rig).shape)).copy()
    S = starts.shape[-2]
    cand = _solve(rig, sel, np.broadcast_to(L[..., None, :], (*batch, S, sel.size)), starts)
    full = cable_lengths(rig, cand)[..., sel]
    res = full - L[..., None, :]
    rms = np.sqrt(np.mean(res * res, -1))  # (..., S)
    inside = (
        (cand[..., 0] >= 0) & (cand[..., 0] <= rig.frame_width)
        & (cand[..., 1] >= 0) & (cand[..., 1] <= rig.frame_height)
        & (np.abs(cand[..., 2]) < np.pi / 2)
    )
    # rank: consistent and inside first; then nearest the guess (or theta = 0)
    ok = (rms <= max(tol, 1e-12)) & inside
    if guess is not None:
        dist = np.linalg.norm(cand - starts[..., :1, :], axis=-1)
    else:
        dist = np.abs(cand[..., 2])
    score = np.where(ok, dist, np.inf)
    best_ok = np.argmin(score, -1)
    best_any = np.argmin(np.where(inside, rms, rms + 1e3), -1)
    best = np.where(np.isfinite(np.min(score, -1)), best_ok, best_any)
    pose = np.take_along_axis(cand, best[..., None, None], -2)[..., 0, :]
    residual = np.take_along_axis(res, best[..., None, None], -2)[..., 0, :]
    r = np.sqrt(np.mean(residual * residual, -1))
    return FKResult(pose=pose, residual=residual, rms=r, consistent=r <= tol,
                    cables=tuple(int(i) for i in sel), tol=tol)


def forward(rig: Rig, lengths, cables=None, guess=None, tol: float = FK_TOLERANCE) -> np.ndarray:
    """Pose from cable lengths; raises when the lengths fit no pose within ``tol``.

    Parameters
    ----------
    rig : Rig
    lengths : array_like, shape (n,) or (k,) with ``cables``, m
    cables : sequence of int, optional
        0-based indices of the cables whose lengths are given (at least 3).
    guess : array_like, shape (3,), optional
        Starting pose, (m, m, rad).
    tol : float, optional
        Largest RMS length residual, m.

    Returns
    -------
    ndarray, shape (3,), (m, m, rad)
        (For batched lengths (..., n): shape (..., 3).)

    Raises
    ------
    KinematicsError
        The lengths are inconsistent: the best pose leaves an RMS residual above ``tol``.
    """
    res = forward_kinematics(rig, lengths, cables=cables, guess=guess, tol=tol)
    if not np.all(res.consistent):
        worst = float(np.max(res.rms))
        raise KinematicsError(
            f"lengths: no pose fits these cable lengths (RMS residual {worst:.3g} m "
            f"> tolerance {tol:.3g} m)",
            "lengths",
        )
    return res.pose
