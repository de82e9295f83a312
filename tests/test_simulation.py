"""Closed-loop checks (``cablescaffold.simulate``): the runs against physics and against linear
models derived here from the rig's numbers, not against other runs of the same code.

Tolerances are given and justified next to each assertion. Two facts recur:

* Trapezoid rule on samples of spacing ``h`` (Peano kernel): the error is at most
  ``h/8 * sum_k |F_{k+1} - 2 F_k + F_{k-1}|`` (``h^2/8`` times the variation of ``F'``).
* RK4 is stable on a mode ``lambda`` while ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1``,
  ``z = h lambda``; the critical step of a linearised plant follows from its eigenvalues.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.linalg import expm

import cablescaffold as cs
from cablescaffold.control import CordController, convert_gains, plan
from cablescaffold.errors import InfeasibleMotionError, SimulationDiverged
from cablescaffold.model import kinematics as kin
from cablescaffold.model.rig import GRAVITY, load_rig, rig_from_dict, rig_to_dict
from cablescaffold.model.statics import tensions as distribute
from cablescaffold.model.workspace import evaluate_poses
from cablescaffold.packs import STATE
from cablescaffold.sim.integrator import Plant
from cablescaffold.sim.plant import initial_state, state_size
from cablescaffold.sim.scenario import load_scenario, scenario_from_dict, scenario_names

from .physics import rig_variant

RIG = load_rig("paper")
N = RIG.n
IQ, II = STATE.slice("q", N), STATE.slice("current", N)  # pulley angles, motor currents
IY = STATE.start("y", N)
METRIC_KEYS = {"l1", "l2", "l3", "l4", "x", "y", "theta"}


@functools.cache
def run(name: str, **changes):
    """Simulate a built-in scenario with some fields changed (cached: runs are reused)."""
    sc = load_scenario(name)
    return cs.simulate(sc.with_(**changes) if changes else sc)


def rig_with(**values):
    """The paper rig with some values changed: ``rig_with(winch__dry_friction=0.0)``."""
    d = rig_to_dict(RIG)
    for key, v in values.items():
        section, field = key.split("__")
        d[section][field] = v
    return rig_from_dict(d)


def momentum(rig, velocity):
    return np.column_stack([rig.mass * velocity[:, 0], rig.mass * velocity[:, 1],
                            rig.inertia * velocity[:, 2]])


def net_wrench(rig, poses, tensions):
    """Cable wrench plus gravity on the platform, (T, 3): sum T_i (u_i, (R c_i) x u_i) + m g."""
    F = np.einsum("kij,kj->ki", kin.structure_matrix(rig, poses), tensions)
    F[:, 1] -= rig.mass * GRAVITY
    return F


def cumtrapz(f, h):
    out = np.zeros_like(f)
    out[1:] = np.cumsum(0.5 * h * (f[1:] + f[:-1]), axis=0)
    return out


# --------------------------------------------------------------------------------------------
# the linearised plant, derived from the rig (kinematics + the rig's constants only)
# --------------------------------------------------------------------------------------------


def linear_plant(rig, pose, T0):
    """Continuous linear model ``x' = A x + B V`` about a static pose with tensions ``T0``.

    State: platform pose and velocity deviations (6), pulley angles (n) and rates (n), motor
    currents (n). Cable i: ``T = EA (l / l0 - 1) + (c_A / l0)(dl/dt + r dq/dt)``, with
    ``l0 = l0_zero - r q``; so ``dT = (EA/l0) dl + (EA l r / l0^2) dq + (c_A/l0)(dl' + r dq')``
    and ``dl = -W^T dp``. Platform: ``M dp'' = W dT + (dW/dp dp) T0`` (geometric stiffness by
    central differences of the structure matrix). Winch: ``J dq'' = N Kt di - r dT - c dq'``.
    Motor: ``L di' = dV - R di - N Ke dq'``.
    """
    n = rig.n
    pose = np.asarray(pose, float)
    l = kin.cable_lengths(rig, pose)
    EA = rig.stiffness
    l0 = l / (1.0 + T0 / EA)
    r, J = rig.pulley_radius, rig.winch_inertia
    W = kin.structure_matrix(rig, pose)
    eps = 1e-7
    dWT = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = eps
        dWT[:, j] = (kin.structure_matrix(rig, pose + e)
                     - kin.structure_matrix(rig, pose - e)) @ T0 / (2 * eps)
    Minv = np.diag(1.0 / np.array([rig.mass, rig.mass, rig.inertia]))
    damp = np.diag(rig.damping / l0)
    dT_dp = -np.diag(EA / l0) @ W.T
    dT_dv = -damp @ W.T
    dT_dq = np.diag(EA * l * r / l0**2)
    dT_dqd = damp * r
    m = state_size(n)
    A = np.zeros((m, m))
    B = np.zeros((m, n))
    P, V_, Q, QD, I_ = (STATE.slice(k, n) for k in ("pose", "velocity", "q", "qd", "current"))
    A[P, V_] = np.eye(3)
    A[V_, P] = Minv @ (W @ dT_dp + dWT)
    A[V_, V_] = Minv @ W @ dT_dv
    A[V_, Q] = Minv @ W @ dT_dq
    A[V_, QD] = Minv @ W @ dT_dqd
    A[Q, QD] = np.eye(n)
    rJ = (r / J)[:, None]
    A[QD, P] = -rJ * dT_dp
    A[QD, V_] = -rJ * dT_dv
    A[QD, Q] = -rJ * dT_dq
    A[QD, QD] = -rJ * dT_dqd - np.diag(rig.viscous_damping / J)
    A[QD, I_] = np.diag(rig.gear_ratio * rig.torque_constant / J)
    A[I_, QD] = -np.diag(rig.gear_ratio * rig.back_emf_constant / rig.inductance)
    A[I_, I_] = -np.diag(rig.resistance / rig.inductance)
    B[I_, :] = np.diag(1.0 / rig.inductance)
    return A, B


def zoh(A, B, h):
    """Exact discretisation with the input held over ``h``."""
    m, k = B.shape
    M = np.zeros((m + k, m + k))
    M[:m, :m] = A
    M[:m, m:] = B
    E = expm(M * h)
    return E[:m, :m], E[:m, m:]


def rk4_amplification(z):
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


def rk4_critical_step(eigenvalues) -> float:
    """Largest step for which RK4 keeps every mode bounded (scan, then bisection)."""
    lam = np.asarray(eigenvalues)
    lam = lam[np.abs(lam) > 1e-6 * np.max(np.abs(lam))]  # rigid/integrator modes: R(0) = 1

    def stable(h):
        return np.max(np.abs(rk4_amplification(h * lam))) <= 1 + 1e-9

    hs = np.geomspace(1e-7, 1e-1, 600)
    first_bad = next(h for h in hs if not stable(h))
    lo, hi = first_bad / hs[1] * hs[0], first_bad
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


# --------------------------------------------------------------------------------------------
# 1. the built-in scenarios run
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", scenario_names())
def test_builtin_scenario_runs_with_documented_arrays(name):
    res = run(name)
    sc = res.scenario
    T = res.t.size
    # one sample per control period, from 0 to the duration
    assert T == math.floor(sc.duration * sc.rate + 1e-9) + 1
    # uniform at 1/rate: arange(K) / rate is exact to rounding (1e-16 of 20 s)
    assert np.max(np.abs(np.diff(res.t) - 1.0 / sc.rate)) < 1e-12
    for field in ("pose", "velocity", "pose_ref", "velocity_ref"):
        assert getattr(res, field).shape == (T, 3), field
    for field in ("lengths", "lengths_ref", "tensions", "q", "qd", "voltage", "current",
                  "duty", "power_mech", "power_elec", "counts"):
        assert getattr(res, field).shape == (T, N), field
        assert np.all(np.isfinite(getattr(res, field))), field
    for key in ("rms_error", "max_error"):
        assert set(res.metrics[key]) == METRIC_KEYS
    # the figures are those of the logged arrays (computed here with plain numpy; the
    # compiled reduction sums in order: 1e-12 relative covers the rounding of 1e4 terms)
    err = np.column_stack([res.lengths - res.lengths_ref, res.pose - res.pose_ref])
    names = [f"l{i + 1}" for i in range(N)] + ["x", "y", "theta"]
    for j, k in enumerate(names):
        assert res.metrics["rms_error"][k] == pytest.approx(
            math.sqrt(np.mean(err[:, j] ** 2)), rel=1e-12)
        assert res.metrics["max_error"][k] == np.max(np.abs(err[:, j]))
    assert res.status == "ok"
    # physical ranges: cables never push; PWM duty within [-1, 1] (exactly: clipped)
    assert np.min(res.tensions) >= 0.0
    assert np.max(np.abs(res.duty)) <= 1.0
    # RMS error never exceeds the max error (a property of the two definitions)
    for k in METRIC_KEYS:
        assert res.metrics["rms_error"][k] <= res.metrics["max_error"][k] * (1 + 1e-12)


# --------------------------------------------------------------------------------------------
# 2. integrator accuracy
# --------------------------------------------------------------------------------------------


def test_halving_plant_step_changes_rms_errors_under_one_percent():
    base = load_scenario("paper-sim")
    a = run("paper-sim")
    b = run("paper-sim", step=base.step / 2)
    for k in METRIC_KEYS:
        ra, rb = a.metrics["rms_error"][k], b.metrics["rms_error"][k]
        # the acceptance criterion of the issue: under 1 % for every RMS error
        assert abs(ra - rb) < 0.01 * rb, (k, ra, rb)


# --------------------------------------------------------------------------------------------
# 3. static hold in closed loop
# --------------------------------------------------------------------------------------------

HOLD_POSE = [0.30, 0.35, 0.0]


def hold_scenario(rig, duration=1.0, **sections):
    d = {"name": "hold", "duration": duration,
         "trajectory": {"type": "trapezoid", "start": HOLD_POSE, "goal": HOLD_POSE,
                        "v_max": 0.05, "a_max": 0.1}}
    d.update(sections)
    return scenario_from_dict(d, rig=rig)


def test_static_hold_paper_rig_friction_holds_the_statics_solution():
    """Quantised encoders, PWM: the PI starts with a zero integrator, the currents decay, and
    dry friction (T r <= 0.027 N m < tau0 = 0.1 N m) holds the pulleys where they are."""
    res = cs.simulate(hold_scenario(RIG))
    goal = np.array(HOLD_POSE)
    # nothing moves: the initial state is exact to rounding (1e-16 of 0.4 m)
    assert np.max(np.abs(res.pose - goal)) < 1e-9
    # tensions are the planned start distribution: statics with t_min = pretension
    T_stat = distribute(RIG, goal, t_min=[res.scenario.pretension] * N).tensions
    # EA (l / l0 - 1) reproduces the tension to rounding: 1e-16 * EA ~ 1e-13 N
    assert np.max(np.abs(res.tensions - T_stat)) < 1e-9
    W = kin.structure_matrix(RIG, res.pose[-1])
    # balance of forces: the brief's 1e-6 N (rounding is ~1e-13 N)
    assert np.max(np.abs(W @ res.tensions[-1] + RIG.weight)) < 1e-6


def test_static_hold_frictionless_pi_settles_at_an_equilibrium():
    """Without dry friction the PI itself must hold the load: the cables first sag by the P
    droop, then the integral action pulls them back."""
    rig = rig_with(winch__dry_friction=0.0)
    sc = hold_scenario(rig, sensors={"encoder": "ideal"}, controller={"pwm": False})
    res = cs.simulate(sc)
    goal = np.array(HOLD_POSE)
    # droop of a P-only loop under the holding torque T r: e = V_hold / Kp with
    # V_hold = R T r / (N Kt); the integral action only reduces it
    kp_si, _ = convert_gains(rig, sc.kp, sc.ki, sc.gain_units, sc.rate)
    T0 = res.tensions[0]
    droop = rig.resistance * T0 * rig.pulley_radius / (rig.gear_ratio * rig.torque_constant)
    droop = droop / kp_si
    assert np.max(droop) < 2e-5  # 14 um: "a few micrometres" is the scale
    err_l = np.abs(res.lengths[-1] - res.lengths_ref[-1])
    assert np.all(err_l <= droop), (err_l, droop)
    # the pose then within the largest droop (lengths map to the pose through W^T, whose
    # rows are unit vectors: |dl| <= |dp| + |R c| |dtheta|; in y the upper cables pull
    # symmetrically, and x, theta are not excited by a symmetric sag)
    assert np.max(np.abs(res.pose[-1, :2] - goal[:2])) <= np.max(droop)
    # settled: the platform is at rest, so the cables balance gravity. Residual force
    # m |a| with the slow integral mode still creeping at ~1e-6 m/s: 1e-6 N is the brief's
    W = kin.structure_matrix(rig, res.pose[-1])
    assert np.max(np.abs(W @ res.tensions[-1] + rig.weight)) < 1e-6
    # and every cable is still taut (the sag never slackens the 0.5 N pretensioned cables)
    assert np.min(res.tensions) > 0.0


# --------------------------------------------------------------------------------------------
# 4. Newton's law on the closed-loop logged series
# --------------------------------------------------------------------------------------------


def test_newton_on_closed_loop_log():
    """Momentum change of the platform = integral of (sum T u + m g), from the log.

    The log is at the control rate (1 kHz); the trapezoid bound is ``h/8 sum |d2F|``. Run at
    half the scenario's plant step (0.5 ms, two RK4 steps per period; the previous test shows
    it tracks the same): at the scenario's own 1 ms step, RK4's truncation on the platform's
    fastest mode (~360 rad/s, h omega = 0.36) adds a residual of the same size as the
    sampling bound in the angular momentum, so the sampling bound alone would not cover it.
    """
    base = load_scenario("paper-sim")
    res = run("paper-sim", step=base.step / 2)
    rig = res.rig
    h = float(res.t[1] - res.t[0])
    F = net_wrench(rig, res.pose, res.tensions)
    p = momentum(rig, res.velocity)
    residual = np.max(np.abs(p - p[0] - cumtrapz(F, h)), axis=0)
    tol = h / 8 * np.sum(np.abs(np.diff(F, 2, axis=0)), axis=0)
    assert np.all(residual <= tol), (residual, tol)
    # the bound is sharp enough to mean something: a missing m g alone would be 11.5 N s
    # over the run, a 1 % error in one cable's tension ~0.2 N s; tol is ~1e-5 N s
    assert tol[0] < 1e-4 and tol[1] < 1e-4


# --------------------------------------------------------------------------------------------
# 5. small step response against linear models
# --------------------------------------------------------------------------------------------


class StepTrajectory:
    """A pose step at t = 0+ (duck-typed trajectory for :func:`cablescaffold.control.plan`)."""

    def __init__(self, start, goal, duration):
        self.start, self.goal = np.asarray(start, float), np.asarray(goal, float)
        self.duration = float(duration)

    def evaluate(self, t):
        t = np.asarray(t, float)
        pose = np.where((t > 0)[..., None], self.goal, self.start)
        zeros = np.zeros_like(pose)

        class Sample:
            pass

        s = Sample()
        s.t, s.pose, s.velocity, s.acceleration = t, pose, zeros, zeros.copy()
        return s


def rise_time(t, y, target):
    """10-90 % rise time with linear interpolation between samples."""
    f = y / target

    def crossing(level):
        k = int(np.argmax(f >= level))
        return t[k - 1] + (level - f[k - 1]) / (f[k] - f[k - 1]) * (t[k] - t[k - 1])

    return crossing(0.9) - crossing(0.1)


def overshoot(y, target):
    return float(np.max(y / target) - 1.0)


STEP_POSE = np.array([0.30, 0.35, 0.0])
STEP = np.array([0.0, 0.001, 0.0])  # 1 mm up
RATE, KP, KI, UNITS = 1000.0, 2000.0, 500.0, "N*m/m"  # paper-sim's controller
SUB = 10  # plant steps per control period, logged: 0.1 ms resolution for the rise time


@functools.cache
def step_response():
    """Closed loop (the package's controller and plant) and the two linear models."""
    duration = 0.3
    traj = StepTrajectory(STEP_POSE, STEP_POSE + STEP, duration)
    ref = plan(RIG, traj, RATE, duration=duration, controller="pi")
    ctrl = CordController(RIG, ref, RATE, KP, KI, UNITS, pwm_levels=0)
    X0, l0z = initial_state(RIG, ref.pose[0], ref.initial_tensions)
    # linearise about the hold: the integrator starts at the holding voltage R i0 (as a PI
    # that has been holding for a while), dry friction off (not linear), ideal encoder
    ctrl.state.integ[:] = RIG.resistance * X0[II] / ctrl.params.ki
    dt = 1.0 / RATE
    hf = dt / SUB
    plant = Plant(rig_variant(RIG, tau0=0.0), X0, l0z, h=hf)
    K = ref.t.size - 1
    q = np.empty((K * SUB + 1, N))
    y = np.empty(K * SUB + 1)
    q[0], y[0] = plant.X[IQ], plant.X[IY]
    for k in range(K):
        duty = ctrl.update(k * dt, plant.X[IQ] * RIG.counts_per_radian, plant.X[II])
        for j in range(SUB):
            plant.step(duty * RIG.max_voltage, hf)
            q[k * SUB + j + 1], y[k * SUB + j + 1] = plant.X[IQ], plant.X[IY]
    t = np.arange(K * SUB + 1) * hf
    dl = ref.lengths - ref.lengths[0]  # reference length change, (K+1, n)
    kp_si, ki_si = convert_gains(RIG, KP, KI, UNITS, RATE)
    r = RIG.pulley_radius

    def closed_loop(Ad, Bd, qsel, ysel):
        """Discrete PI around a ZOH-discretised plant, as controller_step does it."""
        x = np.zeros(Ad.shape[0])
        integ = np.zeros(N)
        qs, ys = [qsel(x)], [ysel(x)]
        for k in range(K):
            e = -r * qsel(x) - dl[k]  # measured minus reference length, deviations
            integ += e * dt
            u = kp_si * e + ki_si * integ
            for _ in range(SUB):
                x = Ad @ x + Bd @ u
                qs.append(qsel(x))
                ys.append(ysel(x))
        return np.array(qs), np.array(ys)

    A, B = linear_plant(RIG, STEP_POSE, ref.initial_tensions)
    Ad, Bd = zoh(A, B, hf)
    q_lin, y_lin = closed_loop(Ad, Bd, lambda x: x[6:6 + N], lambda x: x[1])
    # decoupled winch loop per cable: J q'' = N Kt i - c q', L i' = V - R i - N Ke q'
    Aw = np.zeros((3 * N, 3 * N))
    Bw = np.zeros((3 * N, N))
    for i in range(N):
        J = RIG.winch_inertia[i]
        Aw[i, N + i] = 1.0
        Aw[N + i, N + i] = -RIG.viscous_damping[i] / J
        Aw[N + i, 2 * N + i] = RIG.gear_ratio[i] * RIG.torque_constant[i] / J
        Aw[2 * N + i, N + i] = -RIG.gear_ratio[i] * RIG.back_emf_constant[i] / RIG.inductance[i]
        Aw[2 * N + i, 2 * N + i] = -RIG.resistance[i] / RIG.inductance[i]
        Bw[2 * N + i, i] = 1.0 / RIG.inductance[i]
    Awd, Bwd = zoh(Aw, Bw, hf)
    q_w, _ = closed_loop(Awd, Bwd, lambda x: x[:N], lambda x: 0.0)
    target_q = -dl[-1] / r  # winding in shortens: q = -dl / r
    return dict(t=t, q=q, y=y - STEP_POSE[1], q_lin=q_lin, y_lin=y_lin, q_w=q_w,
                target_q=target_q, A=A, B=B, kp=kp_si, ki=ki_si)


def test_step_response_matches_coupled_linear_model():
    s = step_response()
    tq = s["target_q"]
    # 1 mm on 0.4 m cords: the neglected second-order geometric terms are ~(1 mm / 0.4 m)
    # = 0.25 % of the response; 1 % of the step covers them with margin
    assert np.max(np.abs(s["q"] - s["q_lin"])) < 0.01 * np.max(np.abs(tq))
    assert np.max(np.abs(s["y"] - s["y_lin"])) < 0.01 * STEP[1]
    for i in range(N):
        ts, tl = rise_time(s["t"], s["q"][:, i], tq[i]), rise_time(s["t"], s["q_lin"][:, i],
                                                                    tq[i])
        # rise times within 2 % (the same 0.25 % nonlinearity, plus 0.1 ms interpolation of
        # a ~15 ms rise)
        assert abs(ts - tl) < 0.02 * tl, (i, ts, tl)
    # the platform (y) rings: the cable/platform modes (28-57 Hz, a few % damped) are excited
    # by the winches; the coupled model predicts the overshoot within 1 percentage point
    ov_s, ov_l = overshoot(s["y"], STEP[1]), overshoot(s["y_lin"], STEP[1])
    assert ov_s > 0.10
    assert abs(ov_s - ov_l) < 0.01
    ts, tl = rise_time(s["t"], s["y"], STEP[1]), rise_time(s["t"], s["y_lin"], STEP[1])
    assert abs(ts - tl) < 0.02 * tl


def test_step_response_winch_loop_dominates_the_cord():
    """The cords follow the decoupled winch loop: its stiffness Kp (at the pulley) is ~30 times
    the cable's k r^2, and the platform mass reflected to the pulley m r^2 is ~5 % of J. The
    platform's own response (overshoot) is not the winch loop's: that needs the coupled model.
    """
    s = step_response()
    r, J = RIG.pulley_radius, RIG.winch_inertia
    nkt_over_R = RIG.gear_ratio * RIG.torque_constant / RIG.resistance
    k_loop = s["kp"] * r * nkt_over_R  # N m per rad of pulley: V/m * m/rad * N m/V
    l0 = kin.cable_lengths(RIG, STEP_POSE)
    k_cable = RIG.stiffness / l0 * r**2
    # the justification, checked: both couplings under 10 %
    assert np.max(k_cable / k_loop) < 0.1
    assert np.max(RIG.mass * r**2 / J) < 0.1
    tq = s["target_q"]
    for i in range(N):
        ts, tw = rise_time(s["t"], s["q"][:, i], tq[i]), rise_time(s["t"], s["q_w"][:, i],
                                                                    tq[i])
        # couplings of 3-5 % shift the loop's natural frequency by a few %: 10 % on the rise
        assert abs(ts - tw) < 0.10 * tw, (i, ts, tw)
        # cord overshoot: both barely overshoot (the winch loop is critically damped by the
        # back-EMF, b = N^2 Kt Ke / R = 0.52 N m s: zeta ~ 1): within 1 percentage point
        assert abs(overshoot(s["q"][:, i], tq[i]) - overshoot(s["q_w"][:, i], tq[i])) < 0.01
    # while the platform overshoots by far more than any cord does
    assert overshoot(s["y"], STEP[1]) > 10 * max(overshoot(s["q"][:, i], tq[i]) for i in range(N))


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_winch_loop_stability_margins():
    """docs/paper-notes.md §8: the paper's gains with the reflected rotor inertia and back-EMF:
    check the sampled winch loop's margins (python-control), not hope."""
    ct = pytest.importorskip("control")
    i = 0
    J, c = RIG.winch_inertia[i], RIG.viscous_damping[i]
    nkt = RIG.gear_ratio[i] * RIG.torque_constant[i]
    nke = RIG.gear_ratio[i] * RIG.back_emf_constant[i]
    R, L, r = RIG.resistance[i], RIG.inductance[i], RIG.pulley_radius[i]
    kp, ki = (g[i] for g in convert_gains(RIG, KP, KI, UNITS, RATE))
    dt = 1.0 / RATE
    # V -> wound-in cord length r q
    P = ct.ss([[0, 1, 0], [0, -c / J, nkt / J], [0, -nke / L, -R / L]], [[0], [0], [1 / L]],
              [[r, 0, 0]], 0)
    z = ct.tf([1, 0], [1], dt)
    loop = (kp + ki * dt * z / (z - 1)) * ct.c2d(P, dt, "zoh")
    gm, pm, _, _ = ct.margin(loop)
    # the usual minimum margins: 6 dB of gain, 45 degrees of phase
    assert gm > 2.0 and pm > 45.0, (gm, pm)
    # and the full coupled model (all cables, platform) closed by the same PI is stable
    s = step_response()
    Ad, Bd = zoh(s["A"], s["B"], dt)
    m = Ad.shape[0]
    Cq = np.zeros((N, m))
    Cq[:, IQ] = np.diag(RIG.pulley_radius)
    # state (x, integ): integ' = integ - Cq x dt; u = -kp Cq x + ki integ'
    Kp, Ki = np.diag(s["kp"]), np.diag(s["ki"])
    top = np.hstack([Ad - Bd @ (Kp + Ki * dt) @ Cq, Bd @ Ki])
    bottom = np.hstack([-dt * Cq, np.eye(N)])
    poles = np.linalg.eigvals(np.vstack([top, bottom]))
    assert np.max(np.abs(poles)) < 1.0


# --------------------------------------------------------------------------------------------
# 6. refusal of infeasible motions
# --------------------------------------------------------------------------------------------

INFEASIBLE = {
    # 2000 m/s^2 on 0.1 kg: 200 N of inertia, the cables are capped at t_max = 80 N
    "acceleration-beyond-t_max": {"start": [0.30, 0.35, 0.0], "goal": [0.30, 0.25, 0.0],
                                  "v_max": 5.0, "a_max": 2000.0, "duration": 0.3},
    # the upper cords near horizontal at the top edge: holding the weight needs > t_max
    "top-edge": {"start": [0.30, 0.50, 0.0], "goal": [0.30, 0.686, 0.0],
                 "v_max": 0.1, "a_max": 0.5, "duration": 3.0},
}


def infeasible_scenario(spec):
    spec = dict(spec)
    duration = spec.pop("duration")
    return scenario_from_dict({"name": "infeasible", "duration": duration,
                               "trajectory": {"type": "trapezoid", **spec}}, rig=RIG)


@pytest.mark.parametrize("spec", list(INFEASIBLE.values()), ids=list(INFEASIBLE))
def test_infeasible_motion_is_refused_with_time_and_pose(spec):
    sc = infeasible_scenario(spec)
    # independent first failure: the reference at the control rate, gravity + inertia
    t = np.arange(int(math.floor(sc.duration * sc.rate + 1e-9)) + 1) / sc.rate
    s = sc.trajectory.evaluate(t)
    w = np.column_stack([-RIG.mass * s.acceleration[:, 0],
                         -RIG.mass * s.acceleration[:, 1] - RIG.mass * GRAVITY,
                         -RIG.inertia * s.acceleration[:, 2]])
    ev = evaluate_poses(RIG, s.pose, w)
    k = ev.first_failure
    assert k is not None  # precondition: the case is infeasible
    with pytest.raises(InfeasibleMotionError) as info:
        cs.simulate(sc)
    err = info.value
    # same sample grid: the time is exact to rounding of k / rate
    assert err.time == pytest.approx(t[k], abs=1e-12)
    assert np.allclose(err.pose, s.pose[k], rtol=0, atol=1e-12)
    assert err.reason
    forced = cs.simulate(sc, force=True)
    assert forced.status == "forced"
    assert forced.metrics["status"] == "forced"
    assert forced.feasibility["ok"] is False


# --------------------------------------------------------------------------------------------
# 7. divergence of a too-long plant step, predicted from the linearised plant
# --------------------------------------------------------------------------------------------


def critical_step_along(sc, samples=30):
    """RK4 critical step of the linearised plant along the scenario's path (min, max)."""
    t = np.linspace(0.0, sc.trajectory.duration, samples)
    poses = sc.trajectory.evaluate(t).pose
    hs = []
    for p in poses:
        T0 = distribute(sc.rig, p, t_min=[sc.pretension] * sc.rig.n).tensions
        hs.append(rk4_critical_step(np.linalg.eigvals(linear_plant(sc.rig, p, T0)[0])))
    return min(hs), max(hs)


def assert_diverges(sc):
    with pytest.raises(SimulationDiverged) as info:
        cs.simulate(sc)
    err = info.value
    assert 0.0 <= err.time <= sc.duration
    # the message names the time, as the time attribute has it
    assert f"t = {err.time:.4f} s" in str(err)
    return err


def test_divergence_stiff_cables():
    """EA = 1e6 N (a steel wire): cable modes near 6000-20000 rad/s. RK4 is then stable only
    below ~0.14 ms; the scenario's 1 ms step diverges, 0.1 ms runs."""
    stiff = rig_with(cables__stiffness=1e6)
    sc = scenario_from_dict(load_scenario("paper-sim").to_dict(), rig=stiff)
    h_min, h_max = critical_step_along(sc)
    assert sc.step > 2 * h_max  # precondition: the scenario's step is past the limit
    assert_diverges(sc)
    # below the limit everywhere on the path (margin 1.2 for the controller's contribution
    # and the finite sampling of the path)
    ok = sc.with_(step=1e-4)
    assert ok.step < h_min / 1.2
    res = cs.simulate(ok)
    assert res.status == "ok"


def test_divergence_motor_electrics_limit_predicted():
    """The paper rig's fastest mode is electro-mechanical (L/R with the back-EMF coupling,
    ~ -800 +- 190j 1/s), the same at every pose: RK4's limit is ~3.4 ms. With one plant step
    per control period (rate = 1 / step), 10 % above the limit diverges, 10 % below runs."""
    base = load_scenario("paper-sim")
    h_min, h_max = critical_step_along(base, samples=5)
    # the limit does not depend on the pose (cable modes are far slower): within 1 %
    assert h_max < 1.01 * h_min
    above = 1.1 * h_max
    assert_diverges(base.with_(step=above, rate=1.0 / above))
    below = 0.9 * h_min
    res = cs.simulate(base.with_(step=below, rate=1.0 / below))
    assert res.status == "ok"


def test_plant_step_is_never_longer_than_requested():
    """A step that does not divide the control period is rounded down, never up: 3.4 ms at
    200 Hz (below the 3.43 ms limit) must run, with two 2.5 ms steps per period (rounding to
    the nearest count of steps would take one 5 ms step, which diverges)."""
    sc = load_scenario("paper-test1")
    h_min, _ = critical_step_along(sc, samples=3)
    step = 0.99 * h_min
    assert 1.0 / sc.rate / step < 1.5  # precondition: nearest rounding would give one step
    res = cs.simulate(sc.with_(step=step))
    assert res.status == "ok"


# --------------------------------------------------------------------------------------------
# 8. the tension-held redundant cable
# --------------------------------------------------------------------------------------------

# The tension mode once failed this at 0.5 N (13 slack events): it cancelled the back-EMF with
# a speed from encoder differences a period late, removing the winch's electrical damping, and
# its dry-friction feed-forward flipped by 2 tau0 (8 N of cord tension) at each reversal of the
# planned pulley speed. Now the back-EMF is fed forward from the planned speed and the friction
# feed-forward ramps over 2 mm/s. With the calibrated dry friction (1.08 N m) the default set
# point is 1 N (control.DEFAULT_TENSION_SET; 0.5 N slackens at stops, where the static friction
# is indeterminate within +-tau0); both set points below must hold.


@pytest.mark.parametrize(
    "tension_set",
    [1.0, 2.0],
    ids=["tension_set=1N(default)", "tension_set=2N"],
)
def test_tension_held_cable_avoids_slack(tension_set):
    pi = run("paper-test1")
    sc = load_scenario("paper-test1").with_(controller="pi+ff+tension", tension_set=tension_set)
    res = cs.simulate(sc)
    ref = plan(sc.rig, sc.trajectory, sc.rate, duration=sc.duration, controller=sc.controller,
               tension_set=sc.tension_set, pretension=sc.pretension)
    held = np.flatnonzero(ref.mode.any(axis=0))
    assert held.size > 0  # precondition: some cable is tension-controlled
    ev_pi = sum(v["events"] for v in pi.metrics["slack"].values())
    ev = sum(v["events"] for v in res.metrics["slack"].values())
    assert ev_pi > 0  # precondition: the PI does slacken a cable on this motion
    assert ev < ev_pi
    for i in held:
        assert res.metrics["slack"][f"cable{i + 1}"]["events"] == 0
    # the platform tracks no worse than with the paper's PI (what the held cable is for: not
    # fighting the others). Cord-length errors are not compared: the position-held cords carry
    # the internal force of the set tension (up to ~27 N on cord 1 here), and their stretch
    # is compensated from the planned, not the actual, tensions
    for k in ("x", "y", "theta"):
        assert res.metrics["rms_error"][k] <= pi.metrics["rms_error"][k], k
