"""The plant with sagging cables: it holds the statics' equilibrium, obeys Newton's law with
the catenaries' end forces, stops cleanly when a cable has no solution, and the closed loop
tracks a building-scale motion with sag-aware references."""

from __future__ import annotations

import numpy as np
import pytest

import cablescaffold as cs
from cablescaffold.errors import CableSolveError, ScenarioError
from cablescaffold.model.equilibrium import cable_states, solve_inverse
from cablescaffold.model.rig import GRAVITY, load_rig
from cablescaffold.model.statics import resting_tensions
from cablescaffold.model.winch import winch_params
from cablescaffold.packs import STATE
from cablescaffold.sim.integrator import Plant
from cablescaffold.sim.plant import initial_state
from cablescaffold.sim.scenario import load_scenario

FACADE = load_rig("facade")


def _holding_plant(pose, rig=FACADE, h=1e-3):
    T = resting_tensions(rig, pose, 800.0)
    X0, l0z = initial_state(rig, pose, T)
    plant = Plant(rig, X0, l0z, h=h)
    w = winch_params(rig)
    # the voltages that hold the initial currents at rest (R i), no back-EMF
    V = w.R * X0[STATE.slice("current", rig.n)]
    return plant, V, T, l0z


def test_plant_holds_the_sag_aware_equilibrium():
    """At rest with the holding voltages the platform stays where the statics put it: the
    catenaries' end forces balance its weight (the start is exact to the fixed point's 1e-13)
    and the winches' torques balance the ropes' tensions at the drums."""
    pose = np.array([5.0, 6.0, 0.0])
    plant, V, T, _ = _holding_plant(pose)
    for _ in range(200):
        plant.step(V, 0.01)
    # 2 s: the dry friction holds the drums, nothing moves by more than a micrometre
    np.testing.assert_allclose(plant.X[:3], pose, atol=1e-6)
    np.testing.assert_allclose(plant.tensions, T, rtol=1e-6)


def test_newtons_law_with_the_catenaries():
    """A free swing (winches held by their current, platform pushed sideways): the platform's
    acceleration, by central differences of its simulated velocity, equals the catenaries'
    end forces at the logged state plus its weight, over its mass (RK4 at 0.25 ms: the
    difference quotient's error (h w)^2 / 6 with the fastest mode near w = 120 rad/s is
    1.5e-4 of the oscillating force, about 200 N, so 0.03 N, below the 2e-5 of the largest
    force, 0.09 N, allowed). The ropes'
    damping is off: the forces are then the static catenaries' of the logged lengths."""
    pose = np.array([6.0, 7.0, 0.0])
    rig = FACADE.with_(damping=0.0)  # the ropes' elastic end forces alone
    h = 2.5e-4
    plant, V, _, l0z = _holding_plant(pose, rig, h)
    plant.X[STATE.slice("velocity", 4)] = [0.05, -0.02, 0.01]
    xs = []
    for _ in range(1600):
        xs.append(plant.X.copy())
        plant.step(V, h)
    X = np.array(xs)
    S = STATE.view(X, 4)
    l0 = l0z - rig.pulley_radius * S.q
    k = np.arange(1, len(X) - 1)
    pose_k = np.stack([S.x, S.y, S.theta], -1)[k]
    states = cable_states(rig, pose_k, l0[k])
    vel = np.stack([S.vx, S.vy, S.omega], -1)
    acc = (vel[k + 1] - vel[k - 1]) / (2 * h)
    f = states.force_platform.sum(-2)
    np.testing.assert_allclose(FACADE.mass * acc[:, 0], f[:, 0], atol=2e-5 * np.abs(f).max())
    np.testing.assert_allclose(FACADE.mass * acc[:, 1], f[:, 1] - FACADE.mass * GRAVITY,
                               atol=2e-5 * np.abs(f).max())


def test_a_failed_cable_solve_stops_the_plant_naming_the_cable_and_time():
    plant, V, _, _ = _holding_plant(np.array([6.0, 6.0, 0.0]))
    plant.step(V, 0.01)
    plant.params.fail[2] = 1  # as the kernel records a solve with no answer
    with pytest.raises(CableSolveError, match=r"cable 3: no catenary .* t = 0\.0200 s") as e:
        plant.step(V, 0.01)
    assert e.value.cable == 3 and e.value.time == pytest.approx(0.02)


