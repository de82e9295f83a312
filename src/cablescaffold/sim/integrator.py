"""Classical Runge-Kutta (RK4) steps of the plant, compiled."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.rig import Rig
from .plant import derivative, plant_params, state_size


@njit(cache=True, error_model="numpy")
def rk4_step(X, V, h, anchors, attachments, EA, cA, r, J, c, tau0, N, R, L, Kt, Ke, l0_zero,
             w_stick, J_inv, L_inv, J_stick, mass, inertia, gravity, k1, k2, k3, k4, Xt, T):
    """Advance ``X`` in place by one classical Runge-Kutta step ``h`` (s) at voltages ``V``.

    ``k1..k4``, ``Xt`` (6 + 3n,) and ``T`` (n,) are work arrays; ``T`` ends up holding the
    tensions of the last stage, not of the new state (call :func:`derivative` for those).
    """
    P = (anchors, attachments, EA, cA, r, J, c, tau0, N, R, L, Kt, Ke, l0_zero, w_stick, J_inv,
         L_inv, J_stick, mass, inertia, gravity)
    derivative(X, V, *P, k1, T)
    rk4_finish(X, V, h, P, k1, k2, k3, k4, Xt, T)


@njit(cache=True, error_model="numpy")
def rk4_finish(X, V, h, P, k1, k2, k3, k4, Xt, T):
    """The rest of :func:`rk4_step` once ``k1 = f(X, V)`` is known: stages 2-4 and the update.

    ``P`` is the plant's argument tuple (:meth:`PlantParams.as_tuple`). ``derivative`` into
    ``k1`` then ``rk4_finish`` is exactly ``rk4_step``; the closed loop evaluates
    ``derivative`` at the start of each period anyway (for the logged tensions), so this saves
    it one evaluation per step. Taking the parameters as one tuple keeps the call cheap from
    compiled loops (a call with each array as its own argument costs a reference-count update
    per array).
    """
    rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, X.shape[0])


@njit(error_model="numpy", inline="always")
def rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m):
    """The body of :func:`rk4_finish` for a state of length ``m``, inlined where it is called:
    a compiled loop that passes a constant ``m`` (the closed loop does, per rig size) gets the
    update loops unrolled and no call (about 20 % off a closed-loop run)."""
    for j in range(m):
        Xt[j] = X[j] + 0.5 * h * k1[j]
    derivative(Xt, V, *P, k2, T)
    for j in range(m):
        Xt[j] = X[j] + 0.5 * h * k2[j]
    derivative(Xt, V, *P, k3, T)
    for j in range(m):
        Xt[j] = X[j] + h * k3[j]
    derivative(Xt, V, *P, k4, T)
    for j in range(m):
        X[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


class Plant:
    """The plant as a stepper with state: for the virtual rig and for hand-driven tests.

    Parameters
    ----------
    rig : Rig
    X0 : array_like, shape (6 + 3 n,)
        Initial state.
    l0_zero : array_like, shape (n,), m
        Unstretched cable lengths at ``q = 0``.
    h : float, s
        Integration step.
    overrides : dict, optional
        Parameter overrides (see :func:`plant_params`).
    """

    def __init__(self, rig: Rig, X0, l0_zero, h: float = 1e-4, overrides: dict | None = None):
        self.rig = rig
        self.params = plant_params(rig, l0_zero, overrides)
        self.X = np.array(X0, dtype=float)
        self.t = 0.0
        self.h = float(h)
        n = rig.n
        m = state_size(n)
        self._work = tuple(np.zeros(m) for _ in range(5))
        self.tensions = np.zeros(n)
        self._args = self.params.as_tuple()

    def step(self, V, duration: float) -> None:
        """Advance by ``duration`` (s) holding voltages ``V`` (n,), V."""
        # never a longer step than self.h (rounding to nearest could give up to 1.5x)
        steps = max(1, math.ceil(duration / self.h * (1.0 - 1e-9)))
        h = duration / steps
        Vv = np.ascontiguousarray(V, dtype=float)
        for _ in range(steps):
            rk4_step(self.X, Vv, h, *self._args, *self._work, self.tensions)
        derivative(self.X, Vv, *self._args, self._work[0], self.tensions)
        self.t += duration

    def derivative(self, V) -> np.ndarray:
        """``dX/dt`` at the current state and voltages ``V`` (n,)."""
        d = np.zeros_like(self.X)
        T = np.zeros(self.rig.n)
        derivative(self.X, np.ascontiguousarray(V, float), *self._args, d, T)
        return d

