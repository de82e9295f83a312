"""The winch of each cable (pulley, gearbox, DC motor, H-bridge) as one parameter pack, and its
inverse model.

The plant integrates (:func:`cablescaffold.sim.plant.derivative`)::

    J q'' = N Kt i - T r - c q' + tau_f,      L i' = V - R i - N Ke q'

with ``J = I_pulley + I_rotor N^2`` (docs/paper-notes.md §1: the paper's ``(I / r) q''`` is not
a torque). The feed-forward of the controllers and the initial state invert it
(:func:`required_torque`, :func:`motor_current`, :func:`motor_voltage`). Both read the one
:class:`~cablescaffold.packs.WinchParams` that :func:`winch_params` builds from the rig, so a
value changed on the rig (:meth:`~cablescaffold.model.rig.Rig.with_`) reaches the plant, the
feed-forward and the controller alike.

Sign convention: ``q`` grows when the cable is wound in; positive torque, current and voltage
wind in (docs/conventions.md).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..packs import WINCH, WinchParams
from .rig import Rig

__all__ = ["winch_params", "required_torque", "motor_current", "motor_voltage"]


# rig -> its winch pack (a rig is immutable; the pack's arrays are made read-only to match)
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def winch_params(rig: Rig) -> WinchParams:
    """The winch pack of a rig.

    Parameters
    ----------
    rig : Rig

    Returns
    -------
    WinchParams
        Per-cable arrays (n,), SI: ``r`` m, ``J`` kg*m^2 (pulley + rotor * N^2), ``c``
        N*m*s/rad, ``tau0`` N*m, ``N``, ``Kt`` N*m/A, ``Ke`` V*s/rad, ``R`` ohm, ``L`` H,
        ``vmax`` V (supply - drop). Read-only arrays, built once per rig.
    """
    w = _CACHE.get(rig)
    if w is None:
        w = WINCH.make(
            rig.n, r=rig.pulley_radius, J=rig.winch_inertia, c=rig.viscous_damping,
            tau0=rig.dry_friction, N=rig.gear_ratio, Kt=rig.torque_constant,
            Ke=rig.back_emf_constant, R=rig.resistance, L=rig.inductance,
            vmax=rig.max_voltage)
        for a in w:
            a.flags.writeable = False
        _CACHE[rig] = w
    return w


def required_torque(w: WinchParams, length_rates, length_accelerations, tensions,
                    speed_band: float):
    """Motor torque at the pulley that moves the cables as planned (the winch equation
    solved for ``N Kt i``).

    Parameters
    ----------
    w : WinchParams
    length_rates, length_accelerations : array_like, shape (..., n), m/s, m/s^2
        Planned cable length rates and accelerations (pulley rate ``q' = -l' / r``).
    tensions : array_like, shape (..., n), N
        Planned cable tensions.
    speed_band : float, m/s
        Cable speed over which the dry friction's feed-forward ramps from ``-tau0`` to
        ``+tau0`` as the planned speed reverses (a step of ``2 tau0`` would kick the cords).

    Returns
    -------
    tau : ndarray, shape (..., n), N*m
    qd : ndarray, shape (..., n), rad/s
        The planned pulley rates.
    """
    rates = np.asarray(length_rates, float)
    qd = -rates / w.r
    qdd = -np.asarray(length_accelerations, float) / w.r
    friction = w.tau0 * np.clip(-rates / speed_band, -1.0, 1.0)
    tau = w.J * qdd + w.c * qd + friction + np.asarray(tensions, float) * w.r
    return tau, qd


def motor_current(w: WinchParams, torque):
    """Motor current giving ``torque`` (..., n) N*m at the pulley: ``torque / (N Kt)``, A."""
    return np.asarray(torque, float) / (w.N * w.Kt)


def motor_voltage(w: WinchParams, current, qd):
    """Steady motor voltage for ``current`` (..., n) A at pulley rate ``qd`` (..., n) rad/s:
    ``R i + N Ke q'`` (the inductance's ``L di/dt`` left out: L/R is under a millisecond), V."""
    return w.R * np.asarray(current, float) + w.N * w.Ke * np.asarray(qd, float)