def test_the_closed_loop_reports_a_failed_solve():
    """The compiled loop returns status 3 in the period after a failed solve."""
    from cablescaffold.sim.loop import closed_loop

    sc = load_scenario("facade-lift").with_(duration=0.1)
    from cablescaffold.control import CordController, plan
    from cablescaffold.sim.plant import plant_params
    from cablescaffold.sim.sensors import sensor_params

    ref = plan(sc.rig, sc.trajectory, sc.rate, duration=sc.duration, controller=sc.controller,
               tension_set=sc.tension_set, pretension=sc.pretension)
    ctrl = CordController(sc.rig, ref, sc.rate, sc.kp, sc.ki, sc.gain_units)
    X, l0z = initial_state(sc.rig, ref.pose[0], ref.initial_tensions)
    P = plant_params(sc.rig, l0z)
    P.fail[1] = 1
    K = ref.t.size - 1
    n, m = 4, X.size
    logs = [np.empty((m, K + 1)), np.empty((n, K + 1)), np.zeros((n, K + 1)),
            np.empty((n, K + 1))]
    code, k = closed_loop(X, P, sensor_params(sc.rig, sc.encoder, 0.0), ctrl.params,
                          ctrl.tables, ctrl.state, K, 4, 1e-3, np.zeros((1, n)), *logs)
    assert (code, k) == (3, 0)


@pytest.fixture(scope="module")
def lift():
    return cs.simulate("facade-lift")


def test_facade_lift_tracks_with_sag(lift):
    """facade-lift (11.8 m up at 0.25 m/s): with the sag-aware plan the platform follows its
    reference to within a millimetre, the lower ropes never slacken, and the logged
    catenaries' tensions stay within the ropes' working load."""
    m = lift.metrics
    assert m["status"] == "ok"
    assert max(m["max_error"]["x"], m["max_error"]["y"]) < 1e-3
    assert all(v["events"] == 0 for v in m["slack"].values())
    top = np.maximum(lift.cables.tension_anchor, lift.tensions)
    assert top.max() < FACADE.working_load.min()
    # the drums' tensions differ from the platform's by the ropes' weight over their rise
    assert np.all(lift.cables.tension_anchor[:, :2] > lift.tensions[:, :2])
    assert np.all(lift.cables.tension_anchor[:, 2:] < lift.tensions[:, 2:])


def test_sagging_rig_plan_differs_from_the_straight_one():
    """The encoders follow the sag-aware unstrained lengths: planning the same motion with
    the straight model gives other lengths (by the sag's arc excess and stretch, millimetres
    on the facade)."""
    sc = load_scenario("facade-lift")
    from cablescaffold.control import plan

    sag = plan(sc.rig, sc.trajectory, sc.rate, controller="pi+ff", tension_set=800.0,
               pretension=800.0)
    straight_rig = sc.rig.with_(cable_model="straight")
    flat = plan(straight_rig, sc.trajectory, sc.rate, controller="pi+ff", tension_set=800.0,
                pretension=800.0)
    d = np.abs((sag.encoder_lengths - sag.encoder_lengths[0])
               - (flat.encoder_lengths - flat.encoder_lengths[0]))
    assert 1e-4 < d.max() < 0.05
    eq = solve_inverse(sc.rig, sag.pose[-1], t_min=800.0)
    assert bool(eq.statics.feasible)


def test_onboard_move_is_refused_for_a_sagging_rig():
    with pytest.raises(ScenarioError, match="straight-cable lengths.*sagging"):
        load_scenario("facade-lift").with_(controller="firmware", reference="onboard")


def test_the_straight_specialisation_is_the_same_arithmetic():
    """The plant's right-hand side and the closed loop are compiled twice from one source:
    for any cable model, and for straight cables alone (the catenary's branch compiled out,
    for the paper rig's speed). On a straight rig both give the same numbers, bit for bit."""
    from cablescaffold.packs import STATE
    from cablescaffold.sim import loop
    from cablescaffold.sim.plant import derivative, derivative_straight, plant_params

    rig = load_rig("paper")
    X, l0z = initial_state(rig, [0.2, 0.3, 0.05], resting_tensions(rig, [0.2, 0.3, 0.05], 0.5))
    X[3:6] = [0.01, -0.02, 0.1]
    P = plant_params(rig, l0z)
    V = np.array([3.0, -2.0, 1.0, 0.5])
    a, b = np.empty_like(X), np.empty_like(X)
    Ta, Tb = np.empty(4), np.empty(4)
    derivative(X, V, P, a, Ta)
    derivative_straight(X, V, P, b, Tb)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(Ta, Tb)
    sc = load_scenario("paper-test1").with_(duration=1.0)
    res = cs.simulate(sc)
    key = (STATE.size(4), False)
    original = loop._RUNS[key]
    loop._RUNS[key] = loop.run_for(STATE.size(4), True)  # the general loop, on paper
    try:
        again = cs.simulate(sc)
    finally:
        loop._RUNS[key] = original
    np.testing.assert_array_equal(res.pose, again.pose)
    np.testing.assert_array_equal(res.tensions, again.tensions)
