"""Offsets of the state vector for compiled code, taken from the one layout
(:data:`cablescaffold.packs.STATE`): ``X[i_q(n, i)]`` is the angle of pulley ``i``.

The functions are inlined where they are called, so the offsets are plain integer arithmetic.
"""

from __future__ import annotations

from numba import njit

from ..packs import STATE

__all__ = ["I_X", "I_Y", "I_THETA", "I_VX", "I_VY", "I_OMEGA", "i_q", "i_qd", "i_current",
           "STATE"]

# indices of the platform's entries
I_X, I_Y, I_THETA, I_VX, I_VY, I_OMEGA = (STATE.start(k, 0) for k in STATE.platform)
_NP = len(STATE.platform)
_Q, _QD, _I = (STATE.per_cable.index(k) for k in ("q", "qd", "current"))


@njit(inline="always")
def i_q(n, i):
    """Index of the angle of pulley ``i`` (rad) in a state of ``n`` cables."""
    return _NP + _Q * n + i


@njit(inline="always")
def i_qd(n, i):
    """Index of the rate of pulley ``i`` (rad/s)."""
    return _NP + _QD * n + i


@njit(inline="always")
def i_current(n, i):
    """Index of the current of motor ``i`` (A)."""
    return _NP + _I * n + i
