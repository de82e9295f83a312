"""Statics: cable tension distribution, wrench closure, slack cables.

For a pose and an external wrench ``w`` on the platform (gravity by default) the tensions solve
``W t + w = 0`` with ``t_min <= t <= t_max`` (``W`` from :func:`kinematics.structure_matrix`).

* ``n = 3``: one solution, feasible or not.
* ``n = 4`` (one degree of redundancy): ``t = t_p + lam h`` with ``h`` spanning the null space
  of ``W`` (the generalised cross product of its rows); every bound is an interval of ``lam``,
  and their intersection is exact. Vectorised over poses.
* ``n > 4``: the same programs in the null space ``t = t_p + N lam`` (``N`` orthonormal,
  ``n - 3`` columns), solved by a compiled active-set method per pose, warm-started along a
  path (:mod:`cablescaffold.model.tension_lp`, which cites the methods). The scipy (HiGHS)
  programs of earlier releases stay as the reference the tests compare against
  (:func:`_tensions_highs`).

Methods of choosing one solution: ``"min"`` (least total tension, the default: the paper's "one
cord unloaded", a cable sits at its lower bound), ``"mid"`` (the centre of the feasible
interval; for ``n > 4`` the solution farthest from every bound), ``"closest"`` (nearest to a
previous solution, for continuity along a path).

Wrench closure: positive tensions can balance any wrench, i.e. ``W`` has rank 3 and a strictly
positive null-space vector exists.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from .kernels import NULL_RTOL, TENSION_TOL
from .kinematics import structure_matrix
from .rig import Rig

__all__ = ["TensionResult", "tensions", "resting_tensions", "wrench_closure", "METHODS", "REASONS",
           "platform_wrench", "at_lower_bound", "slack", "SLACK_RTOL"]

METHODS = ("min", "mid", "closest")

# TENSION_TOL: feasibility tolerance on tensions, N (round-off on W t for tensions up to 1e3 N
# is about 1e-12 N). NULL_RTOL: relative size below which a null-space component counts as
# zero, and below which W counts as rank deficient. Shared with the compiled kernels.

# A cable counts as at its lower bound within this fraction of max(1 N, t_max) above it; with a
# bound of zero, as slack. The one slack threshold of the package: the tension distribution's
# slack cables, the simulation's slack events and the figures' slack cords all use it
# (at_lower_bound, slack). 1e-7 of the 80 N rating of the paper rig is 8 uN: far below any
# tension that holds the platform, far above the kernel's round-off (1e-12 N).
SLACK_RTOL = 1e-7

# Reason codes of an infeasible result (per pose).
REASONS = {
    0: "feasible",
    1: "empty interval: the lower bound of one cable and the upper bound of another conflict",
    2: "a cable is forced below t_min (no redundancy left to lift it)",
    3: "a cable is forced above t_max (no redundancy left to relieve it)",
    4: "singular structure matrix: the cables cannot balance the wrench at this pose",
    5: "no solution of the tension program",
    6: "a cable cannot hold the pose: no catenary through its anchor and attachment carries "
       "the tension the platform needs (it would hang slack)",
    7: "the sagging cables' directions and the tensions do not settle (the fixed point of "
       "the sag-aware distribution oscillates: a pose at the edge of the workspace)",
}


def platform_wrench(rig: Rig, accelerations=None) -> np.ndarray:
    """The wrench the cables must balance: the platform's weight (:attr:`Rig.weight`, the one
    gravity wrench of the package), plus the inertial (d'Alembert) wrench of its acceleration.

    Parameters
    ----------
    rig : Rig
    accelerations : array_like, shape (..., 3), (m/s^2, m/s^2, rad/s^2), optional
        Platform acceleration; none: the weight alone, shape (3,).

    Returns
    -------
    ndarray, shape (3,) or (..., 3), (N, N, N*m)
        ``(-m a_x, -m a_y - m g, -I alpha)``, so that ``W t + w = 0``.
    """
    g = rig.weight
    if accelerations is None:
        return g.copy()
    acc = np.asarray(accelerations, float)
    w = np.empty(acc.shape)  # column by column
    np.multiply(-rig.mass, acc[..., 0], out=w[..., 0])
    np.multiply(-rig.mass, acc[..., 1], out=w[..., 1])
    np.multiply(-rig.inertia, acc[..., 2], out=w[..., 2])
    for j in range(3):  # the weight's non-zero components only (one pass fewer each)
        if g[j] != 0.0:
            w[..., j] += g[j]
    return w


def at_lower_bound(tensions, lo, hi) -> np.ndarray:
    """Cables at their lower bound (within ``SLACK_RTOL * max(1 N, hi)``).

    Parameters
    ----------
    tensions : array_like, shape (..., n), N
    lo, hi : array_like, broadcastable to (..., n), N
        Tension bounds.

    Returns
    -------
    ndarray of bool, shape (..., n)
    """
    return np.asarray(tensions) <= lo + SLACK_RTOL * np.maximum(1.0, hi)


def slack(rig: Rig, tensions) -> np.ndarray:
    """Cables that carry no load: tension at zero (:func:`at_lower_bound` with a zero bound).

    Parameters
    ----------
    rig : Rig
    tensions : array_like, shape (..., n), N

    Returns
    -------
    ndarray of bool, shape (..., n)
    """
    return at_lower_bound(tensions, 0.0, rig.t_max)


@dataclass(frozen=True)
class TensionResult:
    """Tension distribution for one pose or a batch of poses.

    Attributes
    ----------
    tensions : ndarray, shape (..., n), N
        Chosen tensions (the least-violating choice where infeasible; NaN where singular).
    feasible : ndarray of bool, shape (...)
        Whether tensions within [t_min, t_max] balance the wrench.
    wrench_closure : ndarray of bool, shape (...)
        Whether the pose is in the wrench-closure workspace.
    slack : ndarray of bool, shape (..., n)
        Cables at their lower bound in the chosen solution.
    reason : ndarray of int, shape (...)
        0 when feasible, else a key of :data:`REASONS`.
    interval : ndarray, shape (..., 2), N
        ``(lam_lo, lam_hi)`` of the null-space coordinate (n = 4; NaN otherwise).
    null_vector : ndarray, shape (..., n)
        Unit null-space vector ``h`` of ``W`` (n = 4; NaN otherwise), sign fixed so that
        ``sum(h) >= 0``.
    margin : ndarray, shape (...), N
        Largest achievable distance of every tension from its bounds,
        ``max over solutions of min_i min(t_i - t_min_i, t_max_i - t_i)``; negative where
        infeasible (by how much the bounds are missed).
    method : str
    cables : CableStates or None
        For a rig with sagging cables, every cable's unstrained length, chord, end tensions,
        sag and end angles at the solution (:mod:`cablescaffold.model.equilibrium`); None
        for straight cables (:func:`cablescaffold.model.equilibrium.solve_inverse` gives
        them for any rig).
    """

    tensions: np.ndarray
    feasible: np.ndarray
    wrench_closure: np.ndarray
    slack: np.ndarray
    reason: np.ndarray
    interval: np.ndarray
    null_vector: np.ndarray
    margin: np.ndarray
    method: str
    cables: object = None

    @property
    def slack_cables(self) -> list:
        """1-based numbers of the cables at their lower bound (a list per pose for batches)."""
        s = np.asarray(self.slack)
        if s.ndim == 1:
            return [int(i) + 1 for i in np.flatnonzero(s)]
        return [[int(i) + 1 for i in np.flatnonzero(row)] for row in s.reshape(-1, s.shape[-1])]

    @property
    def why(self):
        """Reason text (a string for one pose, a list for a batch)."""
        r = np.asarray(self.reason)
        if r.ndim == 0:
            return REASONS[int(r)]
        return [REASONS[int(v)] for v in r.ravel()]


def _bounds(rig: Rig, t_min, t_max) -> tuple[np.ndarray, np.ndarray]:
    """The tension bounds (n,), N: the rig's (``t_min`` and :attr:`Rig.tension_limit`, the
    torque limit and the cable's working load) unless given."""
    lo = rig.t_min if t_min is None else np.broadcast_to(np.asarray(t_min, float), (rig.n,))
    hi = (rig.tension_limit if t_max is None
          else np.broadcast_to(np.asarray(t_max, float), (rig.n,)))
    lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
    if np.any(~np.isfinite(lo)) or np.any(np.asarray(hi) <= lo):
        raise InputError("t_min/t_max: need finite t_min < t_max for every cable", "t_min")
    return np.asarray(lo, float), np.asarray(hi, float)


def tensions(
    rig: Rig,
    pose,
    wrench=None,
    method: str = "min",
    previous=None,
    t_min=None,
    t_max=None,
) -> TensionResult:
    """Tension distribution that balances ``wrench`` at ``pose`` within the tension bounds.

    Parameters
    ----------
    rig : Rig
    pose : array_like, shape (..., 3), (m, m, rad)
    wrench : array_like, shape (3,) or (..., 3), (N, N, N*m), optional
        External wrench on the platform (force x, y and moment); default gravity.
    method : {"min", "mid", "closest"}
        Choice among feasible solutions (see the module docstring).
    previous : array_like, shape (..., n), N
        Previous tensions, required for ``method="closest"``.
    t_min, t_max : array_like, shape (n,), N, optional
        Bounds overriding the rig's.

    Returns
    -------
    TensionResult

    Examples
    --------
    >>> from cablescaffold import load_rig
    >>> res = tensions(load_rig("paper"), [0.15, 0.35, 0.0])
    >>> bool(res.feasible), res.slack_cables  # a lower cord unloads, not an upper one
    (True, [4])
    """
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)}, got {method!r}",
                         "method")
    if method == "closest" and previous is None:
        raise InputError("previous: method 'closest' needs the previous tensions", "previous")
    lo, hi = _bounds(rig, t_min, t_max)
    pose = np.asarray(pose, float)
    if pose.ndim == 0 or pose.shape[-1] != 3:
        raise InputError(f"pose: expected shape (..., 3) of (x, y, theta), got {pose.shape}",
                         "pose")
    batch = pose.shape[:-1]
    w = platform_wrench(rig) if wrench is None else np.asarray(wrench, float)
    if w.shape[-1:] != (3,):
        raise InputError(f"wrench: expected shape (..., 3), got {w.shape}", "wrench")
    w = np.broadcast_to(w, (*batch, 3))
    prev = None if previous is None else np.broadcast_to(np.asarray(previous, float),
                                                         (*batch, rig.n))
    if rig.sagging:
        from .equilibrium import solve_inverse

        eq = solve_inverse(rig, pose, w, method, prev, t_min, t_max)
        return replace(eq.statics, cables=eq.cables)
    return _tensions_bounded(rig, pose, w, lo, hi, method, prev)


