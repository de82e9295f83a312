"""Physics checks of the plant alone (``cablescaffold.sim.plant``): the simulated series are
compared with the laws they must obey, not with another run of the same code.

Every assertion carries its tolerance and the reason for it. Recurring arguments:

* Rounding: states are O(1) numbers; one RK4 step does a few hundred flops, so the rounding
  noise per step is ~1e-16 relative, ~1e-13 after 1e4 steps.
* Trapezoid rule on samples ``F_k`` of spacing ``h`` (Peano kernel): on one interval the error
  is ``-int (t-a)(b-t)/2 F'' dt``, at most ``h^2/8 * int |F''|``; summed, at most
  ``h/8 * sum_k |F_{k+1} - 2 F_k + F_{k-1}|`` (the sampled variation of ``F'``). A jump ``J``
  of ``F`` inside an interval (a cable that becomes taut with a non-zero stretch rate: the
  Kelvin-Voigt tension jumps by ``c_A ds/dt / l0``) costs at most ``h J / 2``, and the two
  second differences next to it sum to about ``2 J``: ``h/2 * sum |second differences|``
  covers both the smooth and the jump case.
* RK4 on a linear mode ``exp(lambda t)``: the amplification per step differs from
  ``exp(h lambda)`` by ``(h lambda)^5 / 120``; over the decay this accumulates to at most
  ``|h lambda|^4 / (120 e)`` of the initial amplitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cablescaffold.model import kinematics as kin
from cablescaffold.model.rig import GRAVITY, load_rig
from cablescaffold.model.statics import tensions as distribute
from cablescaffold.packs import STATE
from cablescaffold.sim import plant as dy
from cablescaffold.sim.integrator import Plant

from .physics import rig_variant

RIG = load_rig("paper")
N = RIG.n
POSE = STATE.slice("pose", N)  # x, y, theta
VEL = STATE.slice("velocity", N)  # vx, vy, omega
IQ = STATE.slice("q", N)  # pulley angles
IQD = STATE.slice("qd", N)  # pulley rates
II = STATE.slice("current", N)  # motor currents
R_PULLEY = float(RIG.pulley_radius[0])
# One encoder count of the paper rig, in radians of the pulley: 2 pi / (400 * 20) = 7.9e-4.
COUNT_RAD = float(1.0 / RIG.counts_per_radian[0])


def equilibrium(pose, t_min=0.3):
    """Static state at ``pose`` with the minimum-tension statics solution (>= t_min)."""
    res = distribute(RIG, pose, t_min=[t_min] * N)
    assert bool(res.feasible)
    X0, l0z = dy.initial_state(RIG, pose, res.tensions)
    return X0, l0z, np.asarray(res.tensions)


def tensions_at(plant: Plant, V=None) -> np.ndarray:
    """Cable tensions at the plant's current state (the compiled right-hand side fills them)."""
    V = np.zeros(N) if V is None else np.asarray(V, float)
    dX = np.empty_like(plant.X)
    T = np.empty(N)
    dy.derivative(plant.X, np.ascontiguousarray(V), plant.params, dX, T)
    return T


def run_logged(plant: Plant, V, h: float, duration: float):
    """Step ``plant`` one RK4 step at a time; log the state and tensions at every step.

    Returns t (K+1,), X (K+1, 6+3n), T (K+1, n), the first row being the initial state.
    """
    K = int(round(duration / h))
    X = np.empty((K + 1, plant.X.size))
    T = np.empty((K + 1, N))
    X[0] = plant.X
    T[0] = tensions_at(plant, V)
    Vv = np.asarray(V, float)
    for k in range(K):
        plant.step(Vv, h)
        X[k + 1] = plant.X
        T[k + 1] = plant.tensions
    return np.arange(K + 1) * h, X, T


def cumtrapz(f: np.ndarray, h: float) -> np.ndarray:
    """Cumulative trapezoid integral along axis 0, starting at 0."""
    out = np.zeros_like(f)
    out[1:] = np.cumsum(0.5 * h * (f[1:] + f[:-1]), axis=0)
    return out


def second_difference_sum(f: np.ndarray) -> np.ndarray:
    """``sum_k |f_{k+1} - 2 f_k + f_{k-1}|`` along axis 0."""
    return np.sum(np.abs(np.diff(f, 2, axis=0)), axis=0)


