"""The fast paths of issue 4 give the same numbers as the plain formulas they replace.

Compiled batch kinematics against the numpy array functions, the split Runge-Kutta step and
the tuple-argument controller against their public forms, the metrics' compiled reductions
against numpy's, the moving mean against a convolution. Exact equality where the operations
are the same (no tolerance), a rounding-level tolerance where the algorithm differs (the
order of a sum).
"""

from __future__ import annotations

import numpy as np
import pytest

from cablescaffold import control, kinematics, sim
from cablescaffold.model.rig import load_rig
from cablescaffold.packs import STATE
from cablescaffold.sim import integrator, loop, metrics
from cablescaffold.sim import plant as dynamics
from cablescaffold.sim.scenario import load_scenario

RIG = load_rig("paper")


def _poses(rng, shape):
    return np.stack([rng.uniform(0.12, 0.48, shape), rng.uniform(0.1, 0.6, shape),
                     rng.uniform(-0.6, 0.6, shape)], -1)


@pytest.mark.parametrize("shape", [(), (7,), (300,), (4, 5)])
def test_lengths_and_rates_equal_the_array_functions(shape):
    rng = np.random.default_rng(1)
    p, v = _poses(rng, shape), rng.normal(0.0, 0.1, (*shape, 3))
    L, Ld = kinematics.lengths_and_rates(RIG, p, v)
    assert L.shape == Ld.shape == (*shape, RIG.n)
    np.testing.assert_array_equal(L, kinematics.cable_lengths(RIG, p))
    # the rates: the plant's expression -u . (v + omega x R c), two roundings from the array
    # function's (d . dd) / l; rates are O(0.1 m/s), so 1e-15 m/s is a few ulps
    np.testing.assert_allclose(Ld, kinematics.length_rates(RIG, p, v), rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(kinematics.lengths_and_rates(RIG, p), L)
    ro = p.copy()
    ro.flags.writeable = False  # e.g. a trajectory sample
    np.testing.assert_array_equal(kinematics.lengths_and_rates(RIG, ro), L)


def test_platform_corners_equal_the_stacked_formula():
    p = _poses(np.random.default_rng(2), (50,))
    hb, ha = RIG.platform_width / 2, RIG.platform_height / 2
    local = np.array([[-hb, -ha], [hb, -ha], [hb, ha], [-hb, ha]])
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    ox = c * local[:, 0] - s * local[:, 1]
    oy = s * local[:, 0] + c * local[:, 1]
    plain = np.stack([p[:, 0, None] + ox, p[:, 1, None] + oy], -1)
    np.testing.assert_array_equal(kinematics.platform_corners(RIG, p), plain)


def test_derivative_then_rk4_finish_is_rk4_step():
    sc = load_scenario("paper-sim")
    ref = control.plan(RIG, sc.trajectory, sc.rate, duration=0.1)
    X0, l0 = dynamics.initial_state(RIG, ref.pose[0], ref.initial_tensions)
    X0[STATE.slice("velocity", RIG.n)] = (0.01, -0.02, 0.05)
    X0[STATE.slice("qd", RIG.n)] = (0.3, -0.2, 0.0, 1e-4)  # slipping and sticking winches
    P = dynamics.plant_params(RIG, l0)
    V = np.array([2.0, -1.0, 0.5, 0.0])
    work = [np.empty(X0.size) for _ in range(5)]
    a, b = X0.copy(), X0.copy()
    Ta, Tb = np.empty(RIG.n), np.empty(RIG.n)
    for _ in range(20):
        integrator.rk4_step(a, V, 1e-3, P, *work, Ta)
        dynamics.derivative(b, V, P, work[0], Tb)
        integrator.rk4_finish(b, V, 1e-3, P, *work, Tb)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(Ta, Tb)


@pytest.mark.parametrize("controller", ["pi", "pi+ff+tension"])
def test_compiled_loop_is_the_python_objects(controller):
    """The compiled closed loop and the objects a virtual rig would drive (``Plant``,
    ``CordController``, the sensors read by hand) are one model: stepped from Python period by
    period, they give the simulation's logs bit for bit (same kernels, same arithmetic)."""
    sc = load_scenario("paper-test1").with_(duration=0.5, controller=controller)
    res = sim.simulate(sc)
    ref = control.plan(RIG, sc.trajectory, sc.rate, duration=sc.duration,
                       controller=controller, tension_set=sc.tension_set,
                       pretension=sc.pretension)
    ctrl = control.CordController(RIG, ref, sc.rate, sc.kp, sc.ki, sc.gain_units)
    X0, l0 = dynamics.initial_state(RIG, ref.pose[0], ref.initial_tensions)
    plant = integrator.Plant(RIG, X0, l0, h=sc.step)
    dt = 1.0 / sc.rate
    n = RIG.n
    for k in range(ref.t.size - 1):
        S = STATE.view(plant.X, n)
        counts = np.floor(S.q * RIG.counts_per_radian)  # quantised encoder
        np.testing.assert_array_equal(counts, res.counts[k])
        np.testing.assert_array_equal(plant.X, np.concatenate(
            [res.pose[k], res.velocity[k], res.q[k], res.qd[k], res.current[k]]))
        duty = ctrl.update(k * dt, counts, S.current.copy())
        np.testing.assert_array_equal(duty, res.duty[k])
        plant.step(duty * RIG.max_voltage, dt)


def test_one_compiled_loop_serves_every_controller():
    """Every controller's plan hands the compiled loop tables of the same types, so one
    compilation of the loop serves them all (a strided or read-only table would be another
    signature, seconds of compilation)."""
    sc = load_scenario("paper-test1").with_(duration=0.3)
    sim.simulate(sc)
    before = set(loop._run_4.signatures)
    for c in control.CONTROLLERS:
        sim.simulate(sc.with_(controller=c))
        sim.simulate(load_scenario("paper-sim").with_(duration=0.3, controller=c))
    assert set(loop._run_4.signatures) == before


# The compiled reductions sum in order, numpy pairwise: the two agree to a few roundings of
# the sum (T * 2**-53 relative at worst; 1e-12 covers T up to 4.5e4 with room).
RTOL_SUM = 1e-12


def test_row_stats_are_numpys():
    rng = np.random.default_rng(4)
    a = rng.normal(0.0, 1e-3, (5, 11801))
    b = rng.normal(0.0, 1e-3, (5, 11801))
    rms, amax, last = metrics._stats(a, b)
    e = a - b
    np.testing.assert_allclose(rms, np.sqrt(np.mean(e**2, axis=1)), rtol=RTOL_SUM)
    np.testing.assert_array_equal(amax, np.max(np.abs(e), axis=1))
    np.testing.assert_array_equal(last, e[:, -1])
    rms, amax, _ = metrics._stats(a)
    np.testing.assert_allclose(rms, np.sqrt(np.mean(a**2, axis=1)), rtol=RTOL_SUM)
    a[2, 7] = np.nan
    assert np.isnan(metrics._stats(a)[1][2])


@pytest.mark.parametrize("w", [2, 5, 40, 200])
def test_moving_mean_matches_a_convolution(w):
    rng = np.random.default_rng(5)
    x = 0.2 + rng.normal(0.0, 0.01, (3001, 3))  # (T, n), as motor currents
    pad = np.pad(x, ((w // 2, w - 1 - w // 2), (0, 0)), mode="edge")
    conv = np.stack([np.convolve(pad[:, i], np.ones(w) / w, mode="valid")
                     for i in range(x.shape[1])], -1)
    got = metrics._moving_mean(x, w)
    assert got.shape == x.shape
    np.testing.assert_allclose(got, conv, rtol=0, atol=1e-15)


def test_metrics_are_the_plain_numpy_figures():
    res = sim.simulate(load_scenario("paper-sim").with_(duration=1.0))
    m = res.metrics
    e_l = res.lengths - res.lengths_ref
    e_p = res.pose - res.pose_ref
    close = pytest.approx
    for i in range(res.n):
        assert m["rms_error"][f"l{i + 1}"] == close(np.sqrt(np.mean(e_l[:, i] ** 2)),
                                                    rel=RTOL_SUM)
        assert m["max_error"][f"l{i + 1}"] == float(np.max(np.abs(e_l[:, i])))
        assert m["current"]["rms"][f"i{i + 1}"] == close(
            np.sqrt(np.mean(res.current[:, i] ** 2)), rel=RTOL_SUM)
        assert m["tension"]["min"][f"t{i + 1}"] == float(np.min(res.tensions[:, i]))
    for j, k in enumerate(("x", "y", "theta")):
        assert m["rms_error"][k] == close(np.sqrt(np.mean(e_p[:, j] ** 2)), rel=RTOL_SUM)
        assert m["final_error"][k] == float(e_p[-1, j])
    ptot = np.sum(res.power_mech, -1)
    assert m["power"]["rms_mech_total"] == close(np.sqrt(np.mean(ptot**2)), rel=RTOL_SUM)
    assert m["power"]["energy_elec"] == float(np.sum(np.sum(res.power_elec, -1)) * 0.001)