def _tensions_bounded(rig: Rig, pose, w, lo, hi, method, prev) -> TensionResult:
    """The straight cables' distribution with checked bounds (any batch shape)."""
    if rig.n == 4:
        return _tensions4(rig, pose, w, lo, hi, method, prev)
    if rig.n > 4:
        return _tensions_any(rig, pose, w, lo, hi, method, prev)
    return _tensions3(structure_matrix(rig, pose), w, lo, hi, method)


def _tensions_straight(rig: Rig, P, wr, method, prev, t_min, t_max) -> TensionResult:
    """The distribution with the chords' directions (whatever the cable model): the start of
    the sagging cables' fixed point, and the straight cables' answer. Flat (N, 3) poses and
    wrenches."""
    lo, hi = _bounds(rig, t_min, t_max)
    return _tensions_bounded(rig, P, wr, lo, hi, method, prev)


def _tensions_given(Ws, wr, los, his, method, prev, lo, hi) -> TensionResult:
    """The distribution for given structure matrices Ws (N, 3, n) with bounds per pose
    los, his (N, n), N (sagging cables); flat. ``lo, hi`` (n,): the cables' own bounds, for
    the slack flags' scale."""
    from .kernels import METHOD_CODES, tensions4_batch_w

    N, _, n = Ws.shape
    Pr = np.zeros((1, n)) if prev is None else np.ascontiguousarray(prev, float)
    feasible = np.empty(N, bool)
    closure = np.empty(N, bool)
    reason = np.empty(N, np.int64)
    margin = np.empty(N)
    interval = np.full((N, 2), np.nan)
    H = np.full((N, n), np.nan)
    T = np.empty((N, n))
    Ws = np.ascontiguousarray(Ws)
    wr = np.ascontiguousarray(wr, float)
    if n == 4:
        tensions4_batch_w(Ws, wr, los, his, METHOD_CODES[method], Pr, T, H, feasible,
                          closure, reason, interval, margin)
    elif n > 4:
        from .tension_lp import tensions_batch_w

        tensions_batch_w(Ws, wr, los, his, METHOD_CODES[method], Pr, True, True, T,
                         feasible, closure, reason, margin, np.empty(N, np.int64))
    else:
        r3 = _tensions3(Ws, wr, los, his, method)
        return replace(r3, slack=r3.feasible[..., None] & at_lower_bound(r3.tensions, los, hi))
    return TensionResult(
        tensions=T, feasible=feasible, wrench_closure=closure,
        slack=feasible[:, None] & at_lower_bound(T, los, hi), reason=reason,
        interval=interval, null_vector=H, margin=margin, method=method)


