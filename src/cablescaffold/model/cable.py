"""The cable: one concept, two models, compiled per-cable kernels.

Every layer that needs to know what a cable does (kinematics, statics, the plant, planning,
the workspace, drawing) calls this module. A rig names its cable model in its file
(``[cables] model``):

``"straight"``
    The elastic straight cable of the paper's model: massless, along the chord from the
    platform's attachment ``B`` to the frame's anchor ``A``, tension
    ``T = EA (c - L0) / L0`` for a chord ``c`` longer than the unstrained length ``L0``
    (zero otherwise: unilateral).
``"catenary"``
    Irvine's elastic catenary: a cable of weight ``w`` per unstrained length (N/m, from
    ``mass_per_length``) and axial stiffness ``EA`` hangs in the vertical plane under its own
    weight. With ``(Fx, Fz)`` the force applied at ``B`` on the cable (local frame: origin at
    the anchor, ``x`` horizontal towards ``B``, ``z`` up) and ``s`` the unstrained arc length
    from ``A``, the end-point relations are (Irvine, *Cable Structures*, 1981, eqs 2.22-2.23)::

        x_B = Fx L0 / EA + (Fx / w) [asinh(Fz / Fx) - asinh((Fz - w L0) / Fx)]
        z_B = Fz L0 / EA - w L0^2 / (2 EA) + (1 / w) [T_B - T_A]
        T_B = sqrt(Fx^2 + Fz^2),  T_A = sqrt(Fx^2 + (Fz - w L0)^2)

    written here in forms that do not cancel when ``w L0 / T`` is tiny (the taut limit) and
    that stay finite for ``w = 0`` (where they are the straight elastic cable exactly):
    ``asinh(a) - asinh(b) = asinh(a sqrt(1 + b^2) - b sqrt(1 + a^2))`` and
    ``(T_B - T_A) / w = L0 (Fz + Fz_A) / (T_A + T_B)`` with ``Fz_A = Fz - w L0``.

The kernels, per cable, given anchor, attachment and unstrained length:

* :func:`catenary_offsets`: the end-point relations, their 2x2 compliance
  ``d(x_B, z_B) / d(Fx, Fz)`` (symmetric) and ``d(x_B, z_B) / d L0``;
* :func:`catenary_solve`: the end force for given end points (a safeguarded Newton,
  warm-started along paths), its status (:data:`OK`, :data:`SLACK`, :data:`FAILED`);
* :func:`catenary_for_tension`: the inverse, the unstrained length (and the end force's
  direction) for a given tension at the platform end;
* :func:`end_state`: everything about one cable in the global frame, either model: the force
  on the platform and on the anchor, the tensions at both ends, the sag, the end angles, and
  the 2x2 stiffness of the end force with respect to the attachment point;
* :func:`shape_points`: points along the cable, for drawing.

Sign conventions: the force *on the platform* from cable ``i`` is ``-F`` (``F`` applied at
``B`` on the cable by the platform); its stiffness ``K = dF / dB`` is symmetric positive
definite for a taut cable, so the platform feels ``-K``. The force *on the anchor* is
``(Fx, Fz - w L0)`` in the local frame, the cable pulling the anchor towards itself.

Slack: a straight cable with ``c <= L0`` carries nothing (:data:`SLACK`, zero force). A
catenary always carries its own weight; it is flagged :data:`SLACK` only in the limit where
no curve with a horizontal force through both ends exists (a vertical chord shorter than the
cable: the cable folds, and the kernels return that limit's forces, never a NaN).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "MODELS",
    "STRAIGHT",
    "CATENARY",
    "OK",
    "SLACK",
    "FAILED",
    "STATUS_NAMES",
    "cable_geometry",
    "straight_tension",
    "cable_stiffness",
    "catenary_offsets",
    "catenary_solve",
    "catenary_for_tension",
    "catenary_point",
    "catenary_sag",
    "end_state",
    "END_STATE_SIZE",
    "shape_points",
    "NEWTON_MAX_ITER",
]

# model codes, in the order of the rig file's names
MODELS = ("straight", "catenary")
STRAIGHT = 0
CATENARY = 1

# status codes of a solve
OK = 0
SLACK = 1
FAILED = 2
STATUS_NAMES = {OK: "ok", SLACK: "slack", FAILED: "failed"}

# Newton's iteration cap: a warm start converges in 1-3 iterations, a cold one in 5-12 (the
# quadratic phase starts once the step is inside the basin); 60 is far above both.
NEWTON_MAX_ITER = 60
# Residual of the end point, relative to the cable's size (chord + L0), at which a solve
# counts as converged: a few ulps of the end point's coordinates (the forms above lose no
# digits, so this is reached; a tighter one would chase rounding).
NEWTON_RTOL = 1e-13
# A Newton step below this (relative) is taken as the last one without evaluating its result:
# Newton's error after it is of the order of its square (1e-18 here, with the curvature of
# these relations of order one in relative terms), below NEWTON_RTOL.
NEWTON_FINAL_STEP = 1e-9
# ... and only when the end point is already within this many tolerances: a nearly slack
# cable (its compliance huge, its relations far from linear) can take a small step in force
# that still moves its end by much more than the tolerance.
FINAL_STEP_RESIDUAL = 1e3
# Backtracking halvings of a Newton step before the solve gives up.
LINE_SEARCH_MAX = 40
# Below this w L0 / T (relative), the sag is the parabola's w_perp c^2 / (8 T): the two
# differ by (w L0 / T)^2, under 1e-20 here.
SAG_PARABOLA = 1e-10
# A horizontal span below this fraction of the chord counts as vertical (the catenary's
# horizontal force is then zero and the kernels solve the vertical cable instead).
VERTICAL_RTOL = 1e-12


@njit(cache=True, error_model="numpy", inline="always")
def cable_geometry(anchors, attachments, i, x, y, c, s):
    """Straight-line geometry of cable ``i`` at pose (x, y) with ``c, s = cos, sin(theta)``.

    Returns the attachment offset ``R c_i`` (ox, oy), m, the chord length l, m, and the unit
    vector from the attachment towards the anchor (ux, uy). The one per-pose implementation
    of the chord: statics, the plant and the catenary's end points all start from it.
    """
    ox = c * attachments[i, 0] - s * attachments[i, 1]
    oy = s * attachments[i, 0] + c * attachments[i, 1]
    dx = anchors[i, 0] - (x + ox)
    dy = anchors[i, 1] - (y + oy)
    li = math.sqrt(dx * dx + dy * dy)
    return ox, oy, li, dx / li, dy / li


@njit(cache=True, error_model="numpy", inline="always")
def straight_tension(li, l0, EA, cA, ldot, l0dot):
    """Tension of the elastic straight cable, N: ``(EA s + cA ds/dt) / l0`` with stretch
    ``s = li - l0`` (m) when ``s > 0``, never below zero (unilateral); ``ldot``, ``l0dot``
    (m/s) the rates of the chord and of the unstrained length. The plant's law, written once.
    """
    s = li - l0
    t = 0.0
    if s > 0.0:
        t = (EA * s + cA * (ldot - l0dot)) / l0
        if t < 0.0:
            t = 0.0
    return t


def cable_stiffness(EA, L0):
    """Axial stiffness of an elastic straight cable, ``EA / L0``, N/m (arrays broadcast);
    the spring of the MuJoCo model and of the straight cable's end stiffness along it."""
    return EA / L0