def holding_voltage(X0) -> np.ndarray:
    """Voltages that hold the initial currents at a locked rotor: V = R i."""
    return RIG.resistance * X0[II]


# --------------------------------------------------------------------------------------------
# 1. static hold
# --------------------------------------------------------------------------------------------

HOLD_POSES = {
    "centre": (0.30, 0.35, 0.0),
    "left": (0.15, 0.35, 0.0),
    "right-low-tilted": (0.45, 0.20, 0.1),
    "paper-start": (0.10, 0.10, 0.0),
}


@pytest.mark.parametrize("friction", [True, False], ids=["with-friction", "frictionless"])
@pytest.mark.parametrize("pose", list(HOLD_POSES.values()), ids=list(HOLD_POSES))
def test_static_hold_stays_at_statics_solution(pose, friction):
    X0, l0z, T_stat = equilibrium(pose)
    # frictionless: the hold is the equilibrium itself, not dry friction masking an imbalance
    rig = RIG if friction else rig_variant(RIG, tau0=0.0)
    plant = Plant(rig, X0, l0z, h=1e-4)
    plant.step(holding_voltage(X0), 1.0)
    # The initial state is exact up to the rounding of l0 = l / (1 + T/EA) (1e-16 of 0.4 m):
    # a residual force EA/l0 * 4e-17 m ~ 1e-13 N moves 0.1 kg by < 1e-12 m in 1 s; 1e-9 m
    # leaves three orders of magnitude.
    assert np.max(np.abs(plant.X[POSE][:2] - pose[:2])) < 1e-9
    # same argument for the angle: residual moment 1e-14 N m on 2.6e-4 kg m^2 over 1 s
    assert abs(plant.X[STATE.start('theta', N)] - pose[2]) < 1e-9
    # platform and winches at rest: a residual acceleration ~1e-12 integrates to ~1e-12 m/s
    assert np.max(np.abs(plant.X[VEL])) < 1e-9
    assert np.max(np.abs(plant.X[IQD])) < 1e-9
    # winches held: 1e-9 rad is 1e-6 of an encoder count
    assert np.max(np.abs(plant.X[IQ])) < 1e-9
    # tensions are the statics solution: T = EA (l - l0) / l0 reproduces it to rounding
    # (1e-16 relative of l, times EA / l0 * l ~ 1e3 N -> 1e-13 N); 1e-9 N is generous
    assert np.max(np.abs(plant.tensions - T_stat)) < 1e-9
    # and they balance gravity: W t + w = 0 (same rounding argument)
    W = kin.structure_matrix(RIG, plant.X[POSE])
    assert np.max(np.abs(W @ plant.tensions + RIG.weight)) < 1e-9


# --------------------------------------------------------------------------------------------
# 2. Newton's law on a simulated series (winches locked by friction)
# --------------------------------------------------------------------------------------------

NEWTON_CASES = {
    # the brief's release: 2 mm, 1 mm, 0.01 rad from a 0.3 N pretension: cables go slack
    "centre-with-slack": ((0.30, 0.35, 0.0), 0.3, (0.002, 0.001, 0.01), True),
    "left-with-slack": ((0.15, 0.35, 0.0), 0.3, (0.002, 0.001, 0.01), True),
    # 3 N of pretension and a smaller release: every cable stays taut, F is smooth
    "centre-taut": ((0.30, 0.35, 0.0), 3.0, (0.0005, 0.0003, 0.002), False),
    "right-taut": ((0.42, 0.25, 0.05), 3.0, (0.0005, -0.0003, -0.002), False),
}


@pytest.mark.parametrize("pose, t_min, dp, slack", list(NEWTON_CASES.values()),
                         ids=list(NEWTON_CASES))