def _with_cable_failures(result: TensionResult, failed, code, T, lo, hi) -> TensionResult:
    """``result`` with the poses where a cable's solve failed (``failed`` (N,) bool) made
    infeasible with reason ``code``, and the fixed point's tensions ``T`` (N, n)."""
    feasible = np.asarray(result.feasible) & ~failed
    reason = np.where(failed, code, result.reason)
    margin = np.where(failed, np.minimum(result.margin, -TENSION_TOL), result.margin)
    Tt = np.where(np.isfinite(result.tensions), result.tensions, T)
    return replace(result, tensions=Tt, feasible=feasible, reason=reason, margin=margin,
                   slack=feasible[:, None] & np.asarray(result.slack))


def _flat4(pose, w):
    """Poses and wrenches as the contiguous (N, 3) tables the n = 4 kernel reads."""
    p = np.asarray(pose, float)
    batch = p.shape[:-1]
    P = np.ascontiguousarray(p.reshape(-1, 3))
    Wr = np.ascontiguousarray(np.broadcast_to(w, (*batch, 3)).reshape(-1, 3))
    return batch, P, Wr


def feasibility4(rig: Rig, pose, wrench) -> tuple[np.ndarray, ...]:
    """What a motion check needs of the n = 4 distribution, without the tensions themselves.

    Parameters
    ----------
    rig : Rig
        A rig with four cables.
    pose : ndarray, shape (..., 3), (m, m, rad)
    wrench : ndarray, shape (..., 3), (N, N, N*m)

    Returns
    -------
    feasible, wrench_closure : ndarray of bool, shape (...)
    reason : ndarray of int, shape (...)
    margin : ndarray, shape (...), N
        As the fields of :func:`tensions` (the same kernel, minimum-tension method).
    """
    from .kernels import tensions4_batch

    lo, hi = _bounds(rig, None, None)
    batch, P, Wr = _flat4(pose, w=np.asarray(wrench, float))
    N = P.shape[0]
    feasible = np.empty(N, bool)
    closure = np.empty(N, bool)
    reason = np.empty(N, np.int64)
    margin = np.empty(N)
    skip = np.empty((1, 4))
    tensions4_batch(P, Wr, rig.anchors, rig.attachments, lo, hi, 0, skip, skip, skip,
                    feasible, closure, reason, np.empty((1, 2)), margin)
    return (feasible.reshape(batch), closure.reshape(batch), reason.reshape(batch),
            margin.reshape(batch))


