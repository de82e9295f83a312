"""Compiled tension distribution for any number of cables n >= 4 (numba).

The method
----------
For a pose, ``W t + w = 0`` (``W`` 3 x n) is solved in its null space: a Householder QR of
``W^T`` gives the minimum-norm particular solution ``t_p`` and an orthonormal basis ``N``
(n x r, ``r = n - 3``) of the null space, so that every solution is ``t = t_p + N lam``
(the null-space parametrisation of the tension distribution: Pott, Bruckmann & Mikelsons,
"Closed-form force distribution for parallel wire robots", Computational Kinematics 2009;
Gouttefarde, Lamaury, Reichert & Bruckmann, "A versatile tension distribution algorithm for
n-DOF parallel robots driven by n + 2 cables", IEEE T-RO 31(6), 2015, section II). Each
tension bound is then a half-space of ``lam`` and the four programs of the package are tiny
problems in ``r`` or ``r + 1`` variables with at most ``2 n`` inequality constraints:

* margin: ``max s`` subject to ``t_min + s <= t_p + N lam <= t_max - s``, always feasible
  (``s`` is free) and bounded, a linear program in ``(lam, s)``;
* minimum tension: ``min 1^T N lam`` subject to the bounds, started from the margin optimum;
* wrench closure: ``max s`` subject to ``N lam >= s 1``, ``1^T N lam <= 1`` (is there a
  strictly positive null-space vector? ``s > 1e-9``, the test of the scipy path), stopped as
  soon as a point with ``s > 1e-9`` is found;
* closest: ``min |t - t_prev|^2`` subject to the bounds: with ``N`` orthonormal this is the
  projection of ``lam_0 = N^T (t_prev - t_p)`` onto the polytope of feasible ``lam``.

The linear programs are solved by the primal active-set method of linear programming in
inequality form (Fletcher, *Practical Methods of Optimization*, 2nd ed., 1987, section 8.3;
equivalently the simplex method applied to the dual): from a feasible point, move along the
objective projected onto the null space of the working set until a constraint blocks, add it;
when the projection vanishes, the Lagrange multipliers of the working set decide optimality
or which constraint leaves (most negative first, Bland's smallest-index rule after many
iterations against cycling). The projection is the primal active-set method of quadratic
programming (Nocedal & Wright, *Numerical Optimization*, 2nd ed., 2006, algorithm 16.3) with
an identity Hessian. The working set's rows are kept as an orthonormal basis (modified
Gram-Schmidt, twice) with their lower-triangular coefficients, updated as rows come and go.

At a vertex the solution is recomputed from its active constraints (cables at a bound are set
to the bound exactly). Along a trajectory each program starts from the previous pose's
optimal working set when that vertex is still feasible (a warm start: most poses then cost one
factorisation and one multiplier check).

A pose with no warm start is first tried in tension space, without the null space: the
margin and the closure verdict from a scan of the pairs of columns of ``W`` (the dual of the
margin program, whose optimum lies at a facet normal ``W_a x W_b`` of the available wrench
set: the hyperplane-shifting method), the max-margin tensions from the minimiser's 3 x 3
basis, and the minimum-tension program by a bounded-variable dual simplex with a 3 x 3 basis
started from the previous pose's optimal basis (section "Cold poses" below). Whatever that
cannot settle with certainty goes the null-space way.

Cables whose null-space row vanishes (``|N_i| <= NULL_RTOL``) have their tension fixed by the
statics, as in the n = 4 kernel: they leave the programs and give reasons 2 and 3.
All inputs SI, float64; no Python objects in the loops; work arrays allocated once per batch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import NULL_RTOL, TENSION_TOL, structure_matrix_pose

# s above which a strictly positive null-space vector counts as found (with sum(t) <= 1), as
# in the scipy path.
CLOSURE_TOL = 1e-9
# Relative size below which a projected direction counts as zero (the objective lies in the
# span of the working set), and below which a Lagrange multiplier counts as negative.
_DIR_RTOL = 1e-11
_MU_RTOL = 1e-11
# After this many iterations per constraint, Bland's smallest-index rule (no cycling).
_BLAND_AFTER = 3

STATUS_OK = 0
STATUS_UNBOUNDED = 1
STATUS_ITERATIONS = 2


@njit(cache=True, error_model="numpy")
def _add_row(A, j, k, Qw, Lw, d):
    """Append row ``j`` of ``A`` to the working-set factorisation as row ``k``: orthogonalised
    against ``Qw[:k]`` (again after cancellation), coefficients in ``Lw[k, :k + 1]``. False
    if dependent."""
    an = 0.0
    for i in range(d):
        Qw[k, i] = A[j, i]
        an += A[j, i] * A[j, i]
    for i in range(k + 1):
        Lw[k, i] = 0.0
    ref = an
    for _ in range(2):  # a second pass only after cancellation ("twice is enough")
        for r in range(k):
            dot = 0.0
            for i in range(d):
                dot += Qw[r, i] * Qw[k, i]
            Lw[k, r] += dot
            for i in range(d):
                Qw[k, i] -= dot * Qw[r, i]
        nrm = 0.0
        for i in range(d):
            nrm += Qw[k, i] * Qw[k, i]
        if k == 0 or nrm > 0.25 * ref:
            break
        ref = nrm
    nrm = math.sqrt(nrm)
    if not nrm > 1e-12 * math.sqrt(an):
        return False
    Lw[k, k] = nrm
    for i in range(d):
        Qw[k, i] /= nrm
    return True


@njit(cache=True, error_model="numpy")
def _factor(A, ws, k, Qw, Lw, d):
    """Factor the working set ``ws[:k]`` from scratch; the number of independent rows kept
    (dependent ones are dropped from ``ws``)."""
    kk = 0
    for i in range(k):
        if _add_row(A, ws[i], kk, Qw, Lw, d):
            ws[kk] = ws[i]
            kk += 1
    return kk


@njit(cache=True, error_model="numpy")
def _project(v, k, Qw, d, p, z):
    """``p = v - Qw^T Qw v`` (again after cancellation), ``z = Qw v``; returns |p|."""
    for i in range(d):
        p[i] = v[i]
    for r in range(k):
        z[r] = 0.0
    ref = 0.0
    for i in range(d):
        ref += v[i] * v[i]
    for _ in range(2):  # a second pass only after cancellation
        for r in range(k):
            dot = 0.0
            for i in range(d):
                dot += Qw[r, i] * p[i]
            z[r] += dot
            for i in range(d):
                p[i] -= dot * Qw[r, i]
        pn = 0.0
        for i in range(d):
            pn += p[i] * p[i]
        if k == 0 or pn > 0.25 * ref:
            break
        ref = pn
    return math.sqrt(pn)


@njit(cache=True, error_model="numpy")
def _multipliers(k, Lw, z, mu):
    """Solve ``Lw^T mu = z`` (the multipliers of ``A_ws^T mu = v`` for ``v`` in the span)."""
    for i in range(k - 1, -1, -1):
        s = z[i]
        for j in range(i + 1, k):
            s -= Lw[j, i] * mu[j]
        mu[i] = s / Lw[i, i]


@njit(cache=True, error_model="numpy")
def _vertex(b, ws, k, Qw, Lw, d, x, y):
    """The point with ``A_ws x = b_ws`` (k = d: the vertex), ``x = Qw^T Lw^-1 b_ws``."""
    for i in range(k):
        s = b[ws[i]]
        for j in range(i):
            s -= Lw[i, j] * y[j]
        y[i] = s / Lw[i, i]
    for c in range(d):
        x[c] = 0.0
    for i in range(k):
        for c in range(d):
            x[c] += y[i] * Qw[i, c]


@njit(cache=True, error_model="numpy")
def _drop(A, ws, inws, k, q, Qw, Lw, d):
    """Remove entry ``q`` of the working set and refactor; returns the new size."""
    inws[ws[q]] = False
    for i in range(q, k - 1):
        ws[i] = ws[i + 1]
    return _factor(A, ws, k - 1, Qw, Lw, d)


@njit(cache=True, error_model="numpy")
def _residuals(A, b, use, m, d, x, res):
    """``res[j] = b[j] - A[j] . x`` for the rows in use."""
    for j in range(m):
        if use[j]:
            ax = 0.0
            for i in range(d):
                ax += A[j, i] * x[i]
            res[j] = b[j] - ax


@njit(cache=True, error_model="numpy")
def _ratio(A, use, inws, m, d, p, pn, unit_step, res, ap):
    """Longest step along ``p`` before a constraint outside the working set is violated
    (``res`` the residuals ``b - A x``; ties: smallest index); ``unit_step``: at most 1.
    Leaves ``A p`` in ``ap`` (rows in use). Returns (alpha, j or -1)."""
    alpha = 1.0 if unit_step else np.inf
    jb = -1
    for j in range(m):
        if not use[j]:
            continue
        a_p = 0.0
        for i in range(d):
            a_p += A[j, i] * p[i]
        ap[j] = a_p
        if inws[j] or a_p <= 1e-13 * pn:
            continue
        sl = res[j]
        if sl < 0.0:
            sl = 0.0
        a = sl / a_p
        if a < alpha:
            alpha = a
            jb = j
    return alpha, jb


@njit(cache=True, error_model="numpy")
def _step(use, m, d, x, p, alpha, res, ap):
    """``x += alpha p`` and the residuals with it."""
    for i in range(d):
        x[i] += alpha * p[i]
    for j in range(m):
        if use[j]:
            res[j] -= alpha * ap[j]


@njit(cache=True, error_model="numpy")
def lp_max(A, b, use, m, d, c, x, ws, inws, k, Qw, Lw, p, z, mu, stop_above, stop_at, res,
           ap):
    """Maximise ``c . x`` subject to ``A[j] . x <= b[j]`` for the rows with ``use[j]``
    (``A`` (m, d)), from the feasible ``x`` and the factored working set ``ws[:k]``
    (``inws`` its indicator). With ``stop_above``, return as soon as ``x[stop_at]`` exceeds
    CLOSURE_TOL. ``res``, ``ap`` (m,) work. Returns (status, k, iterations): 0 optimal,
    1 unbounded, 2 iteration limit."""
    _residuals(A, b, use, m, d, x, res)
    cn = 0.0
    for i in range(d):
        cn += c[i] * c[i]
    cn = math.sqrt(cn)
    maxit = 20 * (m + d) + 20
    bland = _BLAND_AFTER * (m + d)
    for it in range(maxit):
        if stop_above and x[stop_at] > CLOSURE_TOL:
            return STATUS_OK, k, it
        pn = _project(c, k, Qw, d, p, z)
        if pn <= _DIR_RTOL * cn:
            _multipliers(k, Lw, z, mu)
            q = -1
            best = -_MU_RTOL * max(cn, 1.0)
            for i in range(k):
                if it >= bland:
                    if mu[i] < best and (q < 0 or ws[i] < ws[q]):
                        q = i
                elif mu[i] < best:
                    best = mu[i]
                    q = i
            if q < 0:
                return STATUS_OK, k, it + 1
            k = _drop(A, ws, inws, k, q, Qw, Lw, d)
            continue
        alpha, jb = _ratio(A, use, inws, m, d, p, pn, False, res, ap)
        if jb < 0:
            return STATUS_UNBOUNDED, k, it + 1
        _step(use, m, d, x, p, alpha, res, ap)
        if _add_row(A, jb, k, Qw, Lw, d):
            ws[k] = jb
            inws[jb] = True
            k += 1
        else:  # numerically dependent: cannot happen with a_j . p > 0 and p in the null space
            return STATUS_ITERATIONS, k, it + 1
    return STATUS_ITERATIONS, k, maxit


@njit(cache=True, error_model="numpy")
def qp_project(A, b, use, m, d, x0, x, ws, inws, k, Qw, Lw, g, p, z, mu, res, ap):
    """Minimise ``|x - x0|^2 / 2`` subject to ``A[j] . x <= b[j]`` (rows with ``use``), from
    the feasible ``x`` and the factored working set ``ws[:k]``: the primal active-set method
    with an identity Hessian. Returns (status, k, iterations)."""
    _residuals(A, b, use, m, d, x, res)
    maxit = 20 * (m + d) + 20
    scale = 1.0
    for i in range(d):
        scale = max(scale, abs(x0[i]), abs(x[i]))
    for it in range(maxit):
        for i in range(d):
            g[i] = x0[i] - x[i]
        pn = _project(g, k, Qw, d, p, z)
        if pn <= 1e-13 * scale:
            _multipliers(k, Lw, z, mu)
            q = -1
            best = -_MU_RTOL * scale
            for i in range(k):
                if mu[i] < best:
                    best = mu[i]
                    q = i
            if q < 0:
                return STATUS_OK, k, it + 1
            k = _drop(A, ws, inws, k, q, Qw, Lw, d)
            continue
        alpha, jb = _ratio(A, use, inws, m, d, p, pn, True, res, ap)
        _step(use, m, d, x, p, alpha, res, ap)
        if jb >= 0:
            if _add_row(A, jb, k, Qw, Lw, d):
                ws[k] = jb
                inws[jb] = True
                k += 1
            else:
                return STATUS_ITERATIONS, k, it + 1
    return STATUS_ITERATIONS, k, maxit


@njit(cache=True, error_model="numpy")
def null_space(W, w, A, V, Q, tp):
    """Householder QR of ``W^T`` (n x 3): ``Q`` (n, n) orthogonal with ``Q[:, 3:]`` an
    orthonormal null-space basis of ``W``, ``tp`` (n,) the minimum-norm solution of
    ``W t = -w``. ``A`` (n, 3) and ``V`` (3, n) are work arrays. Returns |det R| (the square
    root of det(W W^T), the norm of the n = 4 kernel's cross product) and max |W_ij|."""
    n = W.shape[1]
    scale = 0.0
    for i in range(n):
        for r in range(3):
            A[i, r] = W[r, i]
            scale = max(scale, abs(W[r, i]))
    det = 1.0
    rdiag0 = 0.0
    rdiag1 = 0.0
    rdiag2 = 0.0
    for kk in range(3):
        nrm = 0.0
        for i in range(kk, n):
            nrm += A[i, kk] * A[i, kk]
        nrm = math.sqrt(nrm)
        for i in range(n):
            V[kk, i] = 0.0
        if nrm == 0.0:
            alpha = 0.0
        else:
            alpha = -nrm if A[kk, kk] >= 0 else nrm
            vn = 0.0
            for i in range(kk, n):
                V[kk, i] = A[i, kk]
            V[kk, kk] -= alpha
            for i in range(kk, n):
                vn += V[kk, i] * V[kk, i]
            vn = math.sqrt(vn)
            for i in range(kk, n):
                V[kk, i] /= vn
            for c in range(kk, 3):
                dot = 0.0
                for i in range(kk, n):
                    dot += V[kk, i] * A[i, c]
                for i in range(kk, n):
                    A[i, c] -= 2.0 * dot * V[kk, i]
        if kk == 0:
            rdiag0 = alpha
        elif kk == 1:
            rdiag1 = alpha
        else:
            rdiag2 = alpha
        det *= abs(alpha)
    # Q = H0 H1 H2: reflections applied to the identity in reverse order
    for i in range(n):
        for j in range(n):
            Q[i, j] = 1.0 if i == j else 0.0
    for kk in range(2, -1, -1):
        for j in range(n):
            dot = 0.0
            for i in range(kk, n):
                dot += V[kk, i] * Q[i, j]
            if dot != 0.0:
                for i in range(kk, n):
                    Q[i, j] -= 2.0 * dot * V[kk, i]
    # W = R^T Q1^T: R^T y = -w by forward substitution (R upper triangular in A[:3, :3]),
    # t_p = Q1 y
    if det > 0.0:
        y0 = -w[0] / rdiag0
        y1 = (-w[1] - A[0, 1] * y0) / rdiag1
        y2 = (-w[2] - A[0, 2] * y0 - A[1, 2] * y1) / rdiag2
        for i in range(n):
            tp[i] = Q[i, 0] * y0 + Q[i, 1] * y1 + Q[i, 2] * y2
    else:
        for i in range(n):
            tp[i] = np.nan
    return det, scale


@njit(cache=True, error_model="numpy")
def _warm_vertex(A, b, use, m, d, ws, k, inws, Qw, Lw, y, yv, tol):
    """Factor the saved working set ``ws[:k]`` and put its vertex in ``y``. Returns the size
    kept when it is a vertex (k = d) satisfying every constraint within ``tol`` (``inws``
    set), 0 when that vertex is infeasible, -1 when there is no vertex (``inws`` cleared)."""
    for j in range(m):
        inws[j] = False
    if k < d:
        return -1
    kk = _factor(A, ws, k, Qw, Lw, d)
    if kk < d:
        return -1
    _vertex(b, ws, kk, Qw, Lw, d, y, yv)
    for j in range(m):
        if not use[j]:
            continue
        ax = 0.0
        for i in range(d):
            ax += A[j, i] * y[i]
        if not ax <= b[j] + tol:
            return 0
    for i in range(kk):
        inws[ws[i]] = True
    return kk


@njit(cache=True, error_model="numpy")
def _lower_s(A, b, use, m, r, x):
    """``x[r] = min_j (b_j - A_j[:r] . x[:r])``: the largest s feasible for ``x[:r]``."""
    s = np.inf
    for j in range(m):
        if not use[j]:
            continue
        ax = 0.0
        for i in range(r):
            ax += A[j, i] * x[i]
        s = min(s, b[j] - ax)
    x[r] = s
    return s


# --------------------------------------------------------------------------------------------
# Warm vertex checks in tension space (along a path): the previous pose's optimal vertex, as
# the set of cables on a bound, re-solved at the new pose from W alone (one 3 x 3 system) and
# accepted when it is still primal and dual feasible. Anything else goes the full way above.
# --------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _solve3(M, rhs, out):
    """Cramer's rule on the 3 x 3 ``M``; False when ``M`` is numerically singular."""
    a, b, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, f = M[1, 0], M[1, 1], M[1, 2]
    g, h, k = M[2, 0], M[2, 1], M[2, 2]
    A0 = e * k - f * h
    A1 = f * g - d * k
    A2 = d * h - e * g
    det = a * A0 + b * A1 + c * A2
    n0 = math.sqrt(a * a + d * d + g * g)
    n1 = math.sqrt(b * b + e * e + h * h)
    n2 = math.sqrt(c * c + f * f + k * k)
    if not abs(det) > 1e-9 * n0 * n1 * n2:
        return False
    r0, r1, r2 = rhs[0], rhs[1], rhs[2]
    out[0] = (A0 * r0 + (c * h - b * k) * r1 + (b * f - c * e) * r2) / det
    out[1] = (A1 * r0 + (a * k - c * g) * r1 + (c * d - a * f) * r2) / det
    out[2] = (A2 * r0 + (b * g - a * h) * r1 + (a * e - b * d) * r2) / det
    return True


@njit(cache=True, error_model="numpy")
def _margin_fast(W, w, lo, hi, cab, side, na, mark, M, rhs, sol, t):
    """Margin vertex with cables ``cab[:na]`` at distance s from bound ``side`` (0 lower, 1
    upper) and the two others free: solve ``[W_f1, W_f2, sum sigma_i W_i] (t_f1, t_f2, s) =
    -w - sum bound_i W_i``, check the free tensions and the multipliers. Returns (ok, s)."""
    n = W.shape[1]
    for i in range(n):
        mark[i] = -1
    for a in range(na):
        mark[cab[a]] = side[a]
    f1 = -1
    f2 = -1
    for i in range(n):
        if mark[i] < 0:
            if f1 < 0:
                f1 = i
            elif f2 < 0:
                f2 = i
            else:
                return False, 0.0
    if f2 < 0:
        return False, 0.0
    for r in range(3):
        u = 0.0
        v = -w[r]
        for a in range(na):
            i = cab[a]
            if side[a] == 0:
                u += W[r, i]
                v -= W[r, i] * lo[i]
            else:
                u -= W[r, i]
                v -= W[r, i] * hi[i]
        M[r, 0] = W[r, f1]
        M[r, 1] = W[r, f2]
        M[r, 2] = u
        rhs[r] = v
    if not _solve3(M, rhs, sol):
        return False, 0.0
    s = sol[2]
    tol = TENSION_TOL
    for q in range(2):
        i = f1 if q == 0 else f2
        if sol[q] < lo[i] + s - tol or sol[q] > hi[i] - s + tol:
            return False, 0.0
    for a in range(na):  # an active cable's other bound (s above its half-width)
        i = cab[a]
        if not s <= 0.5 * (hi[i] - lo[i]) + tol:
            return False, 0.0
    # multipliers: y = alpha (W_f1 x W_f2); lower-active mu_i = -alpha g_i, upper nu_i = alpha
    # g_i, g = W^T (W_f1 x W_f2), with sum mu + sum nu = 1
    y0 = W[1, f1] * W[2, f2] - W[2, f1] * W[1, f2]
    y1 = W[2, f1] * W[0, f2] - W[0, f1] * W[2, f2]
    y2 = W[0, f1] * W[1, f2] - W[1, f1] * W[0, f2]
    D = 0.0
    for a in range(na):
        i = cab[a]
        gi = W[0, i] * y0 + W[1, i] * y1 + W[2, i] * y2
        D += gi if side[a] == 1 else -gi
    if D == 0.0 or not np.isfinite(D):
        return False, 0.0
    for a in range(na):
        i = cab[a]
        gi = W[0, i] * y0 + W[1, i] * y1 + W[2, i] * y2
        mult = gi / D if side[a] == 1 else -gi / D
        if mult < -_MU_RTOL:
            return False, 0.0
    for i in range(n):
        if mark[i] == 0:
            t[i] = lo[i] + s
        elif mark[i] == 1:
            t[i] = hi[i] - s
    t[f1] = sol[0]
    t[f2] = sol[1]
    return True, s


@njit(cache=True, error_model="numpy")
def _min_fast(W, w, lo, hi, cab, side, na, mark, M, rhs, sol, y, t):
    """Minimum-tension vertex with cables ``cab[:na]`` on bound ``side`` and three basic:
    ``W_B t_B = -w - sum W_j t_j``, bounds of ``t_B``, reduced costs ``1 - W_j . y`` with
    ``W_B^T y = 1``. Returns ok (``t`` filled)."""
    n = W.shape[1]
    for i in range(n):
        mark[i] = -1
    for a in range(na):
        mark[cab[a]] = side[a]
    nb = 0
    b0 = b1 = b2 = -1
    for i in range(n):
        if mark[i] < 0:
            if nb == 0:
                b0 = i
            elif nb == 1:
                b1 = i
            elif nb == 2:
                b2 = i
            nb += 1
    if nb != 3:
        return False
    for r in range(3):
        v = -w[r]
        for a in range(na):
            i = cab[a]
            v -= W[r, i] * (lo[i] if side[a] == 0 else hi[i])
        M[r, 0] = W[r, b0]
        M[r, 1] = W[r, b1]
        M[r, 2] = W[r, b2]
        rhs[r] = v
    if not _solve3(M, rhs, sol):
        return False
    for q in range(3):
        i = b0 if q == 0 else (b1 if q == 1 else b2)
        if sol[q] < lo[i] - TENSION_TOL or sol[q] > hi[i] + TENSION_TOL:
            return False
    # W_B^T y = 1: the transpose
    for r in range(3):
        for q in range(3):
            M[q, r] = W[r, b0 if q == 0 else (b1 if q == 1 else b2)]
        rhs[r] = 1.0
    if not _solve3(M, rhs, y):
        return False
    for a in range(na):
        i = cab[a]
        dj = 1.0 - (W[0, i] * y[0] + W[1, i] * y[1] + W[2, i] * y[2])
        if (side[a] == 0 and dj < -_MU_RTOL) or (side[a] == 1 and dj > _MU_RTOL):
            return False
    for a in range(na):
        i = cab[a]
        t[i] = lo[i] if side[a] == 0 else hi[i]
    t[b0] = min(max(sol[0], lo[b0]), hi[b0])
    t[b1] = min(max(sol[1], lo[b1]), hi[b1])
    t[b2] = min(max(sol[2], lo[b2]), hi[b2])
    return True


@njit(cache=True, error_model="numpy")
def _closure_fast(W, tc, M, rhs, sol):
    """Project the previous positive null-space vector ``tc`` onto the null space of ``W``
    (``tc - W^T (W W^T)^-1 W tc``, in place, scaled to sum 1); True when every entry stays
    above CLOSURE_TOL: a certificate that the closure program's optimum exceeds it."""
    n = W.shape[1]
    for r in range(3):
        v = 0.0
        for i in range(n):
            v += W[r, i] * tc[i]
        rhs[r] = v
        for q in range(3):
            acc = 0.0
            for i in range(n):
                acc += W[r, i] * W[q, i]
            M[r, q] = acc
    if not _solve3(M, rhs, sol):
        return False
    tot = 0.0
    for i in range(n):
        tc[i] -= W[0, i] * sol[0] + W[1, i] * sol[1] + W[2, i] * sol[2]
        tot += tc[i]
    if not tot > 0.0:
        return False
    ok = True
    for i in range(n):
        tc[i] /= tot
        if not tc[i] > CLOSURE_TOL:
            ok = False
    return ok


# --------------------------------------------------------------------------------------------
# Cold poses in tension space (no null space, no QR): the margin and the closure verdict from
# the dual of the margin program over the vertices of its feasible set, and the minimum-
# tension program by a bounded-variable dual simplex with a 3 x 3 basis. Anything uncertain
# (nearly parallel columns, a degenerate optimum, a verdict near its threshold, a cable that
# may be fixed by the statics, an iteration limit) goes the null-space way above instead.
#
# The margin. The dual of max s s.t. W t = -w, lo + s <= t <= hi - s is, with g_i = W_i . y,
#   s* = min over y != 0 of (sum_i |g_i| h_i - y . (w + W c)) / sum_i |g_i|
# (c = (lo + hi) / 2, h = (hi - lo) / 2): the quotient of two functions linear on each cell
# of the arrangement {g_i = 0}, so its minimum lies on a line where two g_i vanish,
# y = +-(W_a x W_b) (the facets of the available wrench set, a zonotope: Bouchard, Gosselin &
# Moore, "On the ability of a cable-driven robot to generate a prescribed set of wrenches",
# ASME J. Mechanisms Robotics 2(1), 2010, the hyperplane-shifting method; Gouttefarde & Krut,
# "Characterization of parallel manipulator available wrench set facets", ARK 2010). Every
# pair and both signs of y give an upper bound (weak duality), the least is s* (strong
# duality), the sign of the minimiser says which cables sit at which bound, and the vertex of
# that basis (one 3 x 3 system, _margin_fast) gives the max-margin tensions, checked primal
# feasible.
#
# The closure. The same with w = 0, lo = 0, hi = 1 gives s_box = max s s.t. W t = 0,
# s <= t <= 1 - s, and the closure program's optimum s_c (t >= s, sum t <= 1) satisfies
# s_box / n <= s_c <= s_box: a verdict without a program unless s_box lies in
# [CLOSURE_TOL, n CLOSURE_TOL].
# --------------------------------------------------------------------------------------------

_PAIR_RTOL = 1e-6  # |W_a x W_b| below this times |W_a| |W_b| (and not 0): no certain answer


@njit(cache=True, error_model="numpy")
def _pair_scan(W, w, lo, hi, v, res):
    """Scan the pairs of columns of ``W``. ``res`` (8,) receives: s* (the margin), a, b, the
    orientation (+-1) of the minimiser, s_box, its pair a, b and orientation. Returns False
    when a nearly parallel pair (or a plane holding every column) leaves the answer
    uncertain."""
    n = W.shape[1]
    for r in range(3):
        acc = w[r]
        for i in range(n):
            acc += W[r, i] * (0.5 * (lo[i] + hi[i]))
        v[r] = acc
    best = np.inf
    bbox = np.inf
    ba = bb = -1
    bo = 1.0
    xa = xb = -1
    xo = 1.0
    for a in range(n - 1):
        wa0 = W[0, a]
        wa1 = W[1, a]
        wa2 = W[2, a]
        na = wa0 * wa0 + wa1 * wa1 + wa2 * wa2
        for b in range(a + 1, n):
            wb0 = W[0, b]
            wb1 = W[1, b]
            wb2 = W[2, b]
            y0 = wa1 * wb2 - wa2 * wb1
            y1 = wa2 * wb0 - wa0 * wb2
            y2 = wa0 * wb1 - wa1 * wb0
            yy = y0 * y0 + y1 * y1 + y2 * y2
            if yy == 0.0:
                continue  # parallel columns: the same plane as the pairs (a, c) and (b, c)
            nb = wb0 * wb0 + wb1 * wb1 + wb2 * wb2
            if not yy > (_PAIR_RTOL * _PAIR_RTOL) * na * nb:
                return False
            S = 0.0
            H = 0.0
            sg = 0.0
            for i in range(n):
                if i == a or i == b:
                    continue
                g = y0 * W[0, i] + y1 * W[1, i] + y2 * W[2, i]
                ag = abs(g)
                S += ag
                H += ag * (0.5 * (hi[i] - lo[i]))
                sg += g
            if not S > 0.0:
                return False
            yv = y0 * v[0] + y1 * v[1] + y2 * v[2]
            s = (H - abs(yv)) / S
            if s < best:
                best = s
                ba = a
                bb = b
                bo = 1.0 if yv >= 0.0 else -1.0
            sb = 0.5 * (1.0 - abs(sg) / S)
            if sb < bbox:
                bbox = sb
                xa = a
                xb = b
                xo = 1.0 if sg >= 0.0 else -1.0
    if ba < 0 or not np.isfinite(best):
        return False
    res[0] = best
    res[1] = ba
    res[2] = bb
    res[3] = bo
    res[4] = bbox
    res[5] = xa
    res[6] = xb
    res[7] = xo
    return True


@njit(cache=True, error_model="numpy")
def _pair_basis(W, a, b, orient, cab, side):
    """The margin basis of the pair (a, b) and orientation: every other cable at its lower
    bound where ``orient g_i > 0`` (``g = (W_a x W_b)^T W``), else at its upper bound."""
    n = W.shape[1]
    y0 = W[1, a] * W[2, b] - W[2, a] * W[1, b]
    y1 = W[2, a] * W[0, b] - W[0, a] * W[2, b]
    y2 = W[0, a] * W[1, b] - W[1, a] * W[0, b]
    k = 0
    for i in range(n):
        if i == a or i == b:
            continue
        g = orient * (y0 * W[0, i] + y1 * W[1, i] + y2 * W[2, i])
        cab[k] = i
        side[k] = 0 if g >= 0.0 else 1
        k += 1


@njit(cache=True, error_model="numpy")
def _unfixed(W, G):
    """True when no cable can be fixed by the statics: every leverage ``W_i^T (W W^T)^-1 W_i``
    (1 - |N_i|^2) clearly below 1. ``G`` = W W^T."""
    n = W.shape[1]
    a, b, c = G[0, 0], G[0, 1], G[0, 2]
    e, f, k = G[1, 1], G[1, 2], G[2, 2]
    A0 = e * k - f * f
    A1 = c * f - b * k
    A2 = b * f - c * e
    B1 = a * k - c * c
    B2 = b * c - a * f
    C2 = a * e - b * b
    det = a * A0 + b * A1 + c * A2
    if not det > 0.0:
        return False
    for i in range(n):
        x0, x1, x2 = W[0, i], W[1, i], W[2, i]
        q = (A0 * x0 * x0 + B1 * x1 * x1 + C2 * x2 * x2
             + 2.0 * (A1 * x0 * x1 + A2 * x0 * x2 + B2 * x1 * x2)) / det
        if not q < 1.0 - 1e-6:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _min_dual(W, w, lo, hi, B, side, isb, dj, Mi, xb, t, maxit, nit):
    """min sum t s.t. W t = -w, lo <= t <= hi by the dual simplex method for bounded variables
    (every basis is dual feasible once each nonbasic cable sits at the bound its reduced cost
    asks for: Koberstein, "The dual simplex method, techniques for a fast and stable
    implementation", PhD thesis, Paderborn 2005), from the basic cables ``B`` (3,),
    each iteration re-solved from its 3 x 3 basis ``W_B``. Fills ``t`` and ``side`` (0 lower,
    1 upper, nonbasic cables); returns the iterations, or -1 singular basis, -2 infeasible,
    -3 iteration limit; ``nit[0]`` the bases solved."""
    n = W.shape[1]
    nit[0] = 0
    for i in range(n):
        isb[i] = False
    for q in range(3):
        isb[B[q]] = True
    for it in range(maxit):
        b0, b1, b2 = B[0], B[1], B[2]
        a, bb, c = W[0, b0], W[0, b1], W[0, b2]
        d, e, f = W[1, b0], W[1, b1], W[1, b2]
        g, h, k = W[2, b0], W[2, b1], W[2, b2]
        A0 = e * k - f * h
        A1 = f * g - d * k
        A2 = d * h - e * g
        det = a * A0 + bb * A1 + c * A2
        n0 = math.sqrt(a * a + d * d + g * g)
        n1 = math.sqrt(bb * bb + e * e + h * h)
        n2 = math.sqrt(c * c + f * f + k * k)
        if not abs(det) > 1e-9 * n0 * n1 * n2:
            return -1
        nit[0] = it + 1
        inv = 1.0 / det
        Mi[0, 0] = A0 * inv
        Mi[0, 1] = (c * h - bb * k) * inv
        Mi[0, 2] = (bb * f - c * e) * inv
        Mi[1, 0] = A1 * inv
        Mi[1, 1] = (a * k - c * g) * inv
        Mi[1, 2] = (c * d - a * f) * inv
        Mi[2, 0] = A2 * inv
        Mi[2, 1] = (bb * g - a * h) * inv
        Mi[2, 2] = (a * e - bb * d) * inv
        # W_B^T y = 1: y = Mi^T 1
        y0 = Mi[0, 0] + Mi[1, 0] + Mi[2, 0]
        y1 = Mi[0, 1] + Mi[1, 1] + Mi[2, 1]
        y2 = Mi[0, 2] + Mi[1, 2] + Mi[2, 2]
        r0 = -w[0]
        r1 = -w[1]
        r2 = -w[2]
        for j in range(n):
            if isb[j]:
                continue
            dd = 1.0 - (W[0, j] * y0 + W[1, j] * y1 + W[2, j] * y2)
            dj[j] = dd
            if dd > 1e-12:
                side[j] = 0
            elif dd < -1e-12:
                side[j] = 1
            tj = lo[j] if side[j] == 0 else hi[j]
            t[j] = tj
            r0 -= W[0, j] * tj
            r1 -= W[1, j] * tj
            r2 -= W[2, j] * tj
        xb[0] = Mi[0, 0] * r0 + Mi[0, 1] * r1 + Mi[0, 2] * r2
        xb[1] = Mi[1, 0] * r0 + Mi[1, 1] * r1 + Mi[1, 2] * r2
        xb[2] = Mi[2, 0] * r0 + Mi[2, 1] * r1 + Mi[2, 2] * r2
        rq = -1
        worst = 0.0
        below = False
        for q in range(3):
            i = B[q]
            ptol = 1e-13 * (1.0 + abs(lo[i]) + abs(hi[i]))
            if xb[q] < lo[i] - ptol and lo[i] - xb[q] > worst:
                worst = lo[i] - xb[q]
                rq = q
                below = True
            elif xb[q] > hi[i] + ptol and xb[q] - hi[i] > worst:
                worst = xb[q] - hi[i]
                rq = q
                below = False
        if rq < 0:
            for q in range(3):
                i = B[q]
                t[i] = min(max(xb[q], lo[i]), hi[i])
            return it
        # ratio test on row rq of W_B^-1 W_N
        m0, m1, m2 = Mi[rq, 0], Mi[rq, 1], Mi[rq, 2]
        mn = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        jq = -1
        best = np.inf
        bal = 0.0
        for j in range(n):
            if isb[j]:
                continue
            al = m0 * W[0, j] + m1 * W[1, j] + m2 * W[2, j]
            wn = math.sqrt(W[0, j] * W[0, j] + W[1, j] * W[1, j] + W[2, j] * W[2, j])
            if not abs(al) > 1e-11 * mn * wn:
                continue
            up = side[j] == 0
            if below:
                ok = (al < 0.0) if up else (al > 0.0)
            else:
                ok = (al > 0.0) if up else (al < 0.0)
            if not ok:
                continue
            ratio = abs(dj[j]) / abs(al)
            if ratio < best or (ratio == best and abs(al) > bal):
                best = ratio
                bal = abs(al)
                jq = j
        if jq < 0:
            return -2
        i = B[rq]
        isb[i] = False
        side[i] = 0 if below else 1
        isb[jq] = True
        B[rq] = jq
    return -3


@njit(cache=True, error_model="numpy")
def _basics_of(cab, na, mark, B):
    """The three cables not in ``cab[:na]`` into ``B`` (left alone unless exactly three)."""
    n = mark.shape[0]
    for i in range(n):
        mark[i] = 0
    for a in range(na):
        mark[cab[a]] = 1
    k = 0
    for i in range(n):
        if mark[i] == 0:
            k += 1
    if k != 3:
        return
    k = 0
    for i in range(n):
        if mark[i] == 0:
            B[k] = i
            k += 1


@njit(error_model="numpy", inline="always")
def _gram_det(W, G):
    """Fill ``G = W W^T`` (3, 3); return ``(det G, max |W|)``."""
    n = W.shape[1]
    scale = 0.0
    for r in range(3):
        for q in range(r, 3):
            acc = 0.0
            for i in range(n):
                acc += W[r, i] * W[q, i]
            G[r, q] = acc
            G[q, r] = acc
        for i in range(n):
            scale = max(scale, abs(W[r, i]))
    det = (G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
           - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
           + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]))
    return det, scale