@njit(cache=True, error_model="numpy", inline="always")
def _asinhc(u):
    """asinh(u) / u for u >= 0, accurate to rounding for small u (series below 1e-4)."""
    if u < 1e-4:
        u2 = u * u
        return 1.0 - u2 / 6.0 + 0.075 * u2 * u2
    return math.asinh(u) / u


@njit(cache=True, error_model="numpy", inline="always")
def catenary_offsets(Fx, Fz, L0, EA, w):
    """Irvine's end-point relations of an elastic catenary and their derivatives.

    Parameters
    ----------
    Fx : float, N
        Horizontal force applied at the end B on the cable, towards +x (>= 0; 0 only for a
        vertical cable).
    Fz : float, N
        Vertical force applied at B on the cable, upwards positive.
    L0 : float, m
        Unstrained length.
    EA : float, N
        Axial stiffness.
    w : float, N/m
        Weight per unstrained length (0: the straight elastic cable).

    Returns
    -------
    x, z : float, m
        End point B relative to the anchor A (local frame, z up).
    Jxx, Jxz, Jzz : float, m/N
        Compliance ``d(x, z) / d(Fx, Fz)`` (symmetric).
    gx, gz : float, 1
        ``d(x, z) / d L0`` at fixed end force.
    TA, TB : float, N
        Tensions at the anchor and at B.
    """
    FzA = Fz - w * L0
    TB = math.sqrt(Fx * Fx + Fz * Fz)
    TA = math.sqrt(Fx * Fx + FzA * FzA)
    S = TA + TB
    p = Fz * FzA
    fx2 = Fx * Fx
    if p >= 0.0:
        # both ends pull the same way vertically: TA TB - Fz FzA = Fx^2 (...) / (TA TB + p)
        rho = 1.0 + (fx2 + Fz * Fz + FzA * FzA) / (TA * TB + p)
        Dt = rho * fx2
        X1 = L0 * rho * _asinhc(w * L0 * rho / S) / S
    else:
        # a low point between the ends (w > 0 here): the two asinh terms add, no cancellation
        Dt = TA * TB - p + fx2
        X1 = (math.asinh(Fz / Fx) - math.asinh(FzA / Fx)) / w
    x = Fx * (L0 / EA + X1)
    z = L0 / EA * (Fz - 0.5 * w * L0) + L0 * (Fz + FzA) / S
    q = L0 / (S * TA * TB)
    Jxx = L0 / EA + X1 - q * Dt
    Jzz = L0 / EA + q * Dt
    Jxz = -q * Fx * (Fz + FzA)
    gx = Fx / EA + Fx / TA
    gz = FzA / EA + FzA / TA
    return x, z, Jxx, Jxz, Jzz, gx, gz, TA, TB


