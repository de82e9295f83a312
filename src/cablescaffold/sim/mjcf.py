"""The rig as a MuJoCo model (MJCF text), for cross-checks against an independent engine.

The platform is a planar body (slide x, slide y, hinge z; gravity along -y, so y is up as in
the rig's frame) with the rig's mass and I_zz. Each cable is a spatial tendon from its frame
anchor to its platform attachment with stiffness ``EA / l0`` and ``springlength="0 l0"``:
MuJoCo's dead band gives the force ``k (L - l0)`` for ``L > l0`` and none below, a
tension-only cord. Damping is left to the caller (MuJoCo's tendon damping acts on slack
tendons too). Only text is built here: MuJoCo itself (the ``test`` extra) is imported by the
code that loads the model.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..model.cable import cable_stiffness
from ..model.rig import GRAVITY, Rig

__all__ = ["mjcf"]


def mjcf(rig: Rig, l0, step: float, motors: bool = False) -> str:
    """MJCF of the platform on its cables.

    Parameters
    ----------
    rig : Rig
    l0 : array_like, shape (n,), m
        Unstretched cable lengths (the tendons' spring lengths).
    step : float, s
        MuJoCo time step (integrator RK4).
    motors : bool
        Add one motor per tendon (gear 1: ``ctrl`` is a tendon force, N), for forces the
        model cannot express itself.

    Returns
    -------
    str
        Cable ``i`` is tendon ``cord{i}``; joints ``x``, ``y``, ``theta``.

    Raises
    ------
    InputError
        The rig has sagging cables.
    """
    if rig.sagging:
        raise InputError(
            f"rig '{rig.name}': MuJoCo's tendons are straight and massless; its sagging "
            "cables have no MJCF model here (the catenary is cross-checked against a "
            "lumped-mass cable in MuJoCo, cable by cable: tests/test_cable_lumped.py)", "rig")
    l0 = np.broadcast_to(np.asarray(l0, float), (rig.n,))
    k = cable_stiffness(rig.stiffness, l0)
    izz = float(rig.inertia)
    # I_xx, I_yy play no part (no rotation about x or y); MuJoCo requires the triangle
    # inequality I_xx + I_yy >= I_zz, so they cannot be "small": take I_zz for both
    inertia = f"{izz!r} {izz!r} {izz!r}"
    world = "".join(f'<site name="anchor{i}" pos="{float(x)!r} {float(y)!r} 0"/>'
                    for i, (x, y) in enumerate(rig.anchors))
    body = "".join(f'<site name="corner{i}" pos="{float(x)!r} {float(y)!r} 0"/>'
                   for i, (x, y) in enumerate(rig.attachments))
    tendons = "".join(
        f'<spatial name="cord{i}" stiffness="{float(k[i])!r}" '
        f'springlength="0 {float(l0[i])!r}" damping="0">'
        f'<site site="anchor{i}"/><site site="corner{i}"/></spatial>'
        for i in range(rig.n))
    actuators = ""
    if motors:
        actuators = "<actuator>" + "".join(
            f'<motor tendon="cord{i}" gear="1" ctrllimited="false"/>'
            for i in range(rig.n)) + "</actuator>"
    return f"""
<mujoco model="{rig.name}">
  <option timestep="{float(step)!r}" integrator="RK4" gravity="0 {-GRAVITY!r} 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    {world}
    <body name="platform">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="theta" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{float(rig.mass)!r}" diaginertia="{inertia}"/>
      {body}
    </body>
  </worldbody>
  <tendon>{tendons}</tendon>
  {actuators}
</mujoco>"""