@njit(cache=True, error_model="numpy")
def _cold_margin(W, w, lo, hi, G, v, res, cab, side, mark, M, rhs, sol, tm):
    """The margin of a pose in tension space (see above). Returns (code, s, f): code 1 done
    (``tm`` the max-margin tensions, ``cab``/``side`` its basis, ``res`` the scan), 0 go the
    null-space way."""
    n = W.shape[1]
    # rank and finiteness, with room on the null-space path's test (its own round-off)
    det, scale = _gram_det(W, G)
    if not (np.isfinite(scale) and np.isfinite(w[0] + w[1] + w[2])):
        return 0, 0.0, False
    if not (det > 0.0 and math.sqrt(det) > 1e3 * NULL_RTOL * max(scale ** 3, 1e-300)):
        return 0, 0.0, False
    if not _pair_scan(W, w, lo, hi, v, res):
        return 0, 0.0, False
    a = int(res[1])
    b = int(res[2])
    _pair_basis(W, a, b, res[3], cab, side)
    ok, s = _margin_fast(W, w, lo, hi, cab, side, n - 2, mark, M, rhs, sol, tm)
    if not ok:
        return 0, 0.0, False
    sc = max(1.0, abs(res[0]))
    if not abs(s - res[0]) <= 1e-11 * sc:
        return 0, 0.0, False
    f = s >= -TENSION_TOL
    if not f and not _unfixed(W, G):
        return 0, 0.0, False  # reasons 2 and 3 need the null space
    return 1, s, f