def test_newton_momentum_balance_from_logged_tensions(pose, t_min, dp, slack):
    h = 1e-5
    X0, l0z, _ = equilibrium(pose, t_min)
    X0[POSE] += dp
    # tau0 = 1000 N m: the stick band of the friction model holds each pulley at q' = 0
    plant = Plant(rig_variant(RIG, tau0=1e3), X0, l0z, h=h)
    t, X, T = run_logged(plant, holding_voltage(X0), h, 0.2)
    # winches locked: q' obeys q'' = -q'/STICK_TIME from 0, so q stays exactly 0
    assert np.max(np.abs(X[:, IQ])) < 1e-12
    if slack:  # the case exercises the unilateral cables (the test is about both regimes)
        assert np.min(T) == 0.0
    else:
        assert np.min(T) > 0.5
    poses = X[:, POSE]
    u = kin.unit_vectors(RIG, poses)  # (K, n, 2), attachment -> anchor
    force = np.einsum("kni,kn->ki", u, T)
    force[:, 1] -= RIG.mass * GRAVITY
    moment = kin.structure_matrix(RIG, poses)[:, 2, :]  # (K, n): (R c) x u per newton
    torque = np.sum(moment * T, axis=-1)
    F = np.column_stack([force, torque])  # (K, 3): fx, fy, mz
    V_ = STATE.view(X, N)
    momentum = np.column_stack([RIG.mass * V_.vx, RIG.mass * V_.vy, RIG.inertia * V_.omega])
    residual = np.max(np.abs(momentum - momentum[0] - cumtrapz(F, h)), axis=0)
    # trapezoid bound (module docstring): h/8 * sum|d2F| for smooth F, h/2 * sum|d2F| when
    # the cables' tension jumps on becoming taut. RK4's own error at h = 1e-5 on the fastest
    # mode (~400 rad/s, h omega = 4e-3) is ~(h omega)^4 / 120 ~ 1e-12 relative: negligible.
    factor = 0.5 if slack else 0.125
    tol = factor * h * second_difference_sum(F)
    scale = np.max(np.abs(momentum - momentum[0]), axis=0)
    assert np.all(residual <= tol), (residual, tol)
    # and the bound is a meaningful one: below 1 % of the momentum exchanged (a sign error
    # on gravity alone would be m g t = 0.2 N s against a momentum change of ~0.02 N s)
    assert np.all(tol < 1e-2 * scale), (tol, scale)


def test_structure_matrix_moment_is_r_cross_f():
    """The moment row of W (used above) equals (attachment - centre) x u from first principles."""
    pose = np.array([0.37, 0.28, 0.3])
    attach = kin.attachment_points(RIG, pose) - pose[:2]
    u = kin.unit_vectors(RIG, pose)
    cross = attach[:, 0] * u[:, 1] - attach[:, 1] * u[:, 0]
    # both are a few flops on O(0.1) numbers: rounding ~1e-17
    assert np.max(np.abs(kin.structure_matrix(RIG, pose)[2] - cross)) < 1e-15


# --------------------------------------------------------------------------------------------
# 3. energy
# --------------------------------------------------------------------------------------------

LOSSLESS = {"cA": 0.0, "c": 0.0, "tau0": 0.0, "Ke": 0.0}
RELEASE = ((0.30, 0.35, 0.0), (0.002, 0.001, 0.01))


def released_run(h, duration, overrides, pose=RELEASE[0], dp=RELEASE[1], t_min=0.3):
    """Release from a perturbed pose with the motor circuit open: no current, V = 0."""
    X0, l0z, _ = equilibrium(pose, t_min)
    X0[POSE] += dp
    X0[II] = 0.0  # no current, and with Ke = 0 and V = 0 none ever flows
    plant = Plant(rig_variant(RIG, **overrides), X0, l0z, h=h)
    t, X, T = run_logged(plant, np.zeros(N), h, duration)
    return plant, t, X, T


def spool_power(plant, X):
    """``dE/dt`` of the spool model: ``-0.5 EA s^2 / l0^2 * dl0/dt`` summed over cables, W."""
    p = plant.params
    EA, r, l0z = p.EA, p.r, p.l0_zero
    l0 = l0z - r * X[:, IQ]
    s = np.maximum(kin.cable_lengths(RIG, X[:, POSE]) - l0, 0.0)
    dl0 = -r * X[:, IQD]
    return np.sum(-0.5 * EA * s**2 / l0**2 * dl0, axis=-1)


