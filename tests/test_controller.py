"""The cord controller (``cablescaffold.control.controller``): its law, checked by hand.

The paper's PI in the experiment's units (Kp = 0.9 PWM levels per encoder count, Ki = 0.01 per
count and control period, 200 Hz, 8-bit PWM) fed a constant length error must give exactly
``rint(Kp E + Ki E (k + 1))`` levels at period ``k`` (E the error in counts) until it
saturates; saturation, anti-windup, quantisation, the sign convention, the gain units, reset,
the tension-held cord's current loop and the bumpless return from it are each checked against
the arithmetic they must do. The duties are compared as PWM levels: integers, so equality is
exact except where the float arithmetic lands within rounding of a half level (avoided here by
the choice of the errors).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cablescaffold.control import MODE_TENSION, CordController, convert_gains, plan
from cablescaffold.model.rig import load_rig
from cablescaffold.trajectory import trapezoid

RIG = load_rig("paper")
N = RIG.n
RATE, KP, KI, UNITS = 200.0, 0.9, 0.01, "pwm/count"  # paper-test1's gains
LEVELS = float(RIG.pwm_resolution[0])
POSE = (0.30, 0.35, 0.0)


def hold_reference(duration=2.0, rate=RATE):
    """A plan that holds POSE (constant reference lengths)."""
    return plan(RIG, trapezoid(POSE, POSE, 0.05, 0.1), rate, duration=duration)


def counts_for_error(error_counts):
    """Encoder counts that make each cable ``error_counts`` counts too long (positive: the
    cable is longer than its reference, so fewer counts have been wound in)."""
    return -np.asarray(error_counts, float)


def run(ctrl, counts, periods, currents=None, start=0):
    cur = np.zeros(N) if currents is None else currents
    return np.array([ctrl.update((start + k) / ctrl.rate, counts, cur) for k in range(periods)])


def test_pi_law_in_pwm_levels_per_count():
    E = np.array([7.0, -3.0, 11.0, 0.0])  # counts of error, none near a half-level tie
    ctrl = CordController(RIG, hold_reference(), RATE, KP, KI, UNITS)
    duty = run(ctrl, counts_for_error(E), 50)
    k = np.arange(50)[:, None]
    expected = np.rint(KP * E + KI * E * (k + 1))
    np.testing.assert_array_equal(duty * LEVELS, expected)
    # positive error (cable too long) winds in: positive duty
    assert np.all(duty[:, 0] > 0) and np.all(duty[:, 1] < 0) and np.all(duty[:, 3] == 0)


def test_duty_is_quantised_to_pwm_levels_or_not_at_all():
    E = np.array([7.3, -2.2, 0.6, 4.45])
    q = run(CordController(RIG, hold_reference(), RATE, KP, KI, UNITS), counts_for_error(E), 5)
    np.testing.assert_array_equal(q * LEVELS, np.rint(q * LEVELS))
    free = run(CordController(RIG, hold_reference(), RATE, KP, KI, UNITS, pwm_levels=0),
               counts_for_error(E), 5)
    k = np.arange(5)[:, None]
    # unquantised: the law itself, to the rounding of the unit conversion (1e-12 levels)
    np.testing.assert_allclose(free * LEVELS, KP * E + KI * E * (k + 1), rtol=0, atol=1e-9)


def test_saturation_and_conditional_integration():
    """Driven into saturation the duty stays at +-1 and the integrator stops: when the error
    reverses, the duty leaves saturation at once (no wind-up to unwind)."""
    big = np.array([400.0, -400.0, 400.0, -400.0])  # 0.9 * 400 = 360 levels > 255
    ctrl = CordController(RIG, hold_reference(), RATE, KP, KI, UNITS)
    duty = run(ctrl, counts_for_error(big), 100)
    np.testing.assert_array_equal(duty, np.tile([1.0, -1.0, 1.0, -1.0], (100, 1)))
    # the trial output already saturates at the first period, so nothing was integrated
    np.testing.assert_array_equal(ctrl.state.integ, 0.0)
    small = np.array([-5.0, 5.0, -5.0, 5.0])
    back = run(ctrl, counts_for_error(small), 1, start=100)[0]
    np.testing.assert_array_equal(back * LEVELS, np.rint(KP * small + KI * small))


def test_gain_units_are_one_law():
    """The same gains in V/m (converted by hand from PWM levels per count) give the same
    duties: kp_V/m = kp_pwm * cpm * vmax / levels, ki likewise times the rate."""
    per_m = RIG.counts_per_meter * RIG.max_voltage / RIG.pwm_resolution
    kp_si, ki_si = convert_gains(RIG, KP, KI, UNITS, RATE)
    np.testing.assert_allclose(kp_si, KP * per_m, rtol=1e-15)
    np.testing.assert_allclose(ki_si, KI * per_m * RATE, rtol=1e-15)
    E = counts_for_error([7.0, -3.0, 11.0, 2.0])
    a = run(CordController(RIG, hold_reference(), RATE, KP, KI, UNITS), E, 30)
    b = run(CordController(RIG, hold_reference(), RATE, float(kp_si[0]), float(ki_si[0]),
                           "V/m"), E, 30)
    np.testing.assert_array_equal(a, b)


def test_reset_restarts_the_same_sequence():
    ctrl = CordController(RIG, hold_reference(), RATE, KP, KI, UNITS)
    E = counts_for_error([7.0, -3.0, 11.0, 2.0])
    first = run(ctrl, E, 20)
    assert np.any(ctrl.state.integ != 0)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.state.integ, 0.0)
    np.testing.assert_array_equal(run(ctrl, E, 20), first)


def tension_reference(i_set=0.5, cable=3, switch_back=None):
    """Hold POSE with ``cable`` current-controlled at ``i_set`` A (up to sample
    ``switch_back``, then position-controlled again)."""
    ref = hold_reference(1.0, 1000.0)
    mode = np.zeros_like(ref.mode)
    mode[:switch_back, cable] = MODE_TENSION
    current = np.zeros(ref.lengths.shape)
    current[:, cable] = i_set
    return replace(ref, mode=mode, current_ff=current)


def test_tension_mode_is_a_current_loop():
    """The tension-held cord's motor runs a PI on its current: at the set point and at rest
    its voltage is R i_set (the steady state); off the set point it pushes towards it."""
    i_set, cable = 0.5, 3
    ctrl = CordController(RIG, tension_reference(i_set, cable), 1000.0, 2000.0, 500.0,
                          "N*m/m", pwm_levels=0)
    vmax = float(RIG.max_voltage[cable])
    R = float(RIG.resistance[cable])
    at_set = np.zeros(N)
    at_set[cable] = i_set
    d = run(ctrl, np.zeros(N), 10, currents=at_set)
    # 'unquantised' is 1e12 PWM levels: half a level of vmax is the tolerance
    np.testing.assert_allclose(d[:, cable] * vmax, R * i_set, rtol=0, atol=vmax * 0.5e-12)
    low = at_set.copy()
    low[cable] = 0.2  # measured below the set point: more voltage, and growing (integral)
    d = run(ctrl, np.zeros(N), 3, currents=low, start=10)
    assert d[0, cable] * vmax > R * i_set and d[2, cable] > d[0, cable]


def test_return_from_tension_mode_is_bumpless():
    """Leaving the current loop, the length PI starts from the voltage the current loop last
    applied (its integrator is preset), so the duty does not jump."""
    i_set, cable, k_back = 0.5, 3, 20
    ctrl = CordController(RIG, tension_reference(i_set, cable, k_back), 1000.0, 2000.0, 500.0,
                          "N*m/m", pwm_levels=0)
    cur = np.zeros(N)
    cur[cable] = i_set
    counts = counts_for_error([0.0, 0.0, 0.0, 3.0])  # some length error on the held cord
    d = run(ctrl, counts, k_back + 1, currents=cur)
    last_tension, first_position = d[k_back - 1, cable], d[k_back, cable]
    # one period of the length PI apart: at most Ki e dt of change
    kp_si, ki_si = convert_gains(RIG, 2000.0, 500.0, "N*m/m", 1000.0)
    e = 3.0 / RIG.counts_per_meter[cable]
    step = (ki_si[cable] * e / 1000.0) / RIG.max_voltage[cable]
    assert abs(first_position - last_tension) <= step * (1 + 1e-9)


@pytest.mark.parametrize("k", [0, 399, 400, 10_000], ids=["first", "last", "after", "far"])
def test_after_the_plan_the_last_row_is_held(k):
    ref = hold_reference(2.0)  # 401 samples at 200 Hz
    ctrl = CordController(RIG, ref, RATE, KP, KI, UNITS)
    ctrl.update(k / RATE, np.zeros(N), np.zeros(N))  # no IndexError past the end
    assert ctrl.state.duty.shape == (N,)
