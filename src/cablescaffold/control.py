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

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .errors import ScenarioError
from .kinematics import length_accelerations, lengths_and_rates
from .rig import GRAVITY, Rig

__all__ = [
    "Reference",
    "plan",
    "convert_gains",
    "CordController",
    "controller_step",
    "controller_update",
    "CONTROLLERS",
    "GAIN_UNITS",
    "MODE_POSITION",
    "MODE_TENSION",
]

CONTROLLERS = ("pi", "pi+ff", "pi+ff+tension")
GAIN_UNITS = ("V/m", "N*m/m", "pwm/count")
MODE_POSITION = 0
MODE_TENSION = 1
# Current-loop gains of the tension mode, per ohm of armature resistance: kp_i = R * 1 (V/A),
# ki_i = R / tau_i with tau_i = 5 ms, so the loop closes in a few control periods without
# fighting the motor's own L/R (0.6 ms on the paper rig).
CURRENT_KP_PER_OHM = 1.0
CURRENT_TI = 5e-3
# Cable speed, m/s, over which the dry-friction feed-forward ramps from -tau0 to +tau0 as the
# planned speed reverses (a step of 2 tau0 there would kick the cords; 2 mm/s is 4 % of the
# paper's 5 cm/s).
FF_SPEED_BAND = 2e-3
# Set tension of the held (redundant) cable, N, and lowest planned tension of the feed-forward
# distribution. Measured on the paper rig with its calibrated dry friction (1.08 N m at the
# pulley, 43 N of cord tension): at 0.5 N the held cord of paper-test1 slackens 18 times (the
# friction at each stop and reversal is indeterminate within +-tau0 and the current loop cannot
# see it), at 1 N and above never; higher set points raise every other tension with the
# internal force (2 N: peaks of 43 N of the 80 N limit).
DEFAULT_TENSION_SET = 1.0
# Share of the motor's electrical damping that the tension mode restores actively, from the
# encoder speed. Off: measured on paper-test1 at 200 Hz, one count per period is 0.157 rad/s
# of speed, which at Ke N / R = 0.57 A per rad/s is 3 N of cord tension of noise, and the
# held cords slacken 35 times with it (none without). The back-EMF is fed forward from the
# planned speed instead, which leaves the motor's own damping in place below the current
# loop's bandwidth.
ACTIVE_DAMPING = 0.0


def convert_gains(rig: Rig, kp: float, ki: float, units: str, rate: float):
    """Convert PI gains to SI (V/m, V/(m*s)) per cable.

    Parameters
    ----------
    rig : Rig
    kp, ki : float
        Gains in ``units``.
    units : {"V/m", "N*m/m", "pwm/count"}
        ``"N*m/m"``: Kp in N*m of stall torque per m of error, Ki per m*s.
        ``"pwm/count"``: Kp in PWM levels per encoder count, Ki in PWM levels per count per
        control period (the integral is a plain sum, as on a microcontroller).
    rate : float, Hz
        Control rate.

    Returns
    -------
    kp_si, ki_si : ndarray, shape (n,)
        V/m and V/(m*s).
    """
    if units not in GAIN_UNITS:
        raise ScenarioError(f"gain_units: must be one of {', '.join(GAIN_UNITS)}, got {units!r}",
                            "controller.gain_units")
    if units == "V/m":
        s = np.ones(rig.n)
        return kp * s, ki * s
    if units == "N*m/m":
        volts_per_nm = rig.resistance / (rig.gear_ratio * rig.torque_constant)
        return kp * volts_per_nm, ki * volts_per_nm
    volts_per_level = rig.max_voltage / rig.pwm_resolution
    per_m = rig.counts_per_meter * volts_per_level
    return kp * per_m, ki * per_m * rate