def test_energy_free_winches_drift_is_the_spool_term():
    """Winches free, losses and electrics off: the platform falls, the pulleys pay out cable.

    ``dE/dt = -T ds/dt`` (work on bodies) ``+ T ds/dt - 0.5 EA s^2/l0^2 dl0/dt`` (elastic):
    the total drifts by exactly the integral of the spool term, because ``EA s^2 / (2 l0)``
    with ``l0 = l0_zero - r q`` is not a potential in ``q``.
    """
    h, dur = 2e-5, 0.5
    plant, t, X, _ = released_run(h, dur, LOSSLESS)
    # the winches really turn (precondition): more than 0.3 rad = 7 mm of cable paid out
    assert np.min(X[-1, IQ]) < -0.3
    # no current flows (precondition of "electrics off"): exactly zero
    assert np.max(np.abs(X[:, II])) == 0.0
    total = dy.energy(plant.params, X)["total"]
    drift = total - total[0]
    g = spool_power(plant, X)
    spool = cumtrapz(g, h)
    # integration error: the same run at h/2 (RK4, so the h run's error is ~16/15 of the
    # difference; a factor 2 covers the order loss at the slack/taut kinks)
    _, _, X2, _ = released_run(h / 2, dur, LOSSLESS)
    total2 = dy.energy(plant.params, X2[::2])["total"]
    integration = 2.0 * np.max(np.abs(total - total2))
    # trapezoid error of the spool integral: g has kinks where a cable slackens (h/2 bound)
    quadrature = 0.5 * h * second_difference_sum(g)
    tol = quadrature + integration
    assert np.max(np.abs(drift - spool)) <= tol, (np.max(np.abs(drift - spool)), tol)
    # hence the brief's bound: |drift| below the integral of |spool term| plus the errors
    bound = cumtrapz(np.abs(g), h)
    assert np.all(np.abs(drift) <= bound + tol)
    # and the test is sharp: the spool term is resolved (tol is under 1 % of it)
    assert tol < 0.01 * np.max(np.abs(spool))


LOCKED_CASES = {
    "with-slack": (RELEASE[0], RELEASE[1], 0.3),
    "taut": ((0.30, 0.35, 0.0), (0.0005, 0.0003, 0.002), 3.0),
}


@pytest.mark.parametrize("pose, dp, t_min", list(LOCKED_CASES.values()), ids=list(LOCKED_CASES))
def test_energy_conserved_with_locked_winches(pose, dp, t_min):
    h = 1e-5
    plant, t, X, T = released_run(h, 0.5, {**LOSSLESS, "J": 1e6}, pose, dp, t_min)
    # q stays put: |q| <= T_max r t^2 / (2 J) (~1e-8 rad, 1e-5 of an encoder count)
    assert np.max(np.abs(X[:, IQ])) <= 0.5 * np.max(T) * R_PULLEY * t[-1] ** 2 / 1e6
    E = dy.energy(plant.params, X)
    drift = np.max(np.abs(E["total"] - E["total"][0]))
    # Relative to the energy exchanged between kinetic and potential forms (datum-free; the
    # total itself is dominated by m g y = 0.34 J). RK4 at h omega ~ 4e-3: the per-step
    # energy error (h omega)^5/120 ~ 1e-14, and order loss at slack kinks, stay below 1e-6.
    exchanged = np.max(E["kinetic_platform"])
    assert drift < 1e-6 * exchanged, drift / exchanged


DAMPED_CASES = {
    # cable damping alone, winches locked (no spool term, so no energy source at all)
    "cable-damping-locked": {"tau0": 0.0, "Ke": 0.0, "c": 0.0, "J": 1e6},
    # every loss of the rig on, V = 0: cable and winch damping, dry friction, back-EMF braking
    "all-losses": {},
}


@pytest.mark.parametrize("overrides", list(DAMPED_CASES.values()), ids=list(DAMPED_CASES))
def test_energy_only_decreases_with_damping(overrides):
    h = 2e-5
    plant, t, X, _ = released_run(h, 0.5, overrides)
    E = dy.energy(plant.params, X)["total"]
    # the integration noise floor: the largest single-step energy change of the lossless
    # locked-winch run at this step (RK4 truncation + rounding)
    ref, _, Xl, _ = released_run(h, 0.5, {**LOSSLESS, "J": 1e6})
    El = dy.energy(ref.params, Xl)["total"]
    floor = np.max(np.abs(np.diff(El)))
    assert np.max(np.diff(E)) <= floor, (np.max(np.diff(E)), floor)
    # the damping does something: over 0.5 s it removes most of the energy released (the
    # cable mode decays with c_A / l0 = 1.25 N s/m on 0.1 kg: time constant ~0.16 s)
    exchanged = np.max(dy.energy(plant.params, X)["kinetic_platform"])
    assert E[0] - E[-1] > 0.5 * exchanged


