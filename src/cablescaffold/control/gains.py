"""Gains and their units: the paper's Table 1 gives none (docs/paper-notes.md).

Internally ``Kp`` is in V/m and ``Ki`` in V/(m*s). :func:`convert_gains` takes ``"V/m"``,
``"N*m/m"`` (stall torque per metre: ``V = tau R / (N Kt)``, how the paper's simulation gains
2000/500 read) and ``"pwm/count"`` (PWM levels per encoder count, and per count and sample for
Ki: how the Arduino gains 0.9/0.01 read).
"""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from ..model.rig import Rig

__all__ = ["convert_gains", "GAIN_UNITS"]

GAIN_UNITS = ("V/m", "N*m/m", "pwm/count")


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

