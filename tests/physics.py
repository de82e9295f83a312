"""Test helpers shared by the physics tests: rig variants with a physical value switched off or
changed, by the plant's symbol (a test fixture, not a validated rig: a lossless rig with no
back-EMF, say, is not one a user can build, but it is how conservation laws are checked)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

# the plant's symbol -> the rig attribute that sets it (J is pulley + rotor N^2: set the
# pulley's, the rotor's to zero)
SYMBOLS = {"tau0": "dry_friction", "c": "viscous_damping", "cA": "damping", "EA": "stiffness",
           "Ke": "back_emf_constant", "Kt": "torque_constant", "R": "resistance",
           "L": "inductance"}


def rig_variant(rig, **values):
    """``rig`` with the physical values given by symbol (``tau0``, ``c``, ``cA``, ``EA``,
    ``Ke``, ``Kt``, ``R``, ``L``, ``J``), each one number or one per cable, SI."""
    changes = {}
    for k, v in values.items():
        a = np.broadcast_to(np.asarray(v, float), (rig.n,)).copy()
        a.flags.writeable = False
        if k == "J":
            zero = np.zeros(rig.n)
            zero.flags.writeable = False
            changes |= {"pulley_inertia": a, "rotor_inertia": zero}
        else:
            changes[SYMBOLS[k]] = a
    return replace(rig, **changes)
