"""The compiled closed loop: sensors, controller and plant stepped together at the control
rate, logging every period.

One function, specialised per state length (:func:`_make_run`, one per cable count made on
first use by :func:`run_for` and cached on disk), takes the named packs of the
plant (:class:`~cablescaffold.packs.PlantParams`), the sensors, the controller (constants,
reference tables, state) and the logs.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from .. import packs as _packs
from ..control import controller as _controller
from ..control.controller import controller_update
from ..model import cable as _cable
from ..model import kernels as _kernels
from ..packs import STATE
from . import integrator as _integrator
from . import plant as _plant
from . import sensors as _sensors
from . import state as _state
from .integrator import rk4_stages, rk4_stages_straight
from .plant import derivative, derivative_straight
from .sensors import read_sensors

__all__ = ["closed_loop", "run_for", "DIVERGENCE_LIMIT"]

# A state component above this (m, rad, m/s, A) counts as a runaway.
DIVERGENCE_LIMIT = 1e3


def _source_stamp(*modules) -> int:
    """A number that changes whenever the source of ``modules`` changes."""
    h = hashlib.sha256()
    for mod in modules:
        h.update(Path(mod.__file__).read_bytes())
    return int.from_bytes(h.digest()[:7], "little")


def _make_run(size: int, stamp: int, any_model: bool = False):
    """The compiled closed loop for states of length ``size`` (0: any length): a constant
    length lets the compiler unroll the Runge-Kutta updates (same arithmetic).

    ``any_model``: the plant's general right-hand side (a rig with catenary cables), else
    the straight cables' (its branch compiled out: the paper rig's loop as it always ran).

    ``stamp`` (>= 0) identifies the source of the kernels that the loop compiles in: numba
    keys its on-disk cache on this file only, so without it an edit of the plant, the
    integrator, the sensors or the controller would keep running the old, cached loop.
    """

    def _run(X, P, S, Cp, Cr, Cs, K, sub, h, noise, log_X, log_T, log_duty, log_counts):
        """Compiled closed loop over K control periods; returns (status, k_fail): status 0
        ok, 1 diverged, 3 a catenary cable's solve failed (``P.fail`` names it).

        Parameters: ``X`` the state (advanced in place); ``P`` PlantParams, ``S``
        SensorParams, ``Cp`` ControllerParams, ``Cr`` ReferenceTables, ``Cs`` ControllerState;
        ``sub`` plant steps of ``h`` (s) per period; ``noise`` (K + 1, n) current noise, A, or
        one row of zeros. Logs the state at the start of each period and the duty applied
        over it, time along the last axis (``log_X`` (m, K + 1), the others (n, K + 1)): each
        signal is one contiguous row, so the numpy post-processing runs along long rows.

        Per period: log and check the state, sample the sensors, run the controller, then one
        right-hand side evaluation at the state with the new voltages gives both the logged
        tensions (they depend on the state only) and the first Runge-Kutta stage
        (:func:`~cablescaffold.sim.integrator.rk4_finish` completes the step).
        """
        if stamp < 0:  # never: makes the stamp part of the cache key
            return 2, -1
        m = X.shape[0] if size == 0 else size
        n = P.anchors.shape[0]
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
                if not (abs(v) < DIVERGENCE_LIMIT):  # NaN or runaway
                    bad = True
            if bad:
                return 1, k
            if any_model:
                for i in range(n):
                    if P.fail[i] != 0:  # a catenary's solve failed during the last period
                        return 3, k
            kn = k if k < noise.shape[0] else noise.shape[0] - 1  # one row of zeros: no noise
            read_sensors(X, S, noise, kn, counts, currents)
            for i in range(n):
                log_counts[i, k] = counts[i]
            if k < K:
                controller_update(k, counts, currents, Cp, Cr, Cs)
                for i in range(n):
                    log_duty[i, k] = Cs.duty[i]
                    V[i] = Cs.duty[i] * Cp.vmax[i]
            for s in range(sub):
                # derivative + rk4_finish is rk4_step; at the start of a period the same
                # right-hand side gives the logged tensions
                if any_model:
                    derivative(X, V, P, k1, T)
                else:
                    derivative_straight(X, V, P, k1, T)
                if s == 0:
                    for i in range(n):
                        log_T[i, k] = T[i]
                    if k == K:
                        break
                if any_model:  # inlined, rk4_finish
                    rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m)
                else:
                    rk4_stages_straight(X, V, h, P, k1, k2, k3, k4, Xt, T, m)
        return 0, -1

    return njit(cache=True, error_model="numpy")(_run)


# packs: the state layout and the packs' fields, which sim/state.py's offsets and the kernels'
# attribute reads come from
_STAMP = _source_stamp(_plant, _integrator, _sensors, _state, _controller, _kernels, _cable,
                       _packs)
# One compiled loop per state length, made on first use and cached on disk by numba: the
# closure's cells (size, stamp) are part of numba's cache key, so each specialisation is its
# own, stable entry of the one index of ``_run`` (tests/test_tensions_any_n.py checks that
# 5- and 8-cable runs load from the cache in a fresh process). The paper rig's is made now.
_RUNS: dict[tuple[int, bool], object] = {}


def run_for(size: int, any_model: bool = False):
    """The compiled closed loop specialised to states of length ``size`` and to the cable
    models (``any_model``: catenaries too; made on first use, then kept; numba's on-disk
    cache serves later processes)."""
    key = (size, bool(any_model))
    run = _RUNS.get(key)
    if run is None:
        run = _RUNS[key] = _make_run(size, _STAMP, bool(any_model))
    return run


_run_4 = run_for(STATE.size(4))  # the paper rig's four cables


def closed_loop(X, P, S, Cp, Cr, Cs, K, sub, h, noise, log_X, log_T, log_duty, log_counts):
    """Run the compiled closed loop specialised to the state's length; see :func:`_make_run`
    for the arguments. Returns ``(status, k_fail)``: status 0 ok, 1 the state diverged at
    period ``k_fail``, 3 a cable's solve failed in the period before ``k_fail``
    (``P.fail``)."""
    run = run_for(X.shape[0], bool(np.any(np.asarray(P.model) != 0)))
    return run(X, P, S, Cp, Cr, Cs, K, sub, h, noise, log_X, log_T, log_duty, log_counts)
