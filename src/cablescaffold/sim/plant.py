"""Plant: platform + elastic unilateral cables + winches with friction + DC motors + H-bridges.

State vector (length ``6 + 3 n``), SI::

    X = [x, y, theta, vx, vy, omega,  q_1..q_n,  qd_1..qd_n,  i_1..i_n]

with ``q`` the pulley angles (positive = winding in), ``qd`` their rates and ``i`` the motor
currents. Input: the motor voltages ``V`` (n,), held constant over a control period.

Equations (the paper's eqs 13-18 for all ``n`` cables, with the pulley inertia term fixed to a
torque, ``J q''``; DESIGN.md items 1-4):

* cable i: unstretched length ``l0 = l0_zero - r q``; stretch ``s = l - l0``;
  ``T = max(0, (EA / l0) s + (c_A / l0) ds/dt)`` when ``s > 0``, else 0 (unilateral);
* platform: ``m a = sum T u + m g``, ``I_p alpha = sum T (R c) x u``;
* winch: ``J q'' = N Kt i - T r - c q' + tau_f`` with ``J = I_pulley + I_rotor N^2``;
* dry friction ``tau_f`` (Karnopp): outside the stick band ``|q'| > w_s`` it is
  ``-tau0 sign(q')``; inside it cancels the other torques up to ``tau0`` and brings the pulley
  to rest with time constant ``STICK_TIME``, so a winch under a load below ``tau0`` holds
  still, and no switching happens from step to step (no chatter);
* motor: ``L i' = V - R i - Ke N q'``; the torque at the pulley is ``N Kt i``.

The right-hand side is compiled (numba) and is the only implementation of these equations; the
closed-loop simulation, the virtual rig and the tests all call it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..model.kernels import cable_geometry
from ..model.kinematics import cable_lengths
from ..model.rig import GRAVITY, Rig

__all__ = [
    "PlantParams",
    "plant_params",
    "derivative",
    "state_size",
    "STICK_TIME",
    "initial_state",
    "energy",
]

# Time constant, s, with which dry friction brings a pulley to rest inside the stick band;
# the stick band is |q'| < tau0 * STICK_TIME / J. 2 ms is a tenth of the slowest mechanical
# time constant of interest and ten RK4 steps of the default plant step.
STICK_TIME = 2e-3


@dataclass(frozen=True)
class PlantParams:
    """Numerical parameters of the plant, as arrays the compiled kernels take.

    Attributes
    ----------
    arrays : tuple of ndarray
        ``(anchors (n,2), attachments (n,2), EA, cA, r, J, c, tau0, N, R, L, Kt, Ke, l0_zero,
        w_stick, J_inv, L_inv, J_stick)`` per cable, SI; the last three are derived
        (``1 / J``, ``1 / L``, ``J / STICK_TIME``) so that the right-hand side multiplies
        instead of dividing.
    mass : float, kg
    inertia : float, kg*m^2
    gravity : float, m/s^2
    n : int
    """

    arrays: tuple
    mass: float
    inertia: float
    gravity: float
    n: int

    def as_tuple(self) -> tuple:
        """Arguments for the kernels: ``(*arrays, mass, inertia, gravity)``."""
        return (*self.arrays, self.mass, self.inertia, self.gravity)


def plant_params(rig: Rig, l0_zero, overrides: dict | None = None) -> PlantParams:
    """Plant parameters from a rig and the unstretched cable lengths at ``q = 0``.

    Parameters
    ----------
    rig : Rig
    l0_zero : array_like, shape (n,), m
        Unstretched length of each cable when its pulley angle is zero.
    overrides : dict, optional
        Replace derived arrays by name (``"c"``, ``"tau0"``, ``"cA"``, ``"EA"``, ``"Ke"``...),
        e.g. ``{"c": 0, "tau0": 0}`` for lossless tests.

    Returns
    -------
    PlantParams
    """
    J = rig.winch_inertia
    tau0 = rig.dry_friction
    d = {
        "anchors": np.ascontiguousarray(rig.anchors, float),
        "attachments": np.ascontiguousarray(rig.attachments, float),
        "EA": rig.stiffness, "cA": rig.damping, "r": rig.pulley_radius, "J": J,
        "c": rig.viscous_damping, "tau0": tau0, "N": rig.gear_ratio, "R": rig.resistance,
        "L": rig.inductance, "Kt": rig.torque_constant, "Ke": rig.back_emf_constant,
        "l0_zero": np.asarray(l0_zero, float),
    }
    for k, v in (overrides or {}).items():
        if k not in d:
            raise KeyError(f"unknown plant parameter {k!r}")
        d[k] = v
    n = rig.n
    for k in list(d):
        if k not in ("anchors", "attachments"):
            d[k] = np.ascontiguousarray(np.broadcast_to(np.asarray(d[k], float), (n,)))
    d["w_stick"] = d["tau0"] * STICK_TIME / d["J"]
    d["J_inv"] = 1.0 / d["J"]
    d["L_inv"] = 1.0 / d["L"]
    d["J_stick"] = d["J"] / STICK_TIME
    order = ("anchors", "attachments", "EA", "cA", "r", "J", "c", "tau0", "N", "R", "L", "Kt",
             "Ke", "l0_zero", "w_stick", "J_inv", "L_inv", "J_stick")
    return PlantParams(arrays=tuple(d[k] for k in order), mass=float(rig.mass),
                       inertia=float(rig.inertia), gravity=GRAVITY, n=n)


def state_size(n: int) -> int:
    """Length of the state vector for ``n`` cables."""
    return 6 + 3 * n


@njit(cache=True, error_model="numpy")
def derivative(X, V, anchors, attachments, EA, cA, r, J, c, tau0, N, R, L, Kt, Ke, l0_zero,
               w_stick, J_inv, L_inv, J_stick, mass, inertia, gravity, dX, T):
    """Right-hand side ``dX = f(X, V)``; also fills the cable tensions ``T`` (n,), N.

    Divisions by constants are multiplications by their precomputed reciprocals (``J_inv``,
    ``L_inv``, ``J_stick``; :func:`plant_params`): the same equations, a few roundings apart
    (paper-sim's figures move by under 3e-12 relative), and about 6 % off a step."""
    n = anchors.shape[0]
    x, y, th, vx, vy, om = X[0], X[1], X[2], X[3], X[4], X[5]
    cs = math.cos(th)
    sn = math.sin(th)
    fx = 0.0
    fy = -mass * gravity
    mz = 0.0
    for i in range(n):
        q = X[6 + i]
        qd = X[6 + n + i]
        cur = X[6 + 2 * n + i]
        ox, oy, li, ux, uy = cable_geometry(anchors, attachments, i, x, y, cs, sn)
        # d(d)/dt = -(v + omega x o)
        ldot = -(ux * (vx - om * oy) + uy * (vy + om * ox))
        l0 = l0_zero[i] - r[i] * q
        l0dot = -r[i] * qd
        s = li - l0
        t = 0.0
        if s > 0.0:
            t = (EA[i] * s + cA[i] * (ldot - l0dot)) / l0
            if t < 0.0:
                t = 0.0
        T[i] = t
        fx += t * ux
        fy += t * uy
        mz += t * (ox * uy - oy * ux)
        # winch
        tau_m = N[i] * Kt[i] * cur
        tau = tau_m - t * r[i] - c[i] * qd
        if abs(qd) > w_stick[i]:
            tf = -tau0[i] if qd > 0 else tau0[i]
        else:
            tf = -tau - J_stick[i] * qd
            if tf > tau0[i]:
                tf = tau0[i]
            elif tf < -tau0[i]:
                tf = -tau0[i]
        dX[6 + i] = qd
        dX[6 + n + i] = (tau + tf) * J_inv[i]
        dX[6 + 2 * n + i] = (V[i] - R[i] * cur - Ke[i] * N[i] * qd) * L_inv[i]
    dX[0] = vx
    dX[1] = vy
    dX[2] = om
    m_inv = 1.0 / mass
    dX[3] = fx * m_inv
    dX[4] = fy * m_inv
    dX[5] = mz / inertia


def initial_state(rig: Rig, pose, tensions) -> tuple[np.ndarray, np.ndarray]:
    """Static state at ``pose`` with cables pre-stretched to carry ``tensions``.

    Parameters
    ----------
    rig : Rig
    pose : array_like, shape (3,), (m, m, rad)
    tensions : array_like, shape (n,), N
        Tensions balancing the external wrench at ``pose`` (e.g. from
        :func:`cablescaffold.statics.tensions`).

    Returns
    -------
    X0 : ndarray, shape (6 + 3 n,)
        Platform at rest at ``pose``, pulley angles 0, motor currents holding the cable
        torques ``T r / (N Kt)`` (friction would hold them too; this is the smooth choice).
    l0_zero : ndarray, shape (n,), m
        Unstretched lengths at ``q = 0``: ``l / (1 + T / EA)``.
    """
    t = np.asarray(tensions, float)
    lengths = cable_lengths(rig, pose)
    l0 = lengths / (1.0 + t / rig.stiffness)
    X = np.zeros(state_size(rig.n))
    X[:3] = pose
    X[6 + 2 * rig.n:] = t * rig.pulley_radius / (rig.gear_ratio * rig.torque_constant)
    return X, l0


def energy(params: PlantParams, X) -> dict:
    """Mechanical energy of a state (for the energy-conservation check), J.

    Parameters
    ----------
    params : PlantParams
    X : array_like, shape (..., 6 + 3 n)

    Returns
    -------
    dict
        ``kinetic_platform``, ``kinetic_winch``, ``gravity``, ``elastic``, ``magnetic``
        (``L i^2 / 2``) and ``total``, each of shape (...).
    """
    (anchors, attachments, EA, cA, r, J, c, tau0, N, R, L, Kt, Ke, l0z) = params.arrays[:14]
    X = np.asarray(X, float)
    n = params.n
    x, y, th = X[..., 0], X[..., 1], X[..., 2]
    q = X[..., 6:6 + n]
    qd = X[..., 6 + n:6 + 2 * n]
    cur = X[..., 6 + 2 * n:]
    cs, sn = np.cos(th)[..., None], np.sin(th)[..., None]
    ox = cs * attachments[:, 0] - sn * attachments[:, 1]
    oy = sn * attachments[:, 0] + cs * attachments[:, 1]
    dx = anchors[:, 0] - (x[..., None] + ox)
    dy = anchors[:, 1] - (y[..., None] + oy)
    length = np.sqrt(dx * dx + dy * dy)
    l0 = l0z - r * q
    s = np.maximum(length - l0, 0.0)
    ke_p = 0.5 * params.mass * (X[..., 3] ** 2 + X[..., 4] ** 2) \
        + 0.5 * params.inertia * X[..., 5] ** 2
    ke_w = np.sum(0.5 * J * qd**2, -1)
    pe = params.mass * params.gravity * y
    el = np.sum(0.5 * EA * s**2 / l0, -1)
    mag = np.sum(0.5 * L * cur**2, -1)
    return {"kinetic_platform": ke_p, "kinetic_winch": ke_w, "gravity": pe, "elastic": el,
            "magnetic": mag, "total": ke_p + ke_w + pe + el + mag}
