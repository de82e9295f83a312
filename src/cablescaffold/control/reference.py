"""What a controller follows, planned beforehand: :func:`plan` samples a trajectory at the
control rate into reference cable lengths and, for the feed-forward controllers, the planned
tensions, voltages, currents and which cable is tension-held (as the paper's Arduino generates
its references, and as a host would stream them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ScenarioError
from ..model.kinematics import length_accelerations, lengths_and_rates
from ..model.rig import Rig
from ..model.statics import platform_wrench, resting_tensions
from ..model.statics import tensions as distribute
from ..model.winch import motor_current, motor_voltage, required_torque, winch_params

__all__ = ["Reference", "plan", "control_samples", "COUNT_RTOL", "CONTROLLERS",
           "MODE_POSITION", "MODE_TENSION", "DEFAULT_TENSION_SET", "FF_SPEED_BAND"]

CONTROLLERS = ("pi", "pi+ff", "pi+ff+tension")
MODE_POSITION = 0
MODE_TENSION = 1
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
    unstrained_rates : ndarray, shape (K, n), m/s, or None
        Rates of the planned unstrained lengths, which the pulleys wind (sagging cables:
        their chords' rates differ); None: ``length_rates``.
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
    unstrained_rates: np.ndarray = None


# Relative slack of the sample and sub-step counts: a duration or period that is a whole
# number of periods or steps up to rounding counts as whole (control_samples,
# sim.integrator.substeps).
COUNT_RTOL = 1e-9


def control_samples(duration: float, rate: float) -> int:
    """Control samples of a run: the times 0, 1/rate, ... up to ``duration`` (s) at ``rate``
    (Hz), a time within COUNT_RTOL of a period of the end included."""
    return math.floor(duration * rate + COUNT_RTOL) + 1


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
    if controller not in CONTROLLERS:
        raise ScenarioError(
            f"controller.type: must be one of {', '.join(CONTROLLERS)}, got {controller!r}",
            "controller.type",
        )
    dt = 1.0 / rate
    total = trajectory.duration if duration is None else float(duration)
    K = control_samples(total, rate)
    t = np.arange(K) * dt
    s = trajectory.evaluate(t)
    pose, vel, acc = s.pose, s.velocity, s.acceleration
    lengths, rates = lengths_and_rates(rig, pose, vel)
    n = rig.n
    T0 = resting_tensions(rig, pose[0], pretension)
    mode = np.zeros((K, n), dtype=np.int64)
    if rig.sagging:
        return _plan_sagging(rig, t, pose, vel, acc, lengths, rates, T0, controller,
                             DEFAULT_TENSION_SET if tension_set is None else tension_set)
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
    inertial = platform_wrench(rig, acc)  # gravity and d'Alembert: W t + w = 0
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
    # the winch model inverted: torque, current and voltage that move the cables as planned
    winch = winch_params(rig)
    tau, qd = required_torque(winch, rates, accs, T, FF_SPEED_BAND)
    cur = motor_current(winch, tau)
    volt = motor_voltage(winch, cur, qd)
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


def _plan_sagging(rig, t, pose, vel, acc, lengths, rates, T0, controller, tension_set):
    """:func:`plan` for a rig with sagging cables: the sag-aware inverse along the path gives
    the unstrained lengths the encoders follow (every controller: the chords' lengths are not
    what the drums wind) and, for the feed-forward controllers, the tensions."""
    from ..model.equilibrium import solve_inverse, unstrained_lengths

    K, n = lengths.shape
    dt = t[1] - t[0] if K > 1 else 1.0
    inertial = platform_wrench(rig, acc)
    ff = controller != "pi"
    lo = np.maximum(rig.t_min, tension_set) if ff else rig.t_min
    eq = solve_inverse(rig, pose, wrench=inertial, t_min=lo)
    dist = eq.statics
    if not np.all(dist.feasible):
        # infeasible somewhere (refused by the motion check, unless forced): the cables' own
        # bounds there, and the nearest feasible plan's lengths where even those fail
        alt = solve_inverse(rig, pose, wrench=inertial)
        use_alt = ~dist.feasible & alt.statics.feasible
        eq = _pick(eq, alt, use_alt)
        dist = eq.statics
    L0 = np.array(eq.cables.unstrained_length, float)
    bad = ~np.isfinite(L0)
    if np.any(bad):
        # no catenary: hold the last good length (the plan is refused before it runs)
        for i in range(n):
            col = L0[:, i]
            miss = ~np.isfinite(col)
            good = np.flatnonzero(~miss)
            col[miss] = (np.interp(np.flatnonzero(miss), good, col[good]) if good.size
                         else lengths[miss, i])
    L0_init = unstrained_lengths(rig, pose[0], T0)
    L0_init = np.where(np.isfinite(L0_init), L0_init, L0[0])
    enc = lengths[0] + (L0 - L0_init)
    l0_rate = np.gradient(L0, dt, axis=0) if K > 2 else np.zeros_like(L0)
    l0_acc = np.gradient(l0_rate, dt, axis=0) if K > 2 else np.zeros_like(L0)
    mode = np.zeros((K, n), dtype=np.int64)
    if not ff:
        zeros = np.zeros((K, n))
        return Reference(t=t, pose=pose, velocity=vel, acceleration=acc, lengths=lengths,
                         length_rates=rates, encoder_lengths=np.ascontiguousarray(enc),
                         tensions=zeros, voltage_ff=zeros, current_ff=zeros, mode=mode,
                         initial_tensions=T0, unstrained_rates=np.ascontiguousarray(l0_rate))
    T = np.nan_to_num(np.asarray(dist.tensions, float))
    drum = np.nan_to_num(np.asarray(eq.cables.tension_anchor, float))
    winch = winch_params(rig)
    tau, qd = required_torque(winch, l0_rate, l0_acc, drum, FF_SPEED_BAND)
    cur = motor_current(winch, tau)
    volt = motor_voltage(winch, cur, qd)
    if controller == "pi+ff+tension":
        mode = _tension_modes(dist.slack & dist.feasible[:, None])
    return Reference(t=t, pose=pose, velocity=vel, acceleration=acc, lengths=lengths,
                     length_rates=rates, encoder_lengths=np.ascontiguousarray(enc),
                     tensions=T, voltage_ff=np.ascontiguousarray(volt),
                     current_ff=np.ascontiguousarray(cur), mode=np.ascontiguousarray(mode),
                     initial_tensions=T0, unstrained_rates=np.ascontiguousarray(l0_rate))


def _pick(a, b, use_b):
    """The equilibrium ``a`` with the poses ``use_b`` (K,) taken from ``b``."""
    from dataclasses import replace

    def sel(x, y):
        x, y = np.asarray(x), np.asarray(y)
        m = use_b.reshape(use_b.shape + (1,) * (x.ndim - 1))
        return np.where(m, y, x)
    st = replace(a.statics, **{k: sel(getattr(a.statics, k), getattr(b.statics, k))
                               for k in ("tensions", "feasible", "wrench_closure", "slack",
                                         "reason", "interval", "null_vector", "margin")})
    cs = replace(a.cables, **{k: sel(getattr(a.cables, k), getattr(b.cables, k))
                              for k in a.cables.__dataclass_fields__})
    return replace(a, statics=st, cables=cs)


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


