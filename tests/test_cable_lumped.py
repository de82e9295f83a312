"""An independent check of the elastic catenary: a lumped-mass cable integrated by MuJoCo.

The cable is N point masses on N tension-only springs (MuJoCo spatial tendons with
``springlength="0 L0/N"``) between two fixed points, each mass on two slide joints with a light
damping so that the chain settles. Nothing of the project's plant or kernels is in it. Its
settled end force at B (the last spring's pull plus the half segment's weight the support
carries) must approach the catenary kernel's, and the difference must fall as N grows: the
lumped chain is a second-order discretisation of the continuous cable (the error falls by 4
each time N doubles).
"""

from __future__ import annotations

import numpy as np
import pytest

from cablescaffold.model import cable as C

mujoco = pytest.importorskip("mujoco")

G = 9.81  # the rig's gravity (model.rig.GRAVITY)


def chain_end_force(A, B, L0, EA, w, N, t_end=10.0, dt=4e-4):
    """Settled force applied at B on a chain of N springs from A to B (local frame x, z up)."""
    mu = w / G
    seg = L0 / N
    k = EA / seg
    m = mu * seg
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    # start on a parabola below the chord (a sag of a fifth of a tenth of the chord)
    f = np.linspace(0.0, 1.0, N + 1)
    pts = A + f[:, None] * (B - A)
    pts[:, 1] -= 0.05 * np.linalg.norm(B - A) * 4 * f * (1 - f)
    # damping: each mass's own time constant 0.3 s, light enough that the chain's slowest
    # mode (its swing) settles within t_end, not creeps
    c = m / 0.3
    bodies = "".join(
        f'<body pos="{pts[j, 0]} 0 {pts[j, 1]}">'
        f'<joint type="slide" axis="1 0 0" damping="{c}"/>'
        f'<joint type="slide" axis="0 0 1" damping="{c}"/>'
        f'<geom type="sphere" size="0.01" mass="{m}" contype="0" conaffinity="0"/>'
        f'<site name="s{j}"/></body>' for j in range(1, N))
    names = ["sA", *[f"s{j}" for j in range(1, N)], "sB"]
    tendons = "".join(
        f'<spatial stiffness="{k}" springlength="0 {seg}"><site site="{names[j]}"/>'
        f'<site site="{names[j + 1]}"/></spatial>' for j in range(N))
    xml = (f'<mujoco><option timestep="{dt}" gravity="0 0 {-G}" integrator="implicitfast"/>'
           f'<worldbody><site name="sA" pos="{A[0]} 0 {A[1]}"/>'
           f'<site name="sB" pos="{B[0]} 0 {B[1]}"/>{bodies}</worldbody>'
           f'<tendon>{tendons}</tendon></mujoco>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(t_end / dt))
    mujoco.mj_forward(model, data)
    last = data.site_xpos[model.site(f"s{N - 1}").id][[0, 2]]
    d = B - last
    stretch = np.linalg.norm(d)
    F = k * (stretch - seg) * d / stretch + np.array([0.0, 0.5 * m * G])
    return F, float(np.max(np.abs(data.qvel)))


@pytest.mark.parametrize("end", [(9.0, 2.0), (6.0, -5.0)], ids=["rising", "falling"])
def test_lumped_cable_converges_to_the_catenary(end):
    L0, EA, w = 10.0, 1e5, 50.0  # a heavy, soft cable: sag of about 1 m, stretch of 4 cm
    h, v = end
    Fx, Fz, status, _ = C.catenary_solve(h, v, L0, EA, w, -1.0, 0.0)
    assert status == C.OK
    ref = np.array([Fx, Fz])
    errors = []
    for N in (5, 10, 20):
        F, speed = chain_end_force((0.0, 0.0), end, L0, EA, w, N)
        assert speed < 1e-4  # settled (m/s)
        errors.append(np.linalg.norm(F - ref) / np.linalg.norm(ref))
    # the difference falls with N, at the second order of a lumped discretisation
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 3.0 < coarse / fine < 5.0
    assert errors[-1] < 2e-3
