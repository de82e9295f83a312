"""Sensors: what the controller measures of the plant's state.

* Encoders: counts since the start, ``floor(q * counts_per_radian)`` (quantised, an incremental
  encoder's whole counts; ``q`` grows when the cord is wound in) or the exact ``q * cpr``
  (ideal).
* Current sense: the motor current plus optional white noise, rounded to the ADC's step.

Their constants are one pack (:class:`~cablescaffold.packs.SensorParams`); the sampling is one
compiled function, inlined into the closed loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.rig import Rig
from ..packs import SENSORS, SensorParams
from .state import i_current, i_q

__all__ = ["sensor_params", "read_sensors", "ENCODERS"]

ENCODERS = ("quantized", "ideal")


def sensor_params(rig: Rig, encoder: str = "quantized",
                  current_resolution: float = 0.0) -> SensorParams:
    """The sensor pack of a rig.

    Parameters
    ----------
    rig : Rig
    encoder : {"quantized", "ideal"}
    current_resolution : float, A
        Current per ADC step (0: unquantised).

    Returns
    -------
    SensorParams
    """
    if encoder not in ENCODERS:
        raise ValueError(f"encoder: must be one of {', '.join(ENCODERS)}, got {encoder!r}")
    return SENSORS.make(rig.n, cpr=rig.counts_per_radian, quantize=int(encoder == "quantized"),
                        current_resolution=float(current_resolution))


@njit(inline="always")
def read_sensors(X, S, noise, row, counts, currents):
    """Sample the sensors at state ``X``: fills ``counts`` (n,) and ``currents`` (n,), A.

    ``S`` is the :class:`SensorParams`; row ``row`` of ``noise`` (rows, n), A, is added to the
    currents before the ADC's rounding.
    """
    n = counts.shape[0]
    for i in range(n):
        q = X[i_q(n, i)] * S.cpr[i]
        counts[i] = math.floor(q) if S.quantize else q
        c = X[i_current(n, i)] + noise[row, i]
        if S.current_resolution > 0:
            c = S.current_resolution * np.rint(c / S.current_resolution)  # half to even
        currents[i] = c