@dataclass(frozen=True)
class Reference:
    """What a controller follows, sampled at the control rate (time first). A plan: its
    tables are read, never written (tables that coincide may be one array).

    Attributes
    ----------
    t : ndarray, shape (K,), s
    pose, velocity, acceleration : ndarray, shape (K, 3)
        Reference platform motion, SI.
    lengths : ndarray, shape (K, n), m
        Reference geometric cable lengths (anchor to attachment).
    length_rates : ndarray, shape (K, n), m/s
    encoder_lengths : ndarray, shape (K, n), m
        Reference of the length the controller measures from its encoder
        (``l_init - counts / counts_per_m``): equal to ``lengths`` without stretch
        compensation.
    tensions : ndarray, shape (K, n), N
        Planned tensions (zero when no feed-forward).
    voltage_ff : ndarray, shape (K, n), V
        Feed-forward voltage.
    current_ff : ndarray, shape (K, n), A
        Feed-forward current (the set point of tension-mode cables).
    mode : ndarray of int, shape (K, n)
        ``MODE_POSITION`` or ``MODE_TENSION`` per cable and sample.
    initial_tensions : ndarray, shape (n,), N
        Tensions the plan assumes at the start (static).
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lengths: np.ndarray
    length_rates: np.ndarray
    encoder_lengths: np.ndarray
    tensions: np.ndarray
    voltage_ff: np.ndarray
    current_ff: np.ndarray
    mode: np.ndarray
    initial_tensions: np.ndarray
    extra: dict = field(default_factory=dict)


def plan(
    rig: Rig,
    trajectory,
    rate: float,
    duration: float | None = None,
    controller: str = "pi",
    tension_set: float = None,
    pretension: float = 0.5,
) -> Reference:
    """Plan the references of a motion at the control rate.

    Parameters
    ----------
    rig : Rig
    trajectory : cablescaffold.trajectory.Trajectory
        Has ``duration`` and ``evaluate(t)``.
    rate : float, Hz
        Control rate.
    duration : float, s, optional
        Length of the plan (default: the trajectory's; longer holds the goal).
    controller : {"pi", "pi+ff", "pi+ff+tension"}
    tension_set : float, N
        Tension of the redundant cable in the tension mode, and the lowest planned tension
        of the feed-forward distribution.
    pretension : float, N
        Lowest tension of the static distribution assumed at the start.

    Returns
    -------
    Reference
    """
    from .statics import tensions as distribute

    if controller not in CONTROLLERS:
        raise ScenarioError(
            f"controller.type: must be one of {', '.join(CONTROLLERS)}, got {controller!r}",
            "controller.type",
        )
    dt = 1.0 / rate
    total = trajectory.duration if duration is None else float(duration)
    K = int(np.floor(total * rate + 1e-9)) + 1
    t = np.arange(K) * dt
    s = trajectory.evaluate(t)
    pose, vel, acc = s.pose, s.velocity, s.acceleration
    lengths, rates = lengths_and_rates(rig, pose, vel)
    n = rig.n
    start = distribute(rig, pose[0], t_min=np.maximum(rig.t_min, pretension))
    if not bool(start.feasible):
        start = distribute(rig, pose[0])
    T0 = np.nan_to_num(start.tensions)
    mode = np.zeros((K, n), dtype=np.int64)
    if controller == "pi":
        # no feed-forward: the zero tables are one array. The tables the compiled controller
        # indexes are C-contiguous (k, i) in every plan, so that one compiled loop serves all
        # controllers (a strided table would be another type, another compilation)
        zeros = np.zeros((K, n))
        return Reference(t=t, pose=pose, velocity=vel, acceleration=acc, lengths=lengths,
                         length_rates=rates, encoder_lengths=np.ascontiguousarray(lengths),
                         tensions=zeros, voltage_ff=zeros, current_ff=zeros, mode=mode,
                         initial_tensions=T0)
    # inertial + gravity wrench: W t = M a - w_g  <=>  W t + (w_g - M a) = 0
    inertial = np.stack([-rig.mass * acc[:, 0], -rig.mass * acc[:, 1] - rig.mass * GRAVITY,
                         -rig.inertia * acc[:, 2]], -1)
    if tension_set is None:
        tension_set = DEFAULT_TENSION_SET
    lo = np.maximum(rig.t_min, tension_set)
    dist = distribute(rig, pose, wrench=inertial, t_min=lo)
    T = np.where(dist.feasible[:, None], dist.tensions, np.nan)
    # where infeasible (should have been refused before), fall back to zero-bound distribution
    if np.any(np.isnan(T)):
        alt = distribute(rig, pose, wrench=inertial)
        T = np.where(np.isnan(T), np.nan_to_num(alt.tensions), T)
    accs = length_accelerations(rig, pose, vel, acc)
    r = rig.pulley_radius
    qd = -rates / r
    qdd = -accs / r
    friction = rig.dry_friction * np.clip(-rates / FF_SPEED_BAND, -1.0, 1.0)
    tau = rig.winch_inertia * qdd + rig.viscous_damping * qd + friction + T * r
    kt_out = rig.gear_ratio * rig.torque_constant
    cur = tau / kt_out
    volt = rig.resistance * cur + rig.gear_ratio * rig.back_emf_constant * qd
    # stretch compensation: the encoder measures the unstretched length l0 = l / (1 + T/EA);
    # the controller's measured length is l_init + (l0 - l0_init)
    l0 = lengths / (1.0 + T / rig.stiffness)
    l0_init = lengths[0] / (1.0 + T0 / rig.stiffness)
    enc = lengths[0] + (l0 - l0_init)
    if controller == "pi+ff+tension":
        slack = dist.slack & dist.feasible[:, None]
        mode = _tension_modes(slack)
    # the tables the compiled controller indexes: C-contiguous (k, i)
    return Reference(t=t, pose=pose, velocity=vel, acceleration=acc, lengths=lengths,
                     length_rates=rates, encoder_lengths=np.ascontiguousarray(enc),
                     tensions=T, voltage_ff=np.ascontiguousarray(volt),
                     current_ff=np.ascontiguousarray(cur), mode=np.ascontiguousarray(mode),
                     initial_tensions=T0)


def _tension_modes(slack: np.ndarray) -> np.ndarray:
    """One tension-mode cable per sample: the planned slack one, held until another cable
    becomes the only one at its bound (hysteresis: no switching while several tie)."""
    K, n = slack.shape
    mode = np.zeros((K, n), dtype=np.int64)
    current = int(np.argmax(slack[0])) if np.any(slack[0]) else -1
    for k in range(K):
        row = slack[k]
        if current < 0 or not row[current]:
            if np.any(row):
                current = int(np.argmax(row))
        if current >= 0:
            mode[k, current] = MODE_TENSION
    return mode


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