@njit(cache=True, error_model="numpy", inline="always")
def _vertical_solve(v, L0, EA, w, Fz0):
    """A vertical cable (no horizontal span): the vertical end force for an end at height
    ``v`` (m) above the anchor, by Newton in Fz alone; (Fz, status). Folded (slack) when the
    cable is longer than its stretched vertical reach: Fz is then the fold's limit,
    ``w (L0 + v) / 2``."""
    # taut upward (v > 0): the cable is stretched from A up to B, Fz >= w L0 (FzA >= 0);
    # taut downward (v < 0): Fz <= 0 (B below A, the platform hangs from it)
    # z(Fz) with Fx = 0 and p >= 0: z = L0/EA (Fz - w L0 / 2) + L0 (Fz + FzA) / (|Fz| + |FzA|)
    wl = w * L0
    if v > 0.0:
        # lowest reach with both ends pulling up: Fz = w L0 (FzA = 0): the cable hangs straight
        reach = L0 / EA * (0.5 * wl) + L0
        if v < reach:
            return min(max(0.5 * w * (L0 + v), 0.0), wl), SLACK
        # z = L0/EA (Fz - wl/2) + L0 (linear above the reach)
        return 0.5 * wl + (v - L0) * EA / L0, OK
    reach = -(L0 / EA * (0.5 * wl) + L0)
    if v > reach:
        return min(max(0.5 * w * (L0 + v), 0.0), wl), SLACK
    # Fz <= 0, FzA = Fz - wl < 0: z = L0/EA (Fz - wl/2) - L0
    return (v + L0) * EA / L0 + 0.5 * wl, OK


