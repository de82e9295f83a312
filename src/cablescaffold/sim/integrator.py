"""Classical Runge-Kutta (RK4) steps of the plant, compiled, and the plant as a stepper with
state (:class:`Plant`, for the virtual rig and for hand-driven tests).

Every function takes the plant's parameters as one pack ``P``
(:class:`~cablescaffold.packs.PlantParams`) and work arrays allocated once by the caller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..control.reference import COUNT_RTOL
from ..errors import CableSolveError
from ..model.rig import Rig
from .plant import derivative, derivative_of, derivative_straight, plant_params, state_size

__all__ = ["rk4_step", "rk4_finish", "rk4_stages", "rk4_advance", "Plant", "substeps",
           "check_cable_solves", "rk4_stages_straight", "rk4_advance_straight"]


def substeps(period: float, step: float) -> int:
    """Runge-Kutta steps per ``period`` (s) with steps at most ``step`` (s): never a longer
    step than asked for (rounding to nearest could give up to 1.5x), a ratio within
    COUNT_RTOL of a whole number taken as whole."""
    return max(1, math.ceil(period / step * (1.0 - COUNT_RTOL)))


@njit(cache=True, error_model="numpy")
def rk4_step(X, V, h, P, k1, k2, k3, k4, Xt, T):
    """Advance ``X`` in place by one classical Runge-Kutta step ``h`` (s) at voltages ``V``.

    Parameters
    ----------
    X : ndarray, shape (6 + 3 n,)
        State, advanced in place.
    V : ndarray, shape (n,), V
    h : float, s
    P : PlantParams
    k1, k2, k3, k4, Xt : ndarray, shape (6 + 3 n,)
        Work arrays.
    T : ndarray, shape (n,), N
        Work array; ends up holding the tensions of the last stage, not of the new state
        (call :func:`~cablescaffold.sim.plant.derivative` for those).
    """
    derivative(X, V, P, k1, T)
    rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, X.shape[0])


@njit(cache=True, error_model="numpy")
def rk4_finish(X, V, h, P, k1, k2, k3, k4, Xt, T):
    """The rest of :func:`rk4_step` once ``k1 = f(X, V)`` is known: stages 2-4 and the update.

    ``derivative`` into ``k1`` then ``rk4_finish`` is exactly ``rk4_step``; the closed loop
    evaluates ``derivative`` at the start of each period anyway (for the logged tensions), so
    this saves it one evaluation per step.
    """
    rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, X.shape[0])


@njit(cache=True, error_model="numpy")
def rk4_advance(X, V, h, steps, P, k1, k2, k3, k4, Xt, T):
    """``steps`` steps of :func:`rk4_step` at constant voltages, then the tensions of the new
    state into ``T`` (N)."""
    m = X.shape[0]
    for _ in range(steps):
        derivative(X, V, P, k1, T)
        rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m)
    derivative(X, V, P, k1, T)


def _make_stages(any_model: bool):
    """:func:`rk4_stages` over the general right-hand side (``any_model``) or over the
    straight cables' (:func:`~cablescaffold.sim.plant.derivative_straight`); the flag is a
    constant of the closure, its branch compiled out."""

    def rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m):
        """The body of :func:`rk4_finish` for a state of length ``m``, inlined where it is
        called: a compiled loop that passes a constant ``m`` (the closed loop does, per rig
        size) gets the update loops unrolled and no call (about 20 % off a closed-loop
        run)."""
        for j in range(m):
            Xt[j] = X[j] + 0.5 * h * k1[j]
        if any_model:
            derivative(Xt, V, P, k2, T)
        else:
            derivative_straight(Xt, V, P, k2, T)
        for j in range(m):
            Xt[j] = X[j] + 0.5 * h * k2[j]
        if any_model:
            derivative(Xt, V, P, k3, T)
        else:
            derivative_straight(Xt, V, P, k3, T)
        for j in range(m):
            Xt[j] = X[j] + h * k3[j]
        if any_model:
            derivative(Xt, V, P, k4, T)
        else:
            derivative_straight(Xt, V, P, k4, T)
        for j in range(m):
            X[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])

    return njit(error_model="numpy", inline="always")(rk4_stages)


rk4_stages = _make_stages(True)
rk4_stages_straight = _make_stages(False)


@njit(cache=True, error_model="numpy")
def rk4_advance_straight(X, V, h, steps, P, k1, k2, k3, k4, Xt, T):
    """:func:`rk4_advance` over the straight cables' right-hand side (a rig without
    catenaries: the same numbers, without the catenary's branch)."""
    m = X.shape[0]
    for _ in range(steps):
        derivative_straight(X, V, P, k1, T)
        rk4_stages_straight(X, V, h, P, k1, k2, k3, k4, Xt, T, m)
    derivative_straight(X, V, P, k1, T)


def check_cable_solves(params, t: float) -> None:
    """Raise :class:`~cablescaffold.errors.CableSolveError` when a catenary cable's solve
    failed since the last check (``params.fail``), naming the first such cable and ``t``."""
    fail = params.fail
    if np.any(fail != 0):
        i = int(np.flatnonzero(fail)[0])
        fail[:] = 0
        raise CableSolveError(
            f"cable {i + 1}: no catenary through its anchor and attachment at t = {t:.4f} s "
            "(the solve for its end force failed: a cable folded or a pose far outside the "
            "workspace)", cable=i + 1, time=t)


class Plant:
    """The plant as a stepper with state: for the virtual rig and for hand-driven tests.

    Parameters
    ----------
    rig : Rig
        The rig simulated (change a physical value with :meth:`Rig.with_`).
    X0 : array_like, shape (6 + 3 n,)
        Initial state.
    l0_zero : array_like, shape (n,), m
        Unstretched cable lengths at ``q = 0``.
    h : float, s
        Largest integration step.

    Attributes
    ----------
    X : ndarray, shape (6 + 3 n,)
        The state, SI.
    t : float, s
    tensions : ndarray, shape (n,), N
        Cable tensions at the current state (after :meth:`step`).
    params : PlantParams
    """

    def __init__(self, rig: Rig, X0, l0_zero, h: float = 1e-4):
        self.rig = rig
        self.params = plant_params(rig, l0_zero)
        self.X = np.array(X0, dtype=float)
        self.t = 0.0
        self.h = float(h)
        n = rig.n
        m = state_size(n)
        self._work = tuple(np.zeros(m) for _ in range(5))
        self.tensions = np.zeros(n)
        # a rig without catenaries steps through the straight cables' right-hand side
        self._advance = rk4_advance if rig.sagging else rk4_advance_straight

    def step(self, V, duration: float) -> None:
        """Advance by ``duration`` (s) holding voltages ``V`` (n,), V.

        Raises
        ------
        CableSolveError
            A catenary cable's end force could not be found during the step.
        """
        steps = substeps(duration, self.h)
        h = duration / steps
        Vv = np.ascontiguousarray(V, dtype=float)
        self._advance(self.X, Vv, h, steps, self.params, *self._work, self.tensions)
        self.t += duration
        check_cable_solves(self.params, self.t)

    def derivative(self, V) -> np.ndarray:
        """``dX/dt`` at the current state and voltages ``V`` (n,), SI."""
        d = np.zeros_like(self.X)
        T = np.zeros(self.rig.n)
        derivative_of(self.params)(self.X, np.ascontiguousarray(V, float), self.params, d, T)
        return d
