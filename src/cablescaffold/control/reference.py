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