@njit(cache=True, error_model="numpy")
def catenary_solve(h, v, L0, EA, w, Fx0, Fz0):
    """End force of an elastic catenary through given end points (safeguarded Newton).

    Parameters
    ----------
    h : float, m
        Horizontal span from the anchor to B (>= 0).
    v : float, m
        Height of B above the anchor.
    L0 : float, m
        Unstrained length (> 0).
    EA : float, N
    w : float, N/m
        Weight per unstrained length (>= 0; 0 is the straight elastic cable).
    Fx0, Fz0 : float, N
        Start (a previous solution along a path); ``Fx0 <= 0`` starts cold, from the straight
        cable or from the inextensible catenary's estimate (Peyrot and Goulois, 1979).

    Returns
    -------
    Fx, Fz : float, N
        Force applied at B on the cable (the platform feels ``-(Fx, Fz)``).
    status : int
        :data:`OK`, :data:`SLACK` (the limit forces of a slack cable: zero for ``w = 0``)
        or :data:`FAILED` (no convergence; the forces are the last iterate, finite).
    iterations : int
    """
    c = math.sqrt(h * h + v * v)
    tol = NEWTON_RTOL * (c + L0)
    if h <= VERTICAL_RTOL * c:
        Fz, st = _vertical_solve(v, L0, EA, w, Fz0)
        return 0.0, Fz, st, 1
    if w == 0.0 and c <= L0:
        return 0.0, 0.0, SLACK, 0
    Fx, Fz, status, it = _newton(h, v, c, L0, EA, w, Fx0, Fz0, tol)
    if status == OK and Fx0 > 0.0 and not (math.isfinite(Fx) and math.isfinite(Fz)):
        status = FAILED
    if status == FAILED and Fx0 > 0.0:
        # a warm start from far away (a jump along the path): once more from cold
        Fx, Fz, status, it2 = _newton(h, v, c, L0, EA, w, -1.0, 0.0, tol)
        it += it2
    if status == FAILED and h <= 1e-6 * c:
        # a nearly vertical cable whose horizontal force Newton cannot resolve: the
        # vertical cable's solution (folded: the slack limit)
        Fz, status = _vertical_solve(v, L0, EA, w, Fz0)
        return 0.0, Fz, status, it
    if not (math.isfinite(Fx) and math.isfinite(Fz)):
        return 0.0, 0.0, FAILED, it
    return Fx, Fz, status, it


@njit(cache=True, error_model="numpy")
def _newton(h, v, c, L0, EA, w, Fx0, Fz0, tol):
    """The Newton iteration of :func:`catenary_solve` (h > 0, w > 0 or a taut chord)."""
    if Fx0 > 0.0:
        Fx = Fx0
        Fz = Fz0
    else:
        Fx, Fz = _cold_start(h, v, c, L0, EA, w)
    x, z, Jxx, Jxz, Jzz, gx, gz, TA, TB = catenary_offsets(Fx, Fz, L0, EA, w)
    rx = x - h
    rz = z - v
    r2 = rx * rx + rz * rz
    for it in range(NEWTON_MAX_ITER):
        det = Jxx * Jzz - Jxz * Jxz
        dFx = -(Jzz * rx - Jxz * rz) / det
        dFz = -(Jxx * rz - Jxz * rx) / det
        if not (math.isfinite(dFx) and math.isfinite(dFz)):
            if r2 <= tol * tol:
                return Fx, Fz, OK, it
            return Fx, Fz, FAILED, it
        if r2 <= tol * tol or (abs(dFx) + abs(dFz) <= NEWTON_FINAL_STEP * (Fx + abs(Fz))
                               and r2 <= (FINAL_STEP_RESIDUAL * tol) ** 2):
            # converged, or inside the quadratic basin: the step already computed is taken
            # without evaluating its result (its error is of the order of its square), which
            # brings the force to rounding (an end point within tol can still leave the force
            # off by tol times the axial stiffness EA / L0)
            if Fx + dFx > 0.0:
                return Fx + dFx, Fz + dFz, OK, it + 1
            return Fx, Fz, OK, it
        # keep the horizontal force positive: at most a tenth of the way to zero per step
        a = 1.0
        if Fx + dFx < 0.1 * Fx:
            a = 0.9 * Fx / -dFx
        accepted = False
        for _ in range(LINE_SEARCH_MAX):
            Fxn = Fx + a * dFx
            Fzn = Fz + a * dFz
            xn, zn, Jxxn, Jxzn, Jzzn, gxn, gzn, TAn, TBn = catenary_offsets(Fxn, Fzn, L0, EA, w)
            rxn = xn - h
            rzn = zn - v
            r2n = rxn * rxn + rzn * rzn
            if r2n < r2 or r2n <= tol * tol:
                accepted = True
                break
            a *= 0.5
        if not accepted:
            # no decrease along Newton's direction: converged to rounding, or stuck
            if r2 <= (64.0 * tol) ** 2:
                return Fx, Fz, OK, it
            return Fx, Fz, FAILED, it
        Fx, Fz = Fxn, Fzn
        Jxx, Jxz, Jzz = Jxxn, Jxzn, Jzzn
        rx, rz, r2 = rxn, rzn, r2n
    if r2 <= (64.0 * tol) ** 2:
        return Fx, Fz, OK, NEWTON_MAX_ITER
    return Fx, Fz, FAILED, NEWTON_MAX_ITER


