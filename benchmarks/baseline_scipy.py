"""Baseline (a) of bench_sim.py: the closed loop as a Python user would first write it.

The same plant as :func:`cablescaffold.sim.plant.derivative` (platform, four unilateral elastic
cables with axial damping, winches with viscous and Karnopp dry friction, DC motors), written
here once more as a plain numpy right-hand side, integrated by ``scipy.integrate.solve_ivp``
(RK45, rtol 1e-6) from one control period to the next, with the paper's PI controller in plain
Python. It reuses the package's rig, planned references (:func:`cablescaffold.control.plan`),
initial state and gain conversion: only the right-hand side, the integrator and the controller
are its own. A benchmark baseline, not part of the package.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from cablescaffold.control import convert_gains, plan
from cablescaffold.model.kinematics import cable_lengths
from cablescaffold.model.rig import GRAVITY
from cablescaffold.packs import STATE
from cablescaffold.sim.plant import STICK_TIME, initial_state
from cablescaffold.sim.scenario import load_scenario

RTOL = 1e-6
ATOL = 1e-9


def make_rhs(rig, l0_zero):
    """``f(t, X, V)`` of the plant, numpy over the cables (state layout of the package)."""
    n = rig.n
    ax, ay = rig.anchors[:, 0], rig.anchors[:, 1]
    px, py = rig.attachments[:, 0], rig.attachments[:, 1]
    EA, cA, r = rig.stiffness, rig.damping, rig.pulley_radius
    J, cv, tau0 = rig.winch_inertia, rig.viscous_damping, rig.dry_friction
    N, R, L = rig.gear_ratio, rig.resistance, rig.inductance
    Kt, Ke = rig.torque_constant, rig.back_emf_constant
    w_stick = tau0 * STICK_TIME / J
    m, inertia = rig.mass, rig.inertia
    IQ, IQD, II = (STATE.slice(k, n) for k in ("q", "qd", "current"))
    PLATFORM = slice(0, len(STATE.platform))

    def rhs(t, X, V):
        x, y, th, vx, vy, om = X[PLATFORM]
        q, qd, cur = X[IQ], X[IQD], X[II]
        c, s = math.cos(th), math.sin(th)
        ox = c * px - s * py
        oy = s * px + c * py
        dx = ax - (x + ox)
        dy = ay - (y + oy)
        length = np.sqrt(dx * dx + dy * dy)
        ux, uy = dx / length, dy / length
        ldot = -(ux * (vx - om * oy) + uy * (vy + om * ox))
        l0 = l0_zero - r * q
        stretch = length - l0
        T = np.where(stretch > 0.0,
                     np.maximum(0.0, (EA * stretch + cA * (ldot + r * qd)) / l0), 0.0)
        tau = N * Kt * cur - T * r - cv * qd
        stick = np.abs(qd) <= w_stick
        tf = np.where(stick, np.clip(-tau - J * qd / STICK_TIME, -tau0, tau0),
                      -tau0 * np.sign(qd))
        dX = np.empty_like(X)
        dX[PLATFORM] = (vx, vy, om, np.sum(T * ux) / m, (np.sum(T * uy) - m * GRAVITY) / m,
                        np.sum(T * (ox * uy - oy * ux)) / inertia)
        dX[IQ] = qd
        dX[IQD] = (tau + tf) / J
        dX[II] = (V - R * cur - Ke * N * qd) / L
        return dX

    return rhs


class PI:
    """The paper's PI on each cord length, conditional integration, saturation, PWM levels."""

    def __init__(self, rig, sc, ref):
        self.kp, self.ki = convert_gains(rig, sc.kp, sc.ki, sc.gain_units, sc.rate)
        self.dt = 1.0 / sc.rate
        self.vmax = rig.max_voltage
        self.levels = rig.pwm_resolution if sc.pwm else 0
        self.quantized = sc.encoder == "quantized"
        self.cpr, self.cpm = rig.counts_per_radian, rig.counts_per_meter
        self.l_init = ref.lengths[0]
        self.ref = ref.encoder_lengths
        self.integ = np.zeros(rig.n)

    def update(self, k, q):
        """Motor voltages for period ``k`` from the pulley angles ``q`` (via the encoders)."""
        counts = q * self.cpr
        if self.quantized:
            counts = np.floor(counts)
        e = self.l_init - counts / self.cpm - self.ref[min(k, len(self.ref) - 1)]
        u_try = self.kp * e + self.ki * (self.integ + e * self.dt)
        grow = ~(((u_try > self.vmax) & (e > 0)) | ((u_try < -self.vmax) & (e < 0)))
        self.integ = np.where(grow, self.integ + e * self.dt, self.integ)
        duty = np.clip((self.kp * e + self.ki * self.integ) / self.vmax, -1.0, 1.0)
        if self.levels:
            duty = np.round(duty * self.levels) / self.levels
        return duty * self.vmax


def setup(name: str):
    """Scenario, rig, plan, initial state and unstretched lengths of a baseline run (the
    package's planning and start, so that only the loop differs)."""
    sc = load_scenario(name)
    rig = sc.rig
    if sc.controller != "pi":
        raise ValueError("the baseline implements the plain PI only")
    ref = plan(rig, sc.trajectory, sc.rate, duration=sc.duration, controller=sc.controller,
               tension_set=sc.tension_set, pretension=sc.pretension)
    X0, l0z = initial_state(rig, ref.pose[0], ref.initial_tensions)
    return sc, rig, ref, X0, l0z


def run(name: str = "paper-sim") -> dict:
    """The whole closed-loop run; returns the logged time series and the RMS errors."""
    sc, rig, ref, X, l0z = setup(name)
    rhs = make_rhs(rig, l0z)
    ctrl = PI(rig, sc, ref)
    n = rig.n
    dt = 1.0 / sc.rate
    K = ref.t.size - 1
    log = np.empty((K + 1, X.size))
    evaluations = 0
    for k in range(K + 1):
        log[k] = X
        if k == K:
            break
        V = ctrl.update(k, X[STATE.slice("q", n)])
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), X, method="RK45", rtol=RTOL, atol=ATOL,
                        args=(V,))
        evaluations += sol.nfev
        X = sol.y[:, -1]
    pose = log[:, STATE.slice("pose", n)]
    return {"rms_error": rms_errors(rig, ref, pose), "evaluations": evaluations, "periods": K,
            "pose": pose}


def rms_errors(rig, ref, pose) -> dict:
    """RMS tracking errors of a logged pose series (K, 3) against the plan, SI."""
    e_l = cable_lengths(rig, pose) - ref.lengths
    e_p = pose - ref.pose
    rms = {f"l{i + 1}": float(np.sqrt(np.mean(e_l[:, i] ** 2))) for i in range(rig.n)}
    for j, key in enumerate(("x", "y", "theta")):
        rms[key] = float(np.sqrt(np.mean(e_p[:, j] ** 2)))
    return rms


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    out = run()
    print(f"{time.perf_counter() - t0:.2f} s, {out['evaluations']} evaluations")
    print(out["rms_error"])