@njit(cache=True, error_model="numpy")
def _gram_rank(W, G):
    """``G = W W^T``; True when W has rank 3 by the test of the null-space path
    (``sqrt(det(W W^T)) = |det R| > NULL_RTOL max|W|^3``, the n = 4 kernel's test)."""
    det, scale = _gram_det(W, G)
    return det > 0.0 and math.sqrt(det) > NULL_RTOL * max(scale ** 3, 1e-300)


@njit(cache=True, error_model="numpy")
def _prepare(W, wk, lo, hi, At, V, Q, tp, Am, bm, Al, Ac, use, fixed, cl):
    """Null space and the programs' rows for one pose. Returns (code, any_fixed, below,
    above, flat_min): code 0 ready, 4 singular W, 5 non-finite input. Fixed cables (no
    null-space component) leave the programs and decide reasons 2 and 3, as for n = 4."""
    n = W.shape[1]
    r = n - 3
    det, scale = null_space(W, wk, At, V, Q, tp)
    ok_in = np.isfinite(det) and np.isfinite(wk[0] + wk[1] + wk[2])
    if not ok_in:
        return 5, False, False, False, np.inf
    if det <= NULL_RTOL * max(scale ** 3, 1e-300):
        return 4, False, False, False, np.inf
    below = False
    above = False
    any_fixed = False
    flat_min = np.inf
    for i in range(n):
        rn = 0.0
        for j in range(r):
            rn += Q[i, 3 + j] * Q[i, 3 + j]
        fixed[i] = math.sqrt(rn) <= NULL_RTOL
        use[2 * i] = not fixed[i]
        use[2 * i + 1] = not fixed[i]
        for j in range(r):
            v = Q[i, 3 + j]
            Am[2 * i, j] = -v
            Am[2 * i + 1, j] = v
            Al[2 * i, j] = -v
            Al[2 * i + 1, j] = v
            Ac[i, j] = -v
        Am[2 * i, r] = 1.0
        Am[2 * i + 1, r] = 1.0
        Ac[i, r] = 1.0
        bm[2 * i] = tp[i] - lo[i]
        bm[2 * i + 1] = hi[i] - tp[i]
        if fixed[i]:
            any_fixed = True
            if tp[i] < lo[i] - TENSION_TOL:
                below = True
            if tp[i] > hi[i] + TENSION_TOL:
                above = True
            flat_min = min(flat_min, min(tp[i] - lo[i], hi[i] - tp[i]))
    for j in range(r):
        s1 = 0.0
        for i in range(n):
            s1 += Q[i, 3 + j]
        Ac[n, j] = s1
        cl[j] = -s1  # minimum total tension: maximise -1^T N lam
    Ac[n, r] = 0.0
    return 0, any_fixed, below, above, flat_min