@njit(cache=True, error_model="numpy", inline="always")
def _cold_start(h, v, c, L0, EA, w):
    """A start for :func:`catenary_solve` with no previous solution: the straight elastic
    cable's force plus half the cable's weight at B when the chord is longer than the cable,
    else the inextensible catenary's (Peyrot and Goulois: lambda from the length excess)."""
    if c >= L0:
        T = EA * (c / L0 - 1.0)
        Fx = T * h / c
        # lambda = w h / (2 Fx) at most 0.2 (a taut curve): a floor on the horizontal force
        Fx = max(Fx, 2.5 * w * h)
        Fz = Fx * v / h + 0.5 * w * L0
        if Fx <= 0.0:  # w = 0 and c = L0: any small tension
            Fx = 1e-9 * EA * h / c
            Fz = Fx * v / h
        return Fx, Fz
    lam = math.sqrt(max(3.0 * (L0 * L0 - v * v) / (h * h) - 1.0, 0.04))
    Fx = w * h / (2.0 * lam)
    Fz = 0.5 * w * (v / math.tanh(lam) + L0)
    return Fx, Fz


@njit(cache=True, error_model="numpy")
def catenary_for_tension(h, v, TB, EA, w, phi0, L00):
    """The inverse: the unstrained length that makes a catenary through the end points carry
    tension ``TB`` at B, and the direction of its end force.

    Newton on (phi, L0) with ``(Fx, Fz) = TB (cos phi, sin phi)``.

    Parameters
    ----------
    h, v : float, m
        End point B relative to the anchor (h >= 0).
    TB : float, N
        Tension at B (> 0).
    EA : float, N
    w : float, N/m
    phi0, L00 : float, rad, m
        Start; ``L00 <= 0`` starts from the straight cable's direction and length.

    Returns
    -------
    L0 : float, m
    Fx, Fz : float, N
    dFx, dFz : float, 1
        ``d(Fx, Fz) / d TB`` at fixed end points (the end force's sensitivity to tension).
    status : int
        :data:`OK`, or :data:`FAILED` when no catenary through both ends carries ``TB``
        (too low a tension to span the ends: the cable cannot hold the pose).
    iterations : int
    """
    c = math.sqrt(h * h + v * v)
    tol = NEWTON_RTOL * 2.0 * c
    if L00 > 0.0:
        phi = phi0
        L0 = L00
    else:
        L0 = c / (1.0 + TB / EA)
        # the chord's direction, tilted up by half the cable's weight
        phi = math.atan2(TB * v / c + 0.5 * w * L0, TB * h / c)
    for it in range(NEWTON_MAX_ITER):
        cp = math.cos(phi)
        sp = math.sin(phi)
        Fx = TB * cp
        Fz = TB * sp
        if Fx <= 0.0 and h > VERTICAL_RTOL * c:
            return L0, Fx, Fz, 0.0, 0.0, FAILED, it
        x, z, Jxx, Jxz, Jzz, gx, gz, TA, TBc = catenary_offsets(max(Fx, 0.0), Fz, L0, EA, w)
        rx = x - h
        rz = z - v
        # columns: d/dphi = J (-Fz, Fx), d/dL0 = g
        a11 = -Jxx * Fz + Jxz * Fx
        a21 = -Jxz * Fz + Jzz * Fx
        det = a11 * gz - gx * a21
        dphi = -(rx * gz - gx * rz) / det
        dL0 = -(a11 * rz - a21 * rx) / det
        if not (math.isfinite(dphi) and math.isfinite(dL0)):
            return L0, Fx, Fz, 0.0, 0.0, FAILED, it
        if (rx * rx + rz * rz <= tol * tol
                or (abs(dphi) <= NEWTON_FINAL_STEP and abs(dL0) <= NEWTON_FINAL_STEP * L0)):
            # converged, or inside the quadratic basin: the last step is taken (its residual
            # is of the order of its square); the sensitivity to TB is that of this point,
            # from J (cos, sin) + [a g] (phi', L0') = 0
            bx = -(Jxx * cp + Jxz * sp)
            bz = -(Jxz * cp + Jzz * sp)
            dph = (bx * gz - gx * bz) / det
            phi += dphi
            L0 += dL0
            return (L0, TB * math.cos(phi), TB * math.sin(phi), cp - TB * sp * dph,
                    sp + TB * cp * dph, OK, it + 1)
        # safeguards: turn by at most 0.3 rad, keep L0 positive
        if abs(dphi) > 0.3:
            s = 0.3 / abs(dphi)
            dphi *= s
            dL0 *= s
        if L0 + dL0 <= 0.1 * L0:
            dL0 = -0.5 * L0
        phi += dphi
        L0 += dL0
    return L0, TB * math.cos(phi), TB * math.sin(phi), 0.0, 0.0, FAILED, NEWTON_MAX_ITER