def _run_any(rig, pose, w, lo, hi, method, prev, full):
    """The compiled n-cable kernel (:func:`tension_lp.tensions_batch`) over any batch shape,
    warm-started from pose to pose; flat outputs and the batch shape."""
    from .kernels import METHOD_CODES
    from .tension_lp import tensions_batch

    n = rig.n
    batch, P, Wr = _flat4(pose, w)
    N = P.shape[0]
    Pr = (np.zeros((1, n)) if prev is None
          else np.ascontiguousarray(np.broadcast_to(prev, (*batch, n)).reshape(-1, n)))
    T = np.empty((N, n)) if full else np.empty((1, n))
    feasible = np.empty(N, bool)
    closure = np.empty(N, bool)
    reason = np.empty(N, np.int64)
    margin = np.empty(N)
    iters = np.empty(N, np.int64)
    tensions_batch(P, Wr, rig.anchors, rig.attachments, lo, hi, METHOD_CODES[method], Pr,
                   full, True, T, feasible, closure, reason, margin, iters)
    return batch, T, feasible, closure, reason, margin


def feasibility(rig: Rig, pose, wrench) -> tuple[np.ndarray, ...]:
    """:func:`feasibility4` for any ``n >= 4`` (the exact kernel for four cables, the compiled
    programs of :mod:`~cablescaffold.model.tension_lp` for more): feasible, wrench_closure,
    reason, margin, as the fields of :func:`tensions`, without the tensions."""
    if rig.sagging:
        from .equilibrium import solve_inverse

        res = solve_inverse(rig, pose, wrench=np.broadcast_to(np.asarray(wrench, float),
                                                              np.shape(pose)),
                            with_states=False).statics
        return res.feasible, res.wrench_closure, res.reason, res.margin
    if rig.n == 4:
        return feasibility4(rig, pose, wrench)
    lo, hi = _bounds(rig, None, None)
    batch, _, feasible, closure, reason, margin = _run_any(
        rig, np.asarray(pose, float), np.asarray(wrench, float), lo, hi, "min", None, False)
    return (feasible.reshape(batch), closure.reshape(batch), reason.reshape(batch),
            margin.reshape(batch))