@njit(cache=True, error_model="numpy")
def _to_cables(ws, k, cab, side):
    """Working-set rows (2 i: lower bound of cable i, 2 i + 1: upper) as cables and sides;
    False when a cable appears twice."""
    for a in range(k):
        cab[a] = ws[a] // 2
        side[a] = ws[a] % 2
        for b in range(a):
            if cab[b] == cab[a]:
                return False
    return True


@njit(cache=True, error_model="numpy")
def _lam_of(Q, tp, t, r, x):
    """Null-space coordinates of the tensions ``t``: ``x = N^T (t - t_p)``."""
    n = Q.shape[0]
    for j in range(r):
        acc = 0.0
        for i in range(n):
            acc += Q[i, 3 + j] * (t[i] - tp[i])
        x[j] = acc


@njit(cache=True, error_model="numpy")
def _t_of(Q, tp, x, r, t):
    """Tensions of the null-space coordinates ``x``: ``t = t_p + N x``."""
    n = Q.shape[0]
    for i in range(n):
        acc = tp[i]
        for j in range(r):
            acc += Q[i, 3 + j] * x[j]
        t[i] = acc


@njit(cache=True, error_model="numpy")
def _tensions_core(poses, wrenches, anchors, attachments, given, Ws, lo, hi, los, his, method,
                   prevs, full, warm, T, feasible, closure, reason, margin, iters):
    """The body of :func:`tensions_batch` and :func:`tensions_batch_w`: the structure matrix
    of each pose from the straight cables at ``poses``, or (``given``) ``Ws[k]`` (N, 3, n)
    with the bounds ``los[k], his[k]`` (N, n) instead of ``lo, hi`` (n,)."""
    N = wrenches.shape[0]
    n = lo.shape[0]
    lo_k = lo.copy()
    hi_k = hi.copy()
    r = n - 3
    d = r + 1
    m = 2 * n
    W = np.empty((3, n))
    L = np.empty(n)
    At = np.empty((n, 3))
    V = np.empty((3, n))
    Q = np.empty((n, n))
    tp = np.empty(n)
    Am = np.empty((m, d))  # margin rows: lower -N_i lam + s <= tp_i - lo_i, upper N_i lam + s
    bm = np.empty(m)
    Al = np.empty((m, r))  # the bounds alone (min, closest): -N_i lam <= .., N_i lam <= ..
    Ac = np.empty((n + 1, d))  # closure: -N_i lam + s <= 0, 1^T N lam <= 1
    bc = np.zeros(n + 1)
    bc[n] = 1.0
    use = np.zeros(m, np.bool_)
    usec = np.ones(n + 1, np.bool_)
    inws = np.zeros(m + 1, np.bool_)
    Qw = np.empty((d, d))
    Lw = np.empty((d, d))
    x = np.empty(d)
    xl = np.empty(d)
    x0 = np.empty(d)
    y = np.empty(d)
    yv = np.empty(d)
    p = np.empty(d)
    z = np.empty(d)
    mu = np.empty(d)
    g = np.empty(d)
    c = np.empty(d)
    cl = np.empty(d)
    t = np.empty(n)
    tm = np.empty(n)
    tc = np.empty(n)
    wk = np.empty(3)
    fixed = np.zeros(n, np.bool_)
    mark = np.empty(n, np.int64)
    G = np.empty((3, 3))
    M = np.empty((3, 3))
    rhs = np.empty(3)
    sol = np.empty(3)
    y3 = np.empty(3)
    res = np.empty(m + 1)
    ap = np.empty(m + 1)
    ws_m = np.zeros(d, np.int64)
    ws_l = np.zeros(d, np.int64)
    ws_c = np.zeros(d, np.int64)
    ws_q = np.zeros(d, np.int64)
    am_cab = np.zeros(d, np.int64)
    am_side = np.zeros(d, np.int64)
    al_cab = np.zeros(d, np.int64)
    al_side = np.zeros(d, np.int64)
    am_ok = False
    al_ok = False
    tc_ok = False
    # cold poses in tension space: the pair scan's results, the minimum-tension basis (kept
    # from pose to pose: the dual simplex's start) and its work arrays
    vv = np.empty(3)
    scan = np.empty(8)
    mB = np.empty(3, np.int64)
    mB[0] = 0
    mB[1] = 1
    mB[2] = 2
    mside = np.zeros(n, np.int64)
    isb = np.zeros(n, np.bool_)
    dj = np.empty(n)
    Mi = np.empty((3, 3))
    xb3 = np.empty(3)
    nit = np.zeros(1, np.int64)
    zero3 = np.zeros(3)
    lo0 = np.zeros(n)
    hi1 = np.ones(n)
    bx_cab = np.zeros(d, np.int64)
    bx_side = np.zeros(d, np.int64)
    # warm checks pay along a path; over unrelated poses they fail: tried while they mostly
    # hold (a running success rate), else once every 16 poses
    rate = 1.0
    want_warm = warm
    for kp in range(N):
        warm = want_warm and (rate > 0.25 or kp % 16 == 0)
        if given:
            for a in range(3):
                for i in range(n):
                    W[a, i] = Ws[kp, a, i]
        else:
            structure_matrix_pose(anchors, attachments, poses[kp, 0], poses[kp, 1],
                                  poses[kp, 2], W, L)
        if given:
            for i in range(n):
                lo_k[i] = los[kp, i]
                hi_k[i] = his[kp, i]
        for i in range(3):
            wk[i] = wrenches[kp, i]
        it_used = 0
        ready = False  # null space and rows of this pose computed
        any_fixed = False
        rank_ok = warm and (am_ok or tc_ok) and _gram_rank(W, G)
        # 1. margin: max s over (lam, s)
        fast = False
        if rank_ok and am_ok:
            fast, s = _margin_fast(W, wk, lo_k, hi_k, am_cab, am_side, d, mark, M, rhs, sol, tm)
            fast = fast and s >= -TENSION_TOL
        if rank_ok and am_ok:
            rate = 0.9 * rate + (0.1 if fast else 0.0)
        cold = 0
        if not fast:
            cold, s, f = _cold_margin(W, wk, lo_k, hi_k, G, vv, scan, am_cab, am_side, mark, M,
                                      rhs, sol, tm)
            if cold == 1:
                am_ok = True
                it_used += 1
                mg = s
                rs = 0 if f else 1
                status = STATUS_OK
        if fast:
            mg = s
            f = True
            rs = 0
            status = STATUS_OK
        elif cold == 1:
            pass
        else:
            code, any_fixed, below, above, flat_min = _prepare(W, wk, lo_k, hi_k, At, V, Q, tp,
                                                               Am, bm, Al, Ac, use, fixed, cl)
            if code != 0:
                feasible[kp] = False
                closure[kp] = False
                reason[kp] = code
                margin[kp] = -np.inf
                if full:
                    for i in range(n):
                        T[kp, i] = np.nan
                iters[kp] = 0
                am_ok = al_ok = tc_ok = False
                continue
            ready = True
            for j in range(r):
                c[j] = 0.0
            c[r] = 1.0
            k = -1
            if warm and am_ok:
                k = _warm_vertex(Am, bm, use, m, d, ws_m, d, inws, Qw, Lw, y, yv, TENSION_TOL)
            if k > 0:
                for j in range(d):
                    x[j] = y[j]
            else:
                for j in range(r):
                    x[j] = y[j] if k == 0 else 0.0
                _lower_s(Am, bm, use, m, r, x)
                k = 0
            status, k, it = lp_max(Am, bm, use, m, d, c, x, ws_m, inws, k, Qw, Lw, p, z, mu,
                                   False, 0, res, ap)
            it_used += it
            if status == STATUS_OK and k == d:
                _vertex(bm, ws_m, k, Qw, Lw, d, x, yv)
            am_ok = status == STATUS_OK and k == d and _to_cables(ws_m, k, am_cab, am_side)
            for i in range(m):
                inws[i] = False
            s = _lower_s(Am, bm, use, m, r, x)
            mg = min(s, flat_min)
            f = status == STATUS_OK and mg >= -TENSION_TOL and not (below or above)
            rs = 0
            if status != STATUS_OK:
                rs = 5
            elif not f:
                rs = 1
                if below:
                    rs = 2
                if above:
                    rs = 3
            _t_of(Q, tp, x, r, tm)
        # 2. wrench closure: a strictly positive null-space vector
        cf = False
        if rank_ok and tc_ok:
            cf = _closure_fast(W, tc, M, rhs, sol)
        tc_ok = cf
        decided = cf
        if not cf and cold == 1:
            sbox = scan[4]
            if sbox > n * CLOSURE_TOL * (1.0 + 1e-6):
                cf = True
                decided = True
                if warm:  # the box program's vertex: a positive null-space vector
                    _pair_basis(W, int(scan[5]), int(scan[6]), scan[7], bx_cab, bx_side)
                    okb, sb2 = _margin_fast(W, zero3, lo0, hi1, bx_cab, bx_side, n - 2, mark,
                                            M, rhs, sol, tc)
                    if okb and sb2 > 0.0:
                        tot = 0.0
                        for i in range(n):
                            tot += tc[i]
                        for i in range(n):
                            tc[i] /= tot
                        tc_ok = True
            elif sbox <= CLOSURE_TOL * (1.0 - 1e-6):
                decided = True
        if not decided:
            if not ready:
                code, any_fixed, below, above, flat_min = _prepare(
                    W, wk, lo_k, hi_k, At, V, Q, tp, Am, bm, Al, Ac, use, fixed, cl)
                ready = True
            if not any_fixed:
                sc = 0.0
                for j in range(r):
                    sc += Ac[n, j] * Ac[n, j]
                for j in range(r):
                    c[j] = 0.0
                c[r] = 1.0
                for i in range(n + 1):
                    inws[i] = False
                for j in range(r):
                    xl[j] = Ac[n, j] / sc if sc > 1e-24 else 0.0
                _lower_s(Ac, bc, usec, n, r, xl)
                # along a path, to the optimum: the most robust certificate for the next poses
                st2, k, it = lp_max(Ac, bc, usec, n + 1, d, c, xl, ws_c, inws, 0, Qw, Lw, p, z,
                                    mu, not warm, r, res, ap)
                it_used += it
                for i in range(n + 1):
                    inws[i] = False
                cf = xl[r] > CLOSURE_TOL
                if cf and warm:
                    _t_of(Q, tp, xl, r, tc)
                    tot = 0.0
                    for i in range(n):
                        tc[i] -= tp[i]
                        tot += tc[i]
                    for i in range(n):
                        tc[i] /= tot
                    tc_ok = True
        feasible[kp] = f
        closure[kp] = cf
        reason[kp] = rs
        margin[kp] = mg if status == STATUS_OK else -np.inf
        iters[kp] = it_used
        if not full:
            continue
        if status != STATUS_OK:
            for i in range(n):
                T[kp, i] = np.nan
            continue
        # 3. the chosen solution
        if not f or method == 1:
            for i in range(n):
                t[i] = min(max(tm[i], lo_k[i]), hi_k[i]) if f else tm[i]
        elif method == 0 and warm and al_ok and _min_fast(W, wk, lo_k, hi_k, al_cab, al_side, r,
                                                          mark, M, rhs, sol, y3, t):
            _basics_of(al_cab, r, mark, mB)
        elif method == 0 and not (ready and any_fixed) and _min_dual(
                W, wk, lo_k, hi_k, mB, mside, isb, dj, Mi, xb3, t, 6 * n, nit) >= 0:
            it_used += nit[0]
            iters[kp] = it_used
            k = 0
            for i in range(n):
                if not isb[i]:
                    al_cab[k] = i
                    al_side[k] = mside[i]
                    k += 1
            al_ok = True
        else:
            if not ready:
                code, any_fixed, below, above, flat_min = _prepare(
                    W, wk, lo_k, hi_k, At, V, Q, tp, Am, bm, Al, Ac, use, fixed, cl)
                ready = True
            _lam_of(Q, tp, tm, r, x)
            for j in range(r):
                xl[j] = x[j]
            kq = 0
            if method == 0:
                k = -1
                if warm and al_ok:
                    k = _warm_vertex(Al, bm, use, m, r, ws_l, r, inws, Qw, Lw, y, yv,
                                     TENSION_TOL)
                if k > 0:
                    for j in range(r):
                        xl[j] = y[j]
                else:
                    k = 0
                st3, k, it = lp_max(Al, bm, use, m, r, cl, xl, ws_l, inws, k, Qw, Lw, p, z, mu,
                                    False, 0, res, ap)
                it_used += it
                if st3 == STATUS_OK and k == r:
                    _vertex(bm, ws_l, k, Qw, Lw, r, xl, yv)
                if st3 != STATUS_OK:  # keep the margin solution
                    for j in range(r):
                        xl[j] = x[j]
                    k = 0
                al_ok = (st3 == STATUS_OK and k == r
                         and _to_cables(ws_l, k, al_cab, al_side))
                if al_ok:
                    _basics_of(al_cab, r, mark, mB)
                for j in range(k):
                    ws_q[j] = ws_l[j]
                kq = k
            else:
                for j in range(r):
                    acc = 0.0
                    for i in range(n):
                        acc += Q[i, 3 + j] * (prevs[kp, i] - tp[i])
                    x0[j] = acc
                st4, kq, it = qp_project(Al, bm, use, m, r, x0, xl, ws_q, inws, 0, Qw, Lw, g,
                                         p, z, mu, res, ap)
                it_used += it
                if st4 != STATUS_OK:
                    for j in range(r):
                        xl[j] = x[j]
                    kq = 0
            for i in range(m):
                inws[i] = False
            _t_of(Q, tp, xl, r, t)
            for j in range(kq):  # cables on a bound: exactly on it
                i = ws_q[j] // 2
                t[i] = lo_k[i] if ws_q[j] % 2 == 0 else hi_k[i]
            for i in range(n):
                t[i] = min(max(t[i], lo_k[i]), hi_k[i])
            iters[kp] = it_used
        for i in range(n):
            T[kp, i] = t[i]