# --------------------------------------------------------------------------------------------
# 4. dry friction
# --------------------------------------------------------------------------------------------


def sign_changes(x: np.ndarray) -> int:
    """Number of sign changes of a series, ignoring exact zeros."""
    s = np.sign(x)
    s = s[s != 0]
    return int(np.sum(s[1:] != s[:-1]))


@pytest.mark.parametrize("h", [1e-4, 2e-4, 1e-3], ids=["h=0.1ms", "h=0.2ms", "h=1ms"])
def test_friction_holds_under_load_below_tau0(h):
    """V = 0, no current, platform released 1 mm off: cable torques vary but stay < tau0."""
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    X0[POSE] += (0.001, 0.0005, 0.005)
    X0[II] = 0.0
    plant = Plant(RIG, X0, l0z, h=h)
    t, X, T = run_logged(plant, np.zeros(N), h, 1.0)
    # precondition: the load torque T r stays below tau0 = 0.1 N m (and does vary)
    assert np.max(T) * R_PULLEY < float(RIG.dry_friction[0])
    assert np.ptp(T[:, 0]) > 0.5
    # no creep: 1e-9 rad is 1e-6 of an encoder count (7.9e-4 rad)
    assert np.max(np.abs(X[:, IQ] - X[0, IQ])) < 1e-9
    # no chatter: the pulley rate never changes sign
    assert max(sign_changes(X[:, IQD][:, i]) for i in range(N)) == 0


@pytest.mark.parametrize("h", [1e-4, 2e-4, 1e-3], ids=["h=0.1ms", "h=0.2ms", "h=1ms"])
@pytest.mark.parametrize("qd0", [2.0, -3.0], ids=["winding-in", "paying-out"])
def test_friction_coasting_winch_stops_without_chatter(qd0, h):
    """A winch coasting at qd0 with V = 0 slows (friction, back-EMF, cable), sticks, stays."""
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    X0[II] = 0.0
    X0[IQD] = qd0
    plant = Plant(RIG, X0, l0z, h=h)
    t, X, T = run_logged(plant, np.zeros(N), h, 1.0)
    qd = X[:, IQD]
    # a handful at most: the Karnopp stick band decays q' to zero without crossing it
    assert max(sign_changes(qd[:, i]) for i in range(N)) <= 2
    # stopped by half time (electrical braking b = c + N^2 Kt Ke / R = 0.52 N m s: time
    # constant J / b = 2.4 ms) and held from there: 1e-9 rad is 1e-6 of an encoder count
    half = len(t) // 2
    assert np.max(np.abs(X[-1, IQ] - X[half, IQ])) < 1e-9
    # it moved the right way (more than a count), and no further than the linear coasting
    # distance |qd0| J / b (exact for J q'' = -c q' + N Kt i, L i' = -R i - N Ke q' from
    # i = 0 to rest, whatever L: integrate both equations), since friction minus the cable
    # torque (tau0 - T r > 0) only opposes the motion; plus the stick band's w_stick STICK_TIME
    moved = X[-1, IQ] - X[0, IQ]
    b = float(RIG.viscous_damping[0] + RIG.gear_ratio[0] ** 2 * RIG.torque_constant[0]
              * RIG.back_emf_constant[0] / RIG.resistance[0])
    J = float(RIG.winch_inertia[0])
    w_stick = float(RIG.dry_friction[0]) * dy.STICK_TIME / J
    assert np.all(np.sign(moved) == np.sign(qd0))
    assert np.all(np.abs(moved) > COUNT_RAD)
    assert np.all(np.abs(moved) < abs(qd0) * J / b + w_stick * dy.STICK_TIME)


def breakaway_voltage(T, direction):
    """Stall voltage whose motor torque N Kt V / R equals the cable torque + or - tau0."""
    tau0 = float(RIG.dry_friction[0])
    nkt = float(RIG.gear_ratio[0] * RIG.torque_constant[0])
    return (T * R_PULLEY + direction * tau0) * float(RIG.resistance[0]) / nkt


