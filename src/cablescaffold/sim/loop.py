"""The compiled closed loop: sensors, controller and plant stepped together at the control rate."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit

from ..control import controller as _controller
from ..control import controller_update
from ..model import kernels as _kernels
from . import integrator as _integrator
from . import plant as _plant
from .integrator import rk4_stages
from .plant import derivative

# A state component above this (m, rad, m/s, A) counts as a runaway.
DIVERGENCE_LIMIT = 1e3


def _source_stamp(*modules) -> int:
    """A number that changes whenever the source of ``modules`` changes."""
    h = hashlib.sha256()
    for mod in modules:
        h.update(Path(mod.__file__).read_bytes())
    return int.from_bytes(h.digest()[:7], "little")


def _make_run(size: int, stamp: int):
    """The compiled closed loop for states of length ``size`` (0: any length): a constant
    length lets the compiler unroll the Runge-Kutta updates (same arithmetic).

    ``stamp`` (>= 0) identifies the source of the plant and controller kernels that the loop
    compiles in: numba keys its on-disk cache on this file only, so without it an edit of
    dynamics.py, control.py or _kernels.py would keep running the old, cached loop.
    """

    def _run(X, P, C, K, sub, h, quantize, cpr, noise, cur_res, vmax, n,
             log_X, log_T, log_duty, log_counts):
        """Compiled closed loop over K control periods; returns (status, k_fail).

        ``P``: plant kernel arguments; ``C``: controller kernel arguments (after counts, currents).
        Logs the state at the start of each period and the duty applied over it, time along the
        last axis (``log_X`` (m, K + 1), the others (n, K + 1)): each signal is one contiguous
        row, so the numpy post-processing runs along long rows.

        Per period: log and check the state, sample the sensors (``noise`` (K + 1, n), or one row
        of zeros), run the controller, then one right-hand side evaluation at the state with the
        new voltages gives both the logged tensions (they depend on the state only) and the first
        Runge-Kutta stage (:func:`~cablescaffold.dynamics.rk4_finish` completes the step).
        """
        if stamp < 0:  # never: makes the stamp part of the cache key
            return 2, -1
        m = X.shape[0] if size == 0 else size
        k1 = np.empty(m)
        k2 = np.empty(m)
        k3 = np.empty(m)
        k4 = np.empty(m)
        Xt = np.empty(m)
        T = np.empty(n)
        counts = np.empty(n)
        currents = np.empty(n)
        V = np.zeros(n)
        for k in range(K + 1):
            bad = False
            for j in range(m):
                v = X[j]
                log_X[j, k] = v
                if not (abs(v) < 1e3):  # NaN or runaway (DIVERGENCE_LIMIT)
                    bad = True
            if bad:
                return 1, k
            kn = k if k < noise.shape[0] else noise.shape[0] - 1  # one row of zeros: no noise
            for i in range(n):
                q = X[6 + i] * cpr[i]
                counts[i] = math.floor(q) if quantize else q
                log_counts[i, k] = counts[i]
                c = X[6 + 2 * n + i] + noise[kn, i]
                if cur_res > 0:
                    c = cur_res * np.rint(c / cur_res)  # as np.round: half to even
                currents[i] = c
            if k < K:
                controller_update(k, counts, currents, C)
                duty = C[-1]
                for i in range(n):
                    log_duty[i, k] = duty[i]
                    V[i] = duty[i] * vmax[i]
            for s in range(sub):
                # derivative + rk4_finish is rk4_step; at the start of a period the same right-hand
                # side gives the logged tensions
                derivative(X, V, *P, k1, T)
                if s == 0:
                    for i in range(n):
                        log_T[i, k] = T[i]
                    if k == K:
                        break
                rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m)  # inlined, rk4_finish
        return 0, -1

    return njit(cache=True, error_model="numpy")(_run)


_STAMP = _source_stamp(_plant, _integrator, _controller, _kernels)
# the paper rig's four cables (6 + 3 * 4 states), and any other size
_run_4 = _make_run(18, _STAMP)
_run = _make_run(0, _STAMP)