@njit(cache=True, error_model="numpy", inline="always")
def catenary_point(Fx, Fz, L0, EA, w, s):
    """Point at unstrained arc length ``s`` (m, from the anchor) of the catenary with end
    force (Fx, Fz) at B: the segment [0, s] is itself a catenary whose end force is the
    internal force there, ``(Fx, Fz - w (L0 - s))``; (x, z), m, local frame."""
    x, z, _, _, _, _, _, _, _ = catenary_offsets(Fx, Fz - w * (L0 - s), s, EA, w)
    return x, z


@njit(cache=True, error_model="numpy", inline="always")
def catenary_sag(h, v, Fx, Fz, L0, EA, w):
    """Largest distance of the catenary from its chord, m (at the point where the tangent is
    parallel to the chord, or at an end when that point is not on the cable)."""
    c = math.sqrt(h * h + v * v)
    if c <= 0.0 or w <= 0.0 or Fx <= 0.0:
        return 0.0
    TB = math.sqrt(Fx * Fx + Fz * Fz)
    if w * L0 <= SAG_PARABOLA * TB:
        return w * h / c * c * c / (8.0 * TB)
    # tangent (Fx, FzA + w s) parallel to the chord (h, v)
    FzA = Fz - w * L0
    s = (Fx * v - FzA * h) / (w * h)
    if s <= 0.0 or s >= L0:
        return 0.0
    px, pz = catenary_point(Fx, Fz, L0, EA, w, s)
    return abs(px * v - pz * h) / c


