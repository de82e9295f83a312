"""Baseline (b) of bench_sim.py: the closed loop on MuJoCo, the winches and the PI in Python.

MuJoCo integrates the platform (slide x, slide y, hinge z; gravity along -y) on four spatial
tendons from the frame anchors to the platform corners, each an elastic, tension-only cord:
stiffness ``EA / l0`` and ``springlength="0 l0"`` (no force below the unstretched length
``l0``), both updated every control period from the winch angle (``l0 = l0_zero - r q``), with
the axial damping ``c_A / l0`` on taut cords (tendon damping acts on the tendon speed; the part
from the winch speed, ``c_A / l0 * r q'``, is applied through a motor on the tendon). MuJoCo
steps with RK4 at the scenario's step (1 ms), ``mj_step(m, d, nstep=k)`` per control period.

In Python: the winches and motors (pulley inertia, viscous and Karnopp dry friction, the motor
circuit), integrated by RK4 over each period with the cord tensions of the period start, and
the paper's PI controller. A benchmark baseline, not part of the package.
"""

from __future__ import annotations

import mujoco
import numpy as np
from baseline_scipy import PI, rms_errors, setup

from cablescaffold.packs import STATE
from cablescaffold.sim.mjcf import mjcf
from cablescaffold.sim.plant import STICK_TIME


class Winches:
    """Pulleys and motors of all cables: state (q, q', i), RK4 over a control period."""

    def __init__(self, rig, q, qd, cur):
        self.q, self.qd, self.cur = q.copy(), qd.copy(), cur.copy()
        self.r, self.J, self.cv = rig.pulley_radius, rig.winch_inertia, rig.viscous_damping
        self.tau0, self.NKt = rig.dry_friction, rig.gear_ratio * rig.torque_constant
        self.R, self.L = rig.resistance, rig.inductance
        self.NKe = rig.gear_ratio * rig.back_emf_constant
        self.w_stick = self.tau0 * STICK_TIME / self.J

    def _f(self, qd, cur, T, V):
        tau = self.NKt * cur - T * self.r - self.cv * qd
        stick = np.abs(qd) <= self.w_stick
        tf = np.where(stick, np.clip(-tau - self.J * qd / STICK_TIME, -self.tau0, self.tau0),
                      -self.tau0 * np.sign(qd))
        return qd, (tau + tf) / self.J, (V - self.R * cur - self.NKe * qd) / self.L

    def step(self, T, V, h):
        q, qd, i = self.q, self.qd, self.cur
        a1, b1, c1 = self._f(qd, i, T, V)
        a2, b2, c2 = self._f(qd + 0.5 * h * b1, i + 0.5 * h * c1, T, V)
        a3, b3, c3 = self._f(qd + 0.5 * h * b2, i + 0.5 * h * c2, T, V)
        a4, b4, c4 = self._f(qd + h * b3, i + h * c3, T, V)
        self.q = q + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.qd = qd + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        self.cur = i + h / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)


def run(name: str = "paper-sim") -> dict:
    """The whole closed-loop run; returns the logged poses and the RMS errors."""
    sc, rig, ref, X0, l0z = setup(name)
    n = rig.n
    dt = 1.0 / sc.rate
    sub = max(1, round(dt / sc.step))
    model = mujoco.MjModel.from_xml_string(mjcf(rig, l0z, dt / sub, motors=True))
    data = mujoco.MjData(model)
    data.qpos[:] = X0[STATE.slice("pose", n)]
    mujoco.mj_forward(model, data)
    S = STATE.view(X0, n)
    winches = Winches(rig, S.q, S.qd, S.current)
    EA, cA, r = rig.stiffness, rig.damping, rig.pulley_radius
    ctrl = PI(rig, sc, ref)
    K = ref.t.size - 1
    pose = np.empty((K + 1, 3))
    for k in range(K + 1):
        pose[k] = data.qpos
        if k == K:
            break
        V = ctrl.update(k, winches.q)
        # cords at the period start: unstretched length from the winch, tension for the winch
        l0 = l0z - r * winches.q
        length, speed = data.ten_length, data.ten_velocity
        stretch = length - l0
        taut = stretch > 0.0
        T = np.where(taut, np.maximum(0.0, (EA * stretch + cA * (speed + r * winches.qd)) / l0),
                     0.0)
        model.tendon_lengthspring[:, 1] = l0
        model.tendon_stiffness[:] = EA / l0
        model.tendon_damping[:] = np.where(taut, cA / l0, 0.0)
        data.ctrl[:] = np.where(taut, -cA / l0 * r * winches.qd, 0.0)
        winches.step(T, V, dt)
        mujoco.mj_step(model, data, nstep=sub)
        mujoco.mj_fwdPosition(model, data)  # tendon lengths and speeds at the new state
        mujoco.mj_fwdVelocity(model, data)
    return {"rms_error": rms_errors(rig, ref, pose), "periods": K, "pose": pose}


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    out = run()
    print(f"{time.perf_counter() - t0:.2f} s")
    print(out["rms_error"])
