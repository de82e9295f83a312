"""The frame check of a trajectory: every platform corner stays inside the frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import TrajectoryError
from ..model.rig import GEOMETRY_RTOL, Rig, load_rig
from ._args import _fmt_pose, _positive

if TYPE_CHECKING:  # for the annotation only: base imports this module
    from .base import Trajectory

# The frame check samples the trajectory at least this densely, Hz, and with at least
# FRAME_CHECK_MIN_SAMPLES samples: at the speeds of a cable scaffold (cm/s) the platform moves
# well under a millimetre between samples, and the corners move along smooth curves in between.
FRAME_CHECK_RATE = 200.0
FRAME_CHECK_MIN_SAMPLES = 200
# Most samples the frame check takes (2.8 hours of motion at FRAME_CHECK_RATE, ~0.5 s and
# ~200 MB): a longer motion is almost always a speed limit given in the wrong unit, and
# sampling it would take minutes and gigabytes before any answer.
MAX_FRAME_CHECK_SAMPLES = 2_000_000


def check_inside_frame(trajectory: Trajectory, rig: Rig | str, *, rate=FRAME_CHECK_RATE,
                       min_samples: int = FRAME_CHECK_MIN_SAMPLES) -> None:
    """Refuse a trajectory on which a platform corner leaves the frame.

    The trajectory is sampled at ``max(rate, min_samples / duration)`` (its end included), and
    the platform's corners must lie in [0, W] x [0, H] up to GEOMETRY_RTOL of the frame size
    (:func:`cablescaffold.kinematics.inside_frame`, the one frame test of the package).

    Parameters
    ----------
    trajectory : Trajectory
        The motion to check.
    rig : Rig or str
        The rig (or a preset name or rig file, see :func:`cablescaffold.rig.load_rig`).
    rate : float, Hz
        Lowest sampling rate.
    min_samples : int
        Fewest samples.

    Raises
    ------
    TrajectoryError
        Naming the first time and pose where a corner is outside, the corner and the frame.
    """
    # here: only the frame check needs kinematics
    from ..model.kinematics import inside_frame, platform_corners

    rig = load_rig(rig)
    r = _positive("rate", rate, "Hz")
    samples = max(r * trajectory.duration, float(min_samples))
    if samples > MAX_FRAME_CHECK_SAMPLES:
        raise TrajectoryError(
            f"duration: the motion lasts {trajectory.duration:.4g} s; checking it against the "
            f"frame at {r:g} Hz needs {samples:.3g} samples, more than the "
            f"{MAX_FRAME_CHECK_SAMPLES} allowed (are v_max and a_max in m/s and m/s^2?)",
            "duration",
        )
    if trajectory.duration > 0.0:
        smp = trajectory.sample(max(r, min_samples / trajectory.duration))
    else:
        smp = trajectory.evaluate(np.zeros(1))
    W, H = rig.frame_width, rig.frame_height
    tol = GEOMETRY_RTOL * max(W, H)
    inside = inside_frame(rig, smp.pose, tol)
    if not np.all(inside):
        i = int(np.flatnonzero(~inside)[0])
        x, y = np.asarray(platform_corners(rig, smp.pose[i])).T  # the corners there, m
        c = int(np.argmax(np.maximum.reduce([-x, x - W, -y, y - H])))  # the farthest out
        raise TrajectoryError(
            f"trajectory leaves the frame at t = {smp.t[i]:.3f} s, pose {_fmt_pose(smp.pose[i])}"
            f": a platform corner at ({x[c]:.4g}, {y[c]:.4g}) m is outside the "
            f"{W:g} x {H:g} m frame",
            "rig",
        )