@pytest.mark.parametrize("direction", [1, -1], ids=["wind-in", "pay-out"])
@pytest.mark.parametrize("fraction", [0.9, 1.1], ids=["below-breakaway", "above-breakaway"])
def test_friction_breakaway_threshold(fraction, direction):
    """Cable 1 of a resting rig under a constant voltage: it moves iff the stall torque
    N Kt V / R exceeds T r + tau0 (winding in) or falls below T r - tau0 (paying out)."""
    X0, l0z, T0 = equilibrium((0.30, 0.35, 0.0))
    X0[II] = 0.0
    V = np.zeros(N)
    V[0] = fraction * breakaway_voltage(T0[0], direction)
    plant = Plant(RIG, X0, l0z, h=1e-4)
    t, X, T = run_logged(plant, V, 1e-4, 0.3)
    dq = X[-1, IQ][0] - X[0, IQ][0]
    if fraction < 1:
        # held: stall torque 10 % short of breaking away (current settles in L/R = 0.6 ms);
        # 1e-9 rad is 1e-6 of an encoder count
        assert abs(dq) < 1e-9
    else:
        # moves the commanded way by more than one encoder count; it stops again once the
        # cable tension has changed by 10 % of (T r + tau0) / r (~0.5 N: ~2e-4 m of cable)
        assert direction * dq > COUNT_RAD
    # the other winches (V = 0, load below tau0) do not move at all
    assert np.max(np.abs(X[:, IQ][:, 1:])) < 1e-9


def test_friction_kinetic_regime_acceleration():
    """At a sliding state the pulley acceleration is (N Kt i - T r - c q' - tau0 sgn q') / J."""
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    X0[II] = 0.0
    V = np.array([10.0, -10.0, 6.0, -6.0])  # large: well past breakaway both ways
    plant = Plant(RIG, X0, l0z, h=1e-4)
    plant.step(V, 0.02)
    qd = plant.X[IQD]
    J = RIG.winch_inertia
    w_stick = RIG.dry_friction * dy.STICK_TIME / J
    # precondition: every pulley slides, well outside the stick band (twice its half-width:
    # the calibrated tau0 of the paper rig makes the band 1.75 rad/s wide), in the voltage's
    # direction
    assert np.all(np.abs(qd) > 2 * w_stick)
    assert np.all(np.sign(qd) == np.sign(V))
    T = plant.tensions  # at the current state (they do not depend on V)
    expected = (RIG.gear_ratio * RIG.torque_constant * plant.X[II] - T * RIG.pulley_radius
                - RIG.viscous_damping * qd - RIG.dry_friction * np.sign(qd)) / J
    got = plant.derivative(V)[IQD]
    # the same few flops in another order: rounding ~1e-16 of the largest torque term
    # (N Kt i ~ 1 N m) divided by J = 1.2e-3 -> ~1e-13 rad/s^2
    assert np.max(np.abs(got - expected)) < 1e-9 * np.max(np.abs(expected))


# --------------------------------------------------------------------------------------------
# 5. motor electrics
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("h", [1e-5, 1e-4], ids=["h=10us", "h=100us"])
@pytest.mark.parametrize("i0", [0.0, 1.0], ids=["from-rest", "from-1A"])
def test_motor_current_rises_with_time_constant_L_over_R(i0, h):
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    X0[II] = i0
    V = np.array([5.0, -5.0, 12.0, 0.0])
    # locked rotor: J = 1e9 kg m^2, so q' < N Kt i t / J ~ 1e-11 rad/s and the back-EMF
    # N Ke q' < 1e-9 V, far below what is resolved here
    plant = Plant(rig_variant(RIG, J=1e9), X0, l0z, h=h)
    t, X, _ = run_logged(plant, V, h, 5e-3)
    R = RIG.resistance
    tau = RIG.inductance / R
    i_exact = V / R + (i0 - V / R) * np.exp(-t[:, None] / tau)
    err = np.max(np.abs(X[:, II] - i_exact), axis=0)
    # RK4 on exp(-t/tau), z = h/tau (module docstring): max error |z|^4/(120 e) |i0 - V/R|;
    # factor 2 for the next term of the series, 1e-12 A for rounding
    z = h / tau
    tol = 2 * z**4 / (120 * math.e) * np.abs(i0 - V / R) + 1e-12
    assert np.all(err <= tol), (err, tol)
    # the time constant itself: where (i - V/R) / (i0 - V/R) crosses 1/e, found by linear
    # interpolation between samples (error h^2/(8 tau) relative to tau: z^2/8), is L/R
    for j in np.flatnonzero(np.abs(i0 - V / R) > 0):
        ratio = (X[:, II][:, j] - V[j] / R[j]) / (i0 - V[j] / R[j])
        k = int(np.argmax(ratio < math.exp(-1)))
        t_e = t[k - 1] + (ratio[k - 1] - math.exp(-1)) / (ratio[k - 1] - ratio[k]) * h
        assert abs(t_e - tau[j]) < tau[j] * (z[j] ** 2 / 4 + 1e-9)