@njit(cache=True, error_model="numpy")
def tensions_batch(poses, wrenches, anchors, attachments, lo, hi, method, prevs, full,
                   warm, T, feasible, closure, reason, margin, iters):
    """Tension distribution of an n-cable platform (n >= 4) over poses (N, 3) with wrenches
    (N, 3); ``prevs`` (N, n) read for method 2 (closest) only, any (1, n) otherwise.

    ``method`` 0 min total tension, 1 max margin ("mid"), 2 closest to ``prevs``. ``full``:
    compute the tensions (``T`` (N, n)); otherwise only feasibility, closure and margin (a
    motion check: no minimum-tension program; ``T`` may be a (1, n) placeholder). ``warm``:
    start each pose from the previous pose's optimal vertices (along a path). Fills
    feasible, closure (N,) bool, reason (N,) int (statics.REASONS), margin (N,) N, and
    ``iters`` (N,) int, the iterations spent: null-space active-set iterations, plus one for a
    pair scan and one per dual-simplex basis on cold poses (0: every warm check held)."""
    n = anchors.shape[0]
    _tensions_core(poses, wrenches, anchors, attachments, False, np.empty((1, 3, n)), lo, hi,
                   np.empty((1, n)), np.empty((1, n)), method, prevs, full, warm, T,
                   feasible, closure, reason, margin, iters)


@njit(cache=True, error_model="numpy")
def tensions_batch_w(Ws, wrenches, los, his, method, prevs, full, warm, T, feasible,
                     closure, reason, margin, iters):
    """:func:`tensions_batch` with a given structure matrix per pose, ``Ws`` (N, 3, n), and
    bounds per pose, ``los, his`` (N, n), N: the distribution for cables whose directions
    are not their chords (sagging cables, :mod:`cablescaffold.model.equilibrium`)."""
    n = Ws.shape[2]
    _tensions_core(np.empty((1, 3)), wrenches, np.empty((n, 2)), np.empty((n, 2)), True, Ws,
                   los[0].copy(), his[0].copy(), los, his, method, prevs, full, warm, T,
                   feasible, closure, reason, margin, iters)
