"""Compiled per-pose kernels (numba) for the hot paths: statics over many poses, and later the
plant and controllers of the closed-loop simulation.

These are the same formulas as :mod:`cablescaffold.kinematics` and :mod:`cablescaffold.statics`
written per pose, compiled, so that a batch of a million poses or a simulation step costs
nanoseconds; the tests check them against the array versions and against the physics.
All inputs SI; arrays are float64.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the chord of a cable at a pose: defined with the cable (model/cable.py), used here
from .cable import cable_geometry

# as in statics: feasibility tolerance on tensions (N) and relative null-space threshold
TENSION_TOL = 1e-9
NULL_RTOL = 1e-10

METHOD_CODES = {"min": 0, "mid": 1, "closest": 2}



@njit(error_model="numpy", inline="always")
def structure_matrix_pose(anchors, attachments, x, y, th, W, L):
    """Fill ``W`` (3, n) and lengths ``L`` (n,) for one pose (x, y, th) in (m, m, rad)."""
    c = math.cos(th)
    s = math.sin(th)
    n = anchors.shape[0]
    for i in range(n):
        ox, oy, li, ux, uy = cable_geometry(anchors, attachments, i, x, y, c, s)
        W[0, i] = ux
        W[1, i] = uy
        W[2, i] = ox * uy - oy * ux
        L[i] = li


# An explicit signature: called with constant column numbers, numba would otherwise compile one
# specialisation per combination (four, a second of compilation on a cold cache).
@njit("float64(float64[:, ::1], int64, int64, int64)", cache=True)
def _det3(W, i, j, k):
    return (
        W[0, i] * (W[1, j] * W[2, k] - W[1, k] * W[2, j])
        - W[0, j] * (W[1, i] * W[2, k] - W[1, k] * W[2, i])
        + W[0, k] * (W[1, i] * W[2, j] - W[1, j] * W[2, i])
    )


@njit(error_model="numpy", inline="always")
def tensions4_pose(W, w, lo, hi, method, prev, t, h):
    """Tension distribution of a 4-cable platform at one pose.

    Parameters
    ----------
    W : (3, 4) structure matrix
    w : (3,) external wrench, (N, N, N*m)
    lo, hi : (4,) tension bounds, N
    method : int, 0 = min total tension, 1 = interval midpoint, 2 = closest to ``prev``
    prev : (4,) previous tensions, N (used by method 2)
    t : (4,) output tensions, N
    h : (4,) output unit null-space vector (sum(h) >= 0)

    Returns
    -------
    feasible : bool
    closure : bool
    reason : int (0 feasible, 1 empty interval, 2 forced below t_min, 3 forced above t_max,
        4 singular)
    lam_lo, lam_hi : float, N, null-space interval
    margin : float, N, largest achievable min distance from the bounds
    """
    h[0] = _det3(W, 1, 2, 3)
    h[1] = -_det3(W, 0, 2, 3)
    h[2] = _det3(W, 0, 1, 3)
    h[3] = -_det3(W, 0, 1, 2)
    scale = 0.0
    for r in range(3):
        for i in range(4):
            scale = max(scale, abs(W[r, i]))
    hn = math.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2 + h[3] ** 2)
    if hn <= NULL_RTOL * max(scale**3, 1e-300):
        for i in range(4):
            t[i] = np.nan
            h[i] = np.nan
        return False, False, 4, np.nan, np.nan, -np.inf
    hs = 0.0
    for i in range(4):
        h[i] /= hn
        hs += h[i]
    if hs < 0:
        for i in range(4):
            h[i] = -h[i]
        hs = -hs
    # particular solution t_p = W^T y with (W W^T) y = -w (orthogonal to h)
    a = b = c = d = e = f = 0.0
    for i in range(4):
        a += W[0, i] * W[0, i]
        b += W[0, i] * W[1, i]
        c += W[0, i] * W[2, i]
        d += W[1, i] * W[1, i]
        e += W[1, i] * W[2, i]
        f += W[2, i] * W[2, i]
    A0 = d * f - e * e
    A1 = c * e - b * f
    A2 = b * e - c * d
    A4 = a * f - c * c
    A5 = b * c - a * e
    A8 = a * d - b * b
    det = a * A0 + b * A1 + c * A2
    y0 = -(A0 * w[0] + A1 * w[1] + A2 * w[2]) / det
    y1 = -(A1 * w[0] + A4 * w[1] + A5 * w[2]) / det
    y2 = -(A2 * w[0] + A5 * w[1] + A8 * w[2]) / det
    tp0 = W[0, 0] * y0 + W[1, 0] * y1 + W[2, 0] * y2
    tp1 = W[0, 1] * y0 + W[1, 1] * y1 + W[2, 1] * y2
    tp2 = W[0, 2] * y0 + W[1, 2] * y1 + W[2, 2] * y2
    tp3 = W[0, 3] * y0 + W[1, 3] * y1 + W[2, 3] * y2
    # the particular solution lives in t until the null-space step is added at the end
    t[0] = tp0
    t[1] = tp1
    t[2] = tp2
    t[3] = tp3
    tp = t
    lam_lo = -np.inf
    lam_hi = np.inf
    below = False
    above = False
    closure = True
    flat_min = np.inf
    for i in range(4):
        hi_ = h[i]
        if hi_ <= NULL_RTOL:
            closure = False
        if abs(hi_) <= NULL_RTOL:
            if tp[i] < lo[i] - TENSION_TOL:
                below = True
            if tp[i] > hi[i] + TENSION_TOL:
                above = True
            flat_min = min(flat_min, min(tp[i] - lo[i], hi[i] - tp[i]))
            continue
        l1 = (lo[i] - tp[i]) / hi_
        l2 = (hi[i] - tp[i]) / hi_
        if hi_ > 0:
            lam_lo = max(lam_lo, l1)
            lam_hi = min(lam_hi, l2)
        else:
            lam_lo = max(lam_lo, l2)
            lam_hi = min(lam_hi, l1)
    empty = lam_lo > lam_hi + TENSION_TOL
    # margin: max over lam of min_i min(t_i - lo_i, hi_i - t_i). Each cable with h_i != 0
    # gives a rising line up_j + |h_j| lam and a falling line down_k - |h_k| lam; the lower
    # envelope of all lines is concave and stays below the crossing value
    # v_jk = (up_j |h_k| + down_k |h_j|) / (|h_j| + |h_k|) of any rising/falling pair, and an
    # active pair crosses at the optimum: so the maximum is exactly min_jk v_jk. The pairs are
    # compared as fractions (positive denominators), dividing once at the end.
    best_num = np.inf
    best_den = 1.0
    best_lam = 0.0
    for j in range(4):
        aj = abs(h[j])
        if aj <= NULL_RTOL:
            continue
        up = tp[j] - lo[j] if h[j] > 0 else hi[j] - tp[j]
        for k in range(4):
            ak = abs(h[k])
            if ak <= NULL_RTOL:
                continue
            down = hi[k] - tp[k] if h[k] > 0 else tp[k] - lo[k]
            num = up * ak + down * aj
            den = aj + ak
            if num * best_den < best_num * den:
                best_num = num
                best_den = den
                best_lam = down - up
    margin = best_num / best_den
    lam_m = best_lam / best_den
    margin = min(margin, flat_min)
    feasible = not (empty or below or above)
    if feasible:
        if method == 0:
            lam = lam_lo if hs >= 0 else lam_hi
        elif method == 1:
            lam = 0.5 * (lam_lo + lam_hi)
        else:
            lam = 0.0
            for i in range(4):
                lam += h[i] * (prev[i] - tp[i])
            lam = min(max(lam, lam_lo), lam_hi)
    else:
        lam = lam_m
    for i in range(4):
        t[i] += lam * h[i]
    reason = 0
    if empty:
        reason = 1
    if below:
        reason = 2
    if above:
        reason = 3
    return feasible, closure, reason, lam_lo, lam_hi, margin


@njit(cache=True, error_model="numpy", inline="always")
def store4(k, f, c, r, a, b, m, t, h, full, feasible, closure, reason, margin, T, H,
           interval):
    """Row ``k`` of the batch outputs from one :func:`tensions4_pose` (its verdicts always;
    tensions, null vector and interval when ``full``)."""
    feasible[k] = f
    closure[k] = c
    reason[k] = r
    margin[k] = m
    if full:
        for i in range(4):
            T[k, i] = t[i]
            H[k, i] = h[i]
        interval[k, 0] = a
        interval[k, 1] = b


@njit(cache=True, error_model="numpy")
def tensions4_batch(poses, wrenches, anchors, attachments, lo, hi, method, prevs,
                    T, H, feasible, closure, reason, interval, margin):
    """:func:`tensions4_pose` over poses (N, 3) with wrenches (N, 3) and prevs (N, 4) (read
    for method 2 only; any (1, 4) array otherwise); fills the output arrays T, H (N, 4),
    feasible, closure (N,) bool, reason (N,) int, interval (N, 2), margin (N,).

    T, H and interval may instead be (1, 4), (1, 4), (1, 2) placeholders, left unwritten,
    when only feasibility, closure and margin are wanted (a motion check)."""
    N = poses.shape[0]
    full = T.shape[0] == N
    W = np.empty((3, 4))
    L = np.empty(4)
    t = np.empty(4)
    h = np.empty(4)
    wk = np.empty(3)
    pk = np.zeros(4)
    for k in range(N):
        structure_matrix_pose(anchors, attachments, poses[k, 0], poses[k, 1], poses[k, 2],
                              W, L)
        for i in range(3):  # rows copied, not viewed: no reference counting per pose
            wk[i] = wrenches[k, i]
        if method == 2:
            for i in range(4):
                pk[i] = prevs[k, i]
        f, c, r, a, b, m = tensions4_pose(W, wk, lo, hi, method, pk, t, h)
        store4(k, f, c, r, a, b, m, t, h, full, feasible, closure, reason, margin, T, H,
               interval)


@njit(cache=True, error_model="numpy")
def tensions4_batch_w(Ws, wrenches, los, his, method, prevs, T, H, feasible, closure, reason,
                      interval, margin):
    """:func:`tensions4_pose` over N given structure matrices ``Ws`` (N, 3, 4) with bounds
    per pose ``los, his`` (N, 4), N (sagging cables: their directions at the platform are
    not the chords; :mod:`cablescaffold.model.equilibrium`); outputs as
    :func:`tensions4_batch` (all full size)."""
    N = Ws.shape[0]
    W = np.empty((3, 4))
    t = np.empty(4)
    h = np.empty(4)
    wk = np.empty(3)
    pk = np.zeros(4)
    lo = np.empty(4)
    hi = np.empty(4)
    for k in range(N):
        for r in range(3):
            wk[r] = wrenches[k, r]
            for i in range(4):
                W[r, i] = Ws[k, r, i]
        for i in range(4):
            lo[i] = los[k, i]
            hi[i] = his[k, i]
            if method == 2:
                pk[i] = prevs[k, i]
        f, c, r_, a, b, m = tensions4_pose(W, wk, lo, hi, method, pk, t, h)
        store4(k, f, c, r_, a, b, m, t, h, True, feasible, closure, reason, margin, T, H,
               interval)


@njit(cache=True, error_model="numpy")
def lengths_rates_batch(anchors, attachments, x, y, cth, sth, vx, vy, om, with_rates, L, Ld):
    """Cable lengths (and rates) over N poses in one pass, through :func:`cable_geometry`
    (no numpy temporaries).

    ``x, y`` (N,) position, ``cth, sth`` (N,) cosine and sine of the angle (from numpy's
    ``cos``/``sin``, as the array functions use), ``vx, vy, om`` (N,) the pose rate (read only
    when ``with_rates``); fills ``L`` and, when ``with_rates``, ``Ld``, both (n, N)
    (cable-major rows), m and m/s. The lengths are those of
    :func:`cablescaffold.model.kinematics.cable_lengths` bit for bit; the rates
    ``-u . (v + omega x R c)`` are the plant's expression, within two roundings of
    :func:`~cablescaffold.model.kinematics.length_rates`.
    """
    N = x.shape[0]
    n = anchors.shape[0]
    for k in range(N):
        for i in range(n):
            ox, oy, li, ux, uy = cable_geometry(anchors, attachments, i, x[k], y[k], cth[k],
                                                sth[k])
            L[i, k] = li
            if with_rates:
                Ld[i, k] = -(ux * (vx[k] - om[k] * oy) + uy * (vy[k] + om[k] * ox))
