"""The passive platform-and-cables dynamics against an independent engine, MuJoCo.

MuJoCo model (:func:`cablescaffold.sim.mjcf.mjcf`): a planar body (slide x, slide y, hinge z;
gravity (0, -9.81, 0), so y is up as in our frame), mass and I_zz of the paper platform, four
spatial tendons from the frame anchors to the platform corners with stiffness EA / l0 and
``springlength="0 l0"`` (MuJoCo's dead band: force k (L - l0) for L > l0, none below: a
tension-only cord). Tendon damping is zero because MuJoCo's would act on slack tendons too,
ours does not: so our c_A = 0. Our
winches are locked (J = 1e9, tau0 = 0) so l0 stays the unstretched length of our model.
Both integrate with RK4 at 0.1 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from cablescaffold.model import kinematics as kin
from cablescaffold.model.rig import load_rig
from cablescaffold.model.statics import tensions as distribute
from cablescaffold.packs import STATE
from cablescaffold.sim import plant as dy
from cablescaffold.sim.integrator import Plant
from cablescaffold.sim.mjcf import mjcf

from .physics import rig_variant

mujoco = pytest.importorskip("mujoco")

RIG = load_rig("paper")
N = RIG.n
POSE = STATE.slice("pose", N)
H = 1e-4  # s, both engines
LOG = 10  # steps between logged samples (1 ms)
DURATION = 1.0


CASES = {
    # from a 0.3 N pretension: cords slacken and re-tension during the run
    "centre-with-slack": ((0.30, 0.35, 0.0), 0.3, (0.003, -0.002, 0.02)),
    "left-tilted": ((0.15, 0.40, 0.05), 0.5, (-0.002, 0.003, -0.015)),
    # all taut throughout
    "right-taut": ((0.45, 0.25, 0.0), 3.0, (0.001, 0.0005, 0.005)),
}


@pytest.mark.parametrize("pose, t_min, dp", list(CASES.values()), ids=list(CASES))
def test_passive_dynamics_agree_with_mujoco(pose, t_min, dp):
    res = distribute(RIG, pose, t_min=[t_min] * N)
    assert bool(res.feasible)
    X0, l0 = dy.initial_state(RIG, pose, res.tensions)
    X0[POSE] += dp

    model = mujoco.MjModel.from_xml_string(mjcf(RIG, l0, H))
    data = mujoco.MjData(model)
    data.qpos[:] = X0[POSE]
    mujoco.mj_forward(model, data)
    # same geometry: MuJoCo's tendon lengths are our cable lengths (rounding of a sqrt)
    assert np.max(np.abs(data.ten_length - kin.cable_lengths(RIG, X0[POSE]))) < 1e-12

    plant = Plant(rig_variant(RIG, cA=0.0, J=1e9, tau0=0.0), X0, l0, h=H)
    # holds the initial currents (irrelevant at J = 1e9)
    V = RIG.resistance * X0[STATE.slice("current", N)]
    # same forces at the same state: MuJoCo's passive generalised force (tendon springs only)
    # is W T for our coordinates (x, y, theta); to rounding of k (L - l0), ~1e-13 N
    T0 = np.empty(N)
    dX = np.empty_like(plant.X)
    dy.derivative(plant.X, V, plant.params, dX, T0)
    W = kin.structure_matrix(RIG, X0[POSE])
    assert np.max(np.abs(data.qfrc_passive - W @ T0)) < 1e-9

    K = int(round(DURATION / (H * LOG)))
    ours = np.empty((K + 1, 3))
    theirs = np.empty((K + 1, 3))
    q = np.empty((K + 1, N))
    Tmin = np.inf
    ours[0], theirs[0], q[0] = X0[POSE], data.qpos, X0[STATE.slice("q", N)]
    for k in range(K):
        plant.step(V, H * LOG)
        mujoco.mj_step(model, data, nstep=LOG)
        ours[k + 1], theirs[k + 1] = plant.X[POSE], data.qpos
        q[k + 1] = plant.X[STATE.slice("q", N)]
        Tmin = min(Tmin, float(np.min(plant.tensions)))
    if t_min < 1.0:  # the slack cases do exercise the one-sided cord in both engines
        assert Tmin == 0.0
    else:
        assert Tmin > 0.0
    # our winches stay put: T r / J * t^2 / 2 < 5 N * 0.025 m / 1e9 * 0.5 s^2 ~ 1e-10 rad,
    # i.e. l0 changes by < 3e-12 m (invisible next to the tolerances below)
    assert np.max(np.abs(q)) < 1e-9
    # the platform really moves (the comparison is not of two resting bodies): mm and 10 mrad
    assert np.max(np.abs(ours[:, :2] - np.asarray(pose)[:2])) > 1e-3
    diff = np.max(np.abs(ours - theirs), axis=0)
    # Same equations, same integrator and step: the two differ by rounding, amplified at the
    # slack/taut kinks (observed ~1e-9 m). 1e-6 m is 100 times tighter than the brief's
    # 1e-4 m and still three orders above what is seen; the angle tolerance is the same
    # displacement at the platform's half length b/2 = 0.079 m.
    assert diff[0] < 1e-6 and diff[1] < 1e-6, diff
    assert diff[2] < 1e-6 / (RIG.platform_width / 2), diff
