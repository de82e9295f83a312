"""Discrete-time cord controllers: the same objects run the simulation and (later) the rig.

A controller has explicit state, ``reset()``, and one ``update(t, counts, currents)`` per
control period that sees only what the real microcontroller sees (encoder counts since start,
measured motor currents, time) and returns PWM duties in [-1, 1] (held until the next period:
zero-order hold). It never reaches into the plant.

What a controller follows is planned beforehand by :func:`plan` (as the paper's Arduino
generates its references, and as a host would stream them): reference cable lengths at the
control rate and, optionally, model feed-forward and which cable is tension-controlled.

Controllers (one compiled kernel, :func:`controller_step`, configured three ways):

(a) ``"pi"``: the paper's PI on each cord-length error, ``V = Kp e + Ki integral(e)``,
    ``e = l_measured - l_reference`` (positive: cable too long, wind in), with conditional
    integration (anti-windup) and saturation at the bridge voltage; PWM quantised.
(b) ``"pi+ff"``: the same PI plus model feed-forward: reference accelerations -> tensions by
    the tension distribution -> winch torques (inertia, viscous and dry friction, cable) ->
    motor voltages (resistance drop + back-EMF), and the cable stretch under those tensions
    compensated in the length reference.
(c) ``"pi+ff+tension"``: as (b), but the redundant cable (the one at its lower bound in the
    planned distribution with ``t_min = tension_set``) is not position-controlled: its motor
    runs a current loop on the current that holds ``tension_set`` plus its winch's inertia,
    viscous and dry friction, with the back-EMF fed forward from the planned speed, so it does
    not fight the other three. Where the pose stays in the wrench-closure workspace it does not
    go slack (paper-test1: none, against 3 slack events of the plain PI); outside it (the end of
    paper-test2) no distribution keeps every cable above ``tension_set`` and cables touch zero.
    The dry friction at the pulley (0.1 N*m on the paper rig, 4 N of cord tension) is what
    limits the accuracy of a tension held through the motor current.

Gain units (the paper's Table 1 gives none; DESIGN.md item 7): internally ``Kp`` in V/m and
``Ki`` in V/(m*s). :func:`convert_gains` takes ``"V/m"``, ``"N*m/m"`` (stall torque per metre:
``V = tau R / (N Kt)``, how the paper's simulation gains 2000/500 read) and ``"pwm/count"``
(PWM levels per encoder count, and per count and sample for Ki: how the Arduino gains 0.9/0.01
read).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.rig import Rig
from .gains import convert_gains
from .reference import Reference

__all__ = ["CordController", "controller_step", "controller_update"]

# Current-loop gains of the tension mode, per ohm of armature resistance: kp_i = R * 1 (V/A),
# ki_i = R / tau_i with tau_i = 5 ms, so the loop closes in a few control periods without
# fighting the motor's own L/R (0.6 ms on the paper rig).
CURRENT_KP_PER_OHM = 1.0
CURRENT_TI = 5e-3
# Share of the motor's electrical damping that the tension mode restores actively, from the
# encoder speed. Off: measured on paper-test1 at 200 Hz, one count per period is 0.157 rad/s
# of speed, which at Ke N / R = 0.57 A per rad/s is 3 N of cord tension of noise, and the
# held cords slacken 35 times with it (none without). The back-EMF is fed forward from the
# planned speed instead, which leaves the motor's own damping in place below the current
# loop's bandwidth.
ACTIVE_DAMPING = 0.0


@njit(cache=True, error_model="numpy")
def controller_step(k, counts, currents, l_init, cpm, cpr, enc_ref, v_ff, i_ff, qd_ref, mode,
                    kp, ki, kpi, kii, kdi, dt, vmax, levels, R, Ke_out, integ, integ_i,
                    prev_counts, prev_mode, duty):
    """One control period of the cord controller (all cables); fills ``duty`` (n,) in [-1, 1].

    Parameters (SI): ``k`` sample index into the reference tables ``enc_ref`` (m), ``v_ff``
    (V), ``i_ff`` (A), ``qd_ref`` (rad/s), ``mode`` (K, n); ``counts`` (n,) encoder counts since
    start; ``currents`` (n,) measured, A; ``l_init`` (n,) lengths at start, m; ``cpm`` counts
    per m of cable; ``cpr`` counts per rad of pulley; ``kp`` V/m, ``ki`` V/(m*s), ``kpi`` V/A,
    ``kii`` V/(A*s), ``kdi`` A*s/rad (active damping of the tension mode) (n,);
    ``dt`` s; ``vmax`` V and ``levels`` PWM levels (n,); ``R`` ohm, ``Ke_out`` V*s/rad (n,).
    State (n,), updated in place: ``integ`` (m*s), ``integ_i`` (A*s), ``prev_counts``,
    ``prev_mode``.
    """
    controller_update(k, counts, currents,
                      (l_init, cpm, cpr, enc_ref, v_ff, i_ff, qd_ref, mode, kp, ki, kpi, kii, kdi,
                       dt, vmax, levels, R, Ke_out, integ, integ_i, prev_counts, prev_mode,
                       duty))


@njit(cache=True, error_model="numpy", inline="always")
def controller_update(k, counts, currents, C):
    """:func:`controller_step` with its arguments after ``currents`` as one tuple ``C``
    (:meth:`CordController.kernel_args`): the form compiled loops call. Fills ``C[-1]`` (the
    duties). Inlined into its compiled callers (the closed loop): a call would pass the
    twenty-three arrays of ``C`` on the stack each period (measured: 0.3 ms of the 3.3 ms
    loop of paper-sim, 40 % of the controller's share)."""
    (l_init, cpm, cpr, enc_ref, v_ff, i_ff, qd_ref, mode, kp, ki, kpi, kii, kdi, dt, vmax, levels,
     R, Ke_out, integ, integ_i, prev_counts, prev_mode, duty) = C
    n = counts.shape[0]
    K = enc_ref.shape[0]
    j = k if k < K else K - 1
    for i in range(n):
        l_meas = l_init[i] - counts[i] / cpm[i]
        qd_est = (counts[i] - prev_counts[i]) / (cpr[i] * dt)
        prev_counts[i] = counts[i]
        if mode[j, i] == 0:
            e = l_meas - enc_ref[j, i]
            if prev_mode[i] != 0:
                # bumpless transfer from the tension loop: start from the last voltage
                if ki[i] > 0:
                    integ[i] = (duty[i] * vmax[i] - kp[i] * e - v_ff[j, i]) / ki[i]
                else:
                    integ[i] = 0.0
            u_try = kp[i] * e + ki[i] * (integ[i] + e * dt) + v_ff[j, i]
            # conditional integration: do not integrate further into saturation
            if not ((u_try > vmax[i] and e > 0) or (u_try < -vmax[i] and e < 0)):
                integ[i] += e * dt
            u = kp[i] * e + ki[i] * integ[i] + v_ff[j, i]
        else:
            # current loop on the planned current, with active damping: a current-driven
            # motor loses the back-EMF damping (Kt Ke / R) that holds the cord-winch mode, so
            # the speed error puts it back; the back-EMF is fed forward from the plan
            iset = i_ff[j, i] - kdi[i] * (qd_est - qd_ref[j, i])
            ei = iset - currents[i]
            u0 = R[i] * iset + Ke_out[i] * qd_ref[j, i] + kpi[i] * ei
            u_try = u0 + kii[i] * (integ_i[i] + ei * dt)
            if not ((u_try > vmax[i] and ei > 0) or (u_try < -vmax[i] and ei < 0)):
                integ_i[i] += ei * dt
            u = u0 + kii[i] * integ_i[i]
        prev_mode[i] = mode[j, i]
        d = u / vmax[i]
        if d > 1.0:
            d = 1.0
        elif d < -1.0:
            d = -1.0
        # PWM resolution: the bridge gets an integer level
        duty[i] = np.rint(d * levels[i]) / levels[i]  # round half to even, as np.round


class CordController:
    """PI cord controller (paper), optionally with feed-forward and a tension-held cable.

    Parameters
    ----------
    rig : Rig
    reference : Reference
        From :func:`plan`.
    rate : float, Hz
        Control rate (must be the reference's).
    kp, ki : float
        Gains in ``gain_units``.
    gain_units : {"V/m", "N*m/m", "pwm/count"}
    pwm_levels : int or None
        PWM quantisation (default: the rig's driver resolution; ``0`` for none).

    Examples
    --------
    >>> ctrl = CordController(rig, ref, rate=1000, kp=2000, ki=500, gain_units="N*m/m")
    ... # doctest: +SKIP
    >>> duty = ctrl.update(0.0, counts, currents)  # doctest: +SKIP
    """

    def __init__(self, rig: Rig, reference: Reference, rate: float, kp: float, ki: float,
                 gain_units: str = "V/m", pwm_levels: int | None = None):
        self.rig = rig
        self.reference = reference
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.kp, self.ki = convert_gains(rig, kp, ki, gain_units, self.rate)
        self.kpi = CURRENT_KP_PER_OHM * rig.resistance
        self.kii = rig.resistance / CURRENT_TI
        self.vmax = np.ascontiguousarray(rig.max_voltage, float)
        lv = rig.pwm_resolution if pwm_levels is None else pwm_levels
        lv = np.broadcast_to(np.asarray(lv, float), (rig.n,)).copy()
        # levels = 0 means no quantisation: use a huge level count
        self.levels = np.where(lv > 0, lv, 1e12)
        self.l_init = np.ascontiguousarray(reference.lengths[0], float)
        self.cpm = np.ascontiguousarray(rig.counts_per_meter, float)
        self.cpr = np.ascontiguousarray(rig.counts_per_radian, float)
        self.R = np.ascontiguousarray(rig.resistance, float)
        self.Ke_out = np.ascontiguousarray(rig.gear_ratio * rig.back_emf_constant, float)
        # active damping of the tension mode: the motor's own electrical damping, Ke_out / R
        # amperes per rad/s of speed error (Kt Ke N^2 / R of torque per rad/s)
        self.kdi = np.ascontiguousarray(self.Ke_out / rig.resistance * ACTIVE_DAMPING, float)
        # -rates / r (the same numbers as rates / -r), straight into a C-ordered table
        rates = np.asarray(reference.length_rates, float)
        self.qd_ref = np.divide(rates, -rig.pulley_radius, out=np.empty(rates.shape))
        self.reset()

    def reset(self) -> None:
        """Clear the state: integrators, previous counts and modes, last duty."""
        n = self.rig.n
        self.integ = np.zeros(n)
        self.integ_i = np.zeros(n)
        self.prev_counts = np.zeros(n)
        self.prev_mode = np.ascontiguousarray(self.reference.mode[0].copy())
        self.duty = np.zeros(n)

    def kernel_args(self) -> tuple:
        """Arguments of :func:`controller_step` after ``(k, counts, currents)``."""
        ref = self.reference
        return (self.l_init, self.cpm, self.cpr, ref.encoder_lengths, ref.voltage_ff,
                ref.current_ff, self.qd_ref, ref.mode, self.kp, self.ki, self.kpi, self.kii,
                self.kdi, self.dt,
                self.vmax, self.levels, self.R, self.Ke_out, self.integ, self.integ_i,
                self.prev_counts, self.prev_mode, self.duty)

    def update(self, t: float, counts, currents) -> np.ndarray:
        """One control period.

        Parameters
        ----------
        t : float, s
            Time since the start of the motion.
        counts : array_like, shape (n,)
            Encoder counts since start (positive = wound in).
        currents : array_like, shape (n,), A
            Measured motor currents.

        Returns
        -------
        ndarray, shape (n,)
            PWM duty per motor in [-1, 1] (positive winds in).
        """
        k = int(round(t * self.rate))
        controller_update(k, np.ascontiguousarray(counts, float),
                          np.ascontiguousarray(currents, float), self.kernel_args())
        return self.duty.copy()