def _tensions_any(rig, pose, w, lo, hi, method, prev) -> TensionResult:
    """n > 4: the compiled active-set programs (any batch shape)."""
    n = rig.n
    batch, T, feasible, closure, reason, margin = _run_any(rig, pose, w, lo, hi, method, prev,
                                                           True)
    T = T.reshape(*batch, n)
    feasible = feasible.reshape(batch)
    return TensionResult(
        tensions=T, feasible=feasible, wrench_closure=closure.reshape(batch),
        slack=feasible[..., None] & at_lower_bound(T, lo, hi),
        reason=reason.reshape(batch), interval=np.full((*batch, 2), np.nan),
        null_vector=np.full((*batch, n), np.nan), margin=margin.reshape(batch), method=method,
    )


def _tensions4(rig, pose, w, lo, hi, method, prev) -> TensionResult:
    """Exact null-space solution for n = 4 (compiled per-pose kernel, any batch shape)."""
    from .kernels import METHOD_CODES, tensions4_batch

    batch, P, Wr = _flat4(pose, w)
    N = P.shape[0]
    Pr = (np.zeros((1, 4)) if prev is None
          else np.ascontiguousarray(np.broadcast_to(prev, (*batch, 4)).reshape(-1, 4)))
    T = np.empty((N, 4))
    H = np.empty((N, 4))
    feasible = np.empty(N, bool)
    closure = np.empty(N, bool)
    reason = np.empty(N, np.int64)
    interval = np.empty((N, 2))
    margin = np.empty(N)
    tensions4_batch(P, Wr, rig.anchors, rig.attachments, lo, hi, METHOD_CODES[method], Pr,
                    T, H, feasible, closure, reason, interval, margin)
    T = T.reshape(*batch, 4)
    feasible = feasible.reshape(batch)
    return TensionResult(
        tensions=T, feasible=feasible, wrench_closure=closure.reshape(batch),
        slack=feasible[..., None] & at_lower_bound(T, lo, hi),
        reason=reason.reshape(batch), interval=interval.reshape(*batch, 2),
        null_vector=H.reshape(*batch, 4), margin=margin.reshape(batch), method=method,
    )


def _tensions3(W, w, lo, hi, method) -> TensionResult:
    batch = W.shape[:-2]
    det = np.linalg.det(W)
    scale = np.max(np.abs(W), axis=(-1, -2)) ** 3
    singular = np.abs(det) <= NULL_RTOL * np.maximum(scale, 1e-300)
    Ws = np.where(singular[..., None, None], np.eye(3), W)
    t = np.linalg.solve(Ws, -w[..., None])[..., 0]
    t = np.where(singular[..., None], np.nan, t)
    below = np.any(t < lo - TENSION_TOL, -1)
    above = np.any(t > hi + TENSION_TOL, -1)
    feasible = ~(below | above | singular)
    margin = np.min(np.minimum(t - lo, hi - t), -1)
    reason = np.where(singular, 4, np.where(below, 2, np.where(above, 3, 0)))
    nan2 = np.full((*batch, 2), np.nan)
    return TensionResult(
        tensions=t, feasible=feasible, wrench_closure=np.zeros(batch, bool),
        slack=feasible[..., None] & at_lower_bound(t, lo, hi),
        reason=reason, interval=nan2, null_vector=np.full_like(t, np.nan),
        margin=np.where(singular, -np.inf, margin), method=method,
    )