@njit(cache=True, error_model="numpy")
def end_state(model, ax, ay, bx, by, L0, EA, w, Fx0, Fz0, out):
    """Everything about one cable from anchor (ax, ay) to attachment (bx, by), global frame.

    Parameters
    ----------
    model : int
        :data:`STRAIGHT` or :data:`CATENARY`.
    ax, ay, bx, by : float, m
        Anchor and attachment point in the frame.
    L0 : float, m
        Unstrained length.
    EA : float, N
    w : float, N/m
        Weight per unstrained length (read by the catenary only).
    Fx0, Fz0 : float, N
        Warm start of the catenary (local frame; ``Fx0 <= 0``: cold).
    out : ndarray, shape (END_STATE_SIZE,) = (17,)
        Filled with, in order: ``fpx, fpy`` force on the platform (N); ``fax, fay`` force on
        the anchor (N); ``TB, TA`` tensions at the platform and at the anchor (N); ``sag``
        (m); ``angle_anchor, angle_platform`` (rad, from the +x axis, of the cable's
        direction leaving the anchor towards B and leaving B towards the anchor);
        ``Kxx, Kxy, Kyy`` the stiffness ``dF/dB`` of the force on the cable at B (N/m, the
        platform feels ``-K``); ``Fx, Fz`` the local solution (the next warm start);
        ``chord`` (m); ``gx, gy`` ``dB/dL0`` at fixed force (global; the change of the end
        point per metre of unstrained length).

    Returns
    -------
    status : int
        :data:`OK`, :data:`SLACK` or :data:`FAILED`.
    """
    dx = bx - ax
    dy = by - ay
    c = math.sqrt(dx * dx + dy * dy)
    sx = 1.0 if dx >= 0.0 else -1.0
    h = abs(dx)
    if model == STRAIGHT:
        T = straight_tension(c, L0, EA, 0.0, 0.0, 0.0)
        ux = dx / c
        uy = dy / c
        # F on the cable at B pulls it away from the anchor: T u with u from A to B
        out[0] = -T * ux
        out[1] = -T * uy
        out[2] = T * ux
        out[3] = T * uy
        out[4] = T
        out[5] = T
        out[6] = 0.0
        out[7] = math.atan2(uy, ux)
        out[8] = math.atan2(-uy, -ux)
        if T > 0.0:
            # axial EA / L0 along u, geometric T / c across it
            ka = EA / L0
            kt = T / c
            out[9] = ka * ux * ux + kt * uy * uy
            out[10] = (ka - kt) * ux * uy
            out[11] = ka * uy * uy + kt * ux * ux
        else:
            out[9] = 0.0
            out[10] = 0.0
            out[11] = 0.0
        out[12] = T * h / c
        out[13] = T * dy / c
        out[14] = c
        f = 1.0 + T / EA
        out[15] = f * ux
        out[16] = f * uy
        return OK if T > 0.0 else SLACK
    Fx, Fz, status, _ = catenary_solve(h, dy, L0, EA, w, Fx0, Fz0)
    FzA = Fz - w * L0
    TB = math.sqrt(Fx * Fx + Fz * Fz)
    TA = math.sqrt(Fx * Fx + FzA * FzA)
    out[0] = -sx * Fx
    out[1] = -Fz
    out[2] = sx * Fx
    out[3] = FzA
    out[4] = TB
    out[5] = TA
    out[7] = math.atan2(FzA, sx * Fx)
    out[8] = math.atan2(-Fz, -sx * Fx)
    out[12] = Fx
    out[13] = Fz
    out[14] = c
    if status == OK and Fx > 0.0:
        _, _, Jxx, Jxz, Jzz, gx, gz, _, _ = catenary_offsets(Fx, Fz, L0, EA, w)
        det = Jxx * Jzz - Jxz * Jxz
        # K = J^-1 in the local frame, then mirrored: diag(sx, 1) K diag(sx, 1)
        out[9] = Jzz / det
        out[10] = -sx * Jxz / det
        out[11] = Jxx / det
        out[15] = sx * gx
        out[16] = gz
        out[6] = catenary_sag(h, dy, Fx, Fz, L0, EA, w)
    else:
        out[6] = 0.0
        out[9] = 0.0
        out[10] = 0.0
        out[11] = 0.0
        out[15] = 0.0
        out[16] = 0.0
        if status == OK:  # a vertical taut cable: axial stiffness only
            out[11] = EA / L0
            out[16] = 1.0 if dy >= 0.0 else -1.0
    return status


# number of entries of end_state's output
END_STATE_SIZE = 17


@njit(cache=True, error_model="numpy")
def shape_points(model, ax, ay, bx, by, L0, EA, w, Fx, Fz, k, out):
    """``k`` points (k >= 2) along the cable from the anchor to B, global frame, m, into
    ``out`` (k, 2): the chord for a straight cable, the catenary with local end force
    (Fx, Fz) (from :func:`end_state`) otherwise, at equal steps of unstrained arc length."""
    dx = bx - ax
    dy = by - ay
    sx = 1.0 if dx >= 0.0 else -1.0
    for j in range(k):
        f = j / (k - 1)
        if model == STRAIGHT or w <= 0.0 or Fx <= 0.0:
            out[j, 0] = ax + f * dx
            out[j, 1] = ay + f * dy
        elif j == k - 1:
            out[j, 0] = bx
            out[j, 1] = by
        else:
            px, pz = catenary_point(Fx, Fz, L0, EA, w, f * L0)
            out[j, 0] = ax + sx * px
            out[j, 1] = ay + pz