# --------------------------------------------------------------------------------------------
# 6. unilateral cables
# --------------------------------------------------------------------------------------------


def state_tensions(X, l0z, overrides=None, V=None):
    params = dy.plant_params(rig_variant(RIG, **(overrides or {})), l0z)
    dX = np.empty_like(X)
    T = np.empty(N)
    V = np.zeros(N) if V is None else V
    dy.derivative(X, np.ascontiguousarray(V, float), params, dX, T)
    return T, dX


def test_unilateral_tension_is_hooke_when_stretched_and_zero_when_paid_out():
    X0, l0z, T0 = equilibrium((0.30, 0.35, 0.0))
    l = kin.cable_lengths(RIG, X0[POSE])
    EA = float(RIG.stiffness[0])
    # sweep cable 1 from 5 mm paid out to 1 mm wound in (at rest: no damping term)
    for dq in np.linspace(-0.2, 0.04, 49):
        X = X0.copy()
        X[IQ.start] = dq  # cable 1
        T, _ = state_tensions(X, l0z)
        l0 = l0z[0] - R_PULLEY * dq
        s = l[0] - l0
        hooke = EA * s / l0 if s > 0 else 0.0
        # never negative: exactly
        assert T[0] >= 0.0
        # Hooke's law k = EA / l0 on the stretch: a few flops, rounding 1e-16 * EA ~ 1e-13 N
        assert abs(T[0] - hooke) < 1e-9
        if s <= 0:
            assert T[0] == 0.0
        # the other cables are untouched by cable 1's winch
        assert np.max(np.abs(T[1:] - T0[1:])) < 1e-9


def test_unilateral_compression_never_pushes():
    """A barely taut cable shortening fast: stretch term + damping term < 0 -> zero, not a push."""
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    u1 = kin.unit_vectors(RIG, X0[POSE])[0]
    X = X0.copy()
    l = kin.cable_lengths(RIG, X[POSE])
    # cable 1: stretch 1 um (elastic 2.5e-3 N), platform moving towards its anchor at 1 m/s
    # (damping c_A/l0 * dl/dt = -1.25 N)
    X[IQ.start] = (l0z[0] - (l[0] - 1e-6)) / R_PULLEY
    X[VEL][:2] = u1 * 1.0
    T, dX = state_tensions(X, l0z)
    assert T[0] == 0.0
    # and the platform acceleration is that of the three other cables and gravity alone
    Xo = X.copy()
    Xo[6] = -1.0  # cable 1 paid out by 25 mm: certainly slack
    To, dXo = state_tensions(Xo, l0z)
    assert To[0] == 0.0
    # identical inputs to the same sums: equal to rounding (1e-12 of accelerations ~10 m/s^2)
    assert np.max(np.abs(dX[VEL] - dXo[3:6])) < 1e-12 * max(1.0, np.max(np.abs(dX[VEL])))


def test_all_cables_slack_is_free_fall():
    X0, l0z, _ = equilibrium((0.30, 0.35, 0.0))
    X = X0.copy()
    X[IQ] = -0.5  # every cable paid out by 12.5 mm
    X[VEL] = (0.1, -0.2, 0.3)  # moving: damping must not act on slack cables either
    T, dX = state_tensions(X, l0z)
    assert np.all(T == 0.0)
    # free fall: a = (0, -g), alpha = 0 (exact: no other force term in the sum)
    assert dX[STATE.start('vx', N)] == 0.0 and dX[STATE.start('omega', N)] == 0.0
    assert dX[STATE.start('vy', N)] == pytest.approx(-GRAVITY, rel=1e-15)