def _tensions_highs(W, w, lo, hi, method, prev) -> TensionResult:
    """The reference for any redundancy: one LP/QP per pose with scipy (HiGHS, SLSQP for
    "closest"), ``W`` (..., 3, n). The path of n > 4 before the compiled kernel; kept as the
    oracle of the tests and the benchmark (about 1 ms per program)."""
    from scipy.optimize import linprog, minimize

    batch = W.shape[:-2]
    n = W.shape[-1]
    Wf = W.reshape(-1, 3, n)
    wf = w.reshape(-1, 3)
    pf = None if prev is None else prev.reshape(-1, n)
    T = np.full((Wf.shape[0], n), np.nan)
    feas = np.zeros(Wf.shape[0], bool)
    closure = np.zeros(Wf.shape[0], bool)
    margin = np.full(Wf.shape[0], -np.inf)
    reason = np.zeros(Wf.shape[0], int)
    bounds = list(zip(lo, hi, strict=True))
    for k in range(Wf.shape[0]):
        Wk, wk = Wf[k], wf[k]
        if np.linalg.matrix_rank(Wk) < 3:
            reason[k] = 4
            continue
        # margin LP: max s  s.t. W t = -w, t - s >= lo, t + s <= hi  (variables t, s)
        c = np.zeros(n + 1)
        c[-1] = -1.0
        A_ub = np.block([[-np.eye(n), np.ones((n, 1))], [np.eye(n), np.ones((n, 1))]])
        b_ub = np.concatenate([-lo, hi])
        A_eq = np.hstack([Wk, np.zeros((3, 1))])
        r = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=-wk,
                    bounds=[(None, None)] * (n + 1), method="highs")
        if r.status != 0:
            reason[k] = 5
            continue
        margin[k] = -r.fun
        t_mid = r.x[:n]
        ok = margin[k] >= -TENSION_TOL
        feas[k] = ok
        if not ok:
            reason[k] = 1
            T[k] = t_mid
        elif method == "mid":
            T[k] = t_mid
        elif method == "min":
            r2 = linprog(np.ones(n), A_eq=Wk, b_eq=-wk, bounds=bounds, method="highs")
            T[k] = r2.x if r2.status == 0 else t_mid
        else:
            target = pf[k]
            cons = [{"type": "eq", "fun": lambda t, Wk=Wk, wk=wk: Wk @ t + wk,
                     "jac": lambda t, Wk=Wk: Wk}]
            r3 = minimize(lambda t, g=target: 0.5 * np.sum((t - g) ** 2), t_mid,
                          jac=lambda t, g=target: t - g, bounds=bounds, constraints=cons,
                          method="SLSQP", options={"ftol": 1e-12, "maxiter": 200})
            T[k] = r3.x if r3.success else t_mid
        # closure: max s s.t. W t = 0, t >= s, sum t <= 1
        c2 = np.zeros(n + 1)
        c2[-1] = -1.0
        A2 = np.vstack([np.hstack([-np.eye(n), np.ones((n, 1))]),
                        np.concatenate([np.ones(n), [0.0]])[None]])
        b2 = np.concatenate([np.zeros(n), [1.0]])
        r4 = linprog(c2, A_ub=A2, b_ub=b2, A_eq=np.hstack([Wk, np.zeros((3, 1))]),
                     b_eq=np.zeros(3), bounds=[(None, None)] * (n + 1), method="highs")
        closure[k] = r4.status == 0 and -r4.fun > 1e-9
    T = T.reshape(*batch, n)
    feas = feas.reshape(batch)
    return TensionResult(
        tensions=T, feasible=feas, wrench_closure=closure.reshape(batch),
        slack=feas[..., None] & at_lower_bound(T, lo, hi),
        reason=reason.reshape(batch), interval=np.full((*batch, 2), np.nan),
        null_vector=np.full((*batch, n), np.nan), margin=margin.reshape(batch), method=method,
    )


def resting_tensions(rig: Rig, pose, pretension: float = 0.0) -> np.ndarray:
    """Least tensions holding ``rig`` at rest at ``pose``, each at least ``pretension`` where
    that is feasible, else the least feasible ones; 0 where there are none (the start of a
    plan and of a plant).

    Parameters
    ----------
    rig : Rig
    pose : array_like, shape (3,), (m, m, rad)
    pretension : float, N

    Returns
    -------
    ndarray, shape (n,), N
    """
    res = tensions(rig, pose, t_min=np.maximum(rig.t_min, pretension))
    if not bool(res.feasible):
        res = tensions(rig, pose)
    return np.nan_to_num(res.tensions)


def wrench_closure(rig: Rig, pose) -> np.ndarray:
    """Whether each pose is in the wrench-closure workspace.

    Parameters
    ----------
    rig : Rig
    pose : array_like, shape (..., 3), (m, m, rad)

    Returns
    -------
    ndarray of bool, shape (...)
    """
    return tensions(rig, pose).wrench_closure
