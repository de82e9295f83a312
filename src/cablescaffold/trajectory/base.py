"""Trajectory results and the base classes: :class:`TrajectorySample`, :class:`Trajectory`,
:class:`PathTrajectory`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TrajectoryError
from ._args import _fmt_pose, _nonnegative, _pose, _positive, _times
from .frame import check_inside_frame
from .paths import _Path
from .profiles import _Profile

# A translation of at most this length (m) counts as none: start and goal then differ by a
# rotation only, and the profile runs on theta. Far below any positioning resolution of a cable
# rig (an encoder count is ~1e-5 m), far above the rounding of coordinates of order 1 m.
LENGTH_TOL = 1e-12

# When the end time lies within this fraction of a sampling period after the last grid time,
# sample() moves that grid time to the end instead of adding a near-duplicate sample.
SAMPLE_TIME_RTOL = 1e-9

# sample() refuses to build more samples than this (80 MB per (T, 3) array): a rate mistyped by
# orders of magnitude should fail with a message, not exhaust the memory.
MAX_SAMPLES = 10_000_000

# --------------------------------------------------------------------------------------------
# results and trajectories
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrajectorySample:
    """Reference poses and their derivatives at given times.

    From :meth:`Trajectory.sample` the times are a 1-D grid, so ``t`` has shape (T,) and the
    others (T, 3). From :meth:`Trajectory.evaluate` the shapes follow the times given: ``t``
    of shape S gives S + (3,) (so (3,) for a scalar time). Arrays are read-only.

    Attributes
    ----------
    t : ndarray, shape (T,), s
        Times.
    pose : ndarray, shape (T, 3), (m, m, rad)
        Pose (x, y, theta) of the platform.
    velocity : ndarray, shape (T, 3), (m/s, m/s, rad/s)
        Time derivative of the pose.
    acceleration : ndarray, shape (T, 3), (m/s^2, m/s^2, rad/s^2)
        Second time derivative of the pose.
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self):
        for name in ("t", "pose", "velocity", "acceleration"):
            a = np.array(getattr(self, name), dtype=float)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @classmethod
    def _owned(cls, t, pose, velocity, acceleration) -> TrajectorySample:
        """A sample of arrays made for it (pose, velocity, acceleration: not copied again,
        only made read-only; ``t`` is copied as usual)."""
        out = object.__new__(cls)
        t = np.array(t, dtype=float)
        for name, a in (("t", t), ("pose", pose), ("velocity", velocity),
                        ("acceleration", acceleration)):
            a.flags.writeable = False
            object.__setattr__(out, name, a)
        return out

    @property
    def speed(self) -> np.ndarray:
        """Translational speed of the platform centre, |(x', y')|, shape (T,), m/s."""
        return np.hypot(self.velocity[..., 0], self.velocity[..., 1])


class Trajectory:
    """A reference motion of the platform from ``start`` to ``goal`` over ``duration``.

    Subclasses implement :meth:`_state` on times inside [0, duration]; this class handles
    the times outside (holding the start before 0 and the goal from ``duration`` on, at rest),
    the shapes and the sampling.

    Parameters
    ----------
    duration : float, s
        Duration, >= 0.
    start, goal : array_like, shape (3,), (m, m, rad)
        First and last pose.
    """

    def __init__(self, duration: float, start, goal):
        self._duration = _nonnegative("duration", duration, "s")
        self._start = _pose("start", start)
        self._goal = _pose("goal", goal)

    @property
    def duration(self) -> float:
        """Duration of the motion, s."""
        return self._duration

    @property
    def start(self) -> np.ndarray:
        """Pose at t <= 0, shape (3,), (m, m, rad)."""
        return self._start

    @property
    def goal(self) -> np.ndarray:
        """Pose at t >= duration, shape (3,), (m, m, rad)."""
        return self._goal

    def _state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, velocity, acceleration, each (N, 3), at times ``t`` (N,) in [0, duration]."""
        raise NotImplementedError

    def evaluate(self, t) -> TrajectorySample:
        """The reference at times ``t``.

        Parameters
        ----------
        t : float or array_like, any shape S, s
            Times. Before 0 the result holds ``start``, from ``duration`` on it holds ``goal``,
            both with zero velocity and acceleration. NaN is refused.

        Returns
        -------
        TrajectorySample
            ``t`` of shape S, ``pose``, ``velocity``, ``acceleration`` of shape S + (3,).
        """
        tt = _times(t)
        flat = tt.reshape(-1)
        pose, vel, acc = self._state(np.clip(flat, 0.0, self._duration))
        before = flat < 0.0
        after = flat >= self._duration
        rest = before | after
        if rest.any():
            pose[before] = self._start
            pose[after] = self._goal
            vel[rest] = 0.0
            acc[rest] = 0.0
        shape = tt.shape + (3,)
        return TrajectorySample._owned(tt, pose.reshape(shape), vel.reshape(shape),
                                       acc.reshape(shape))

    def sample(self, rate) -> TrajectorySample:
        """The reference on a uniform time grid that ends exactly at ``duration``.

        Parameters
        ----------
        rate : float, Hz
            Samples per second, > 0. The times are 0, 1/rate, 2/rate, ... and ``duration``
            (added when it is not on the grid, so the last step may be shorter).

        Returns
        -------
        TrajectorySample
            ``t`` (T,), the others (T, 3); T = 1 for a zero-duration trajectory.

        Raises
        ------
        TrajectoryError
            ``rate`` is not finite and positive, or it would give more than MAX_SAMPLES.
        """
        r = _positive("rate", rate, "Hz")
        n = math.floor(self._duration * r + SAMPLE_TIME_RTOL)
        if n + 2 > MAX_SAMPLES:
            raise TrajectoryError(
                f"rate: {r:g} Hz over {self._duration:g} s gives {n + 1} samples, more than "
                f"the {MAX_SAMPLES} allowed",
                "rate",
            )
        times = np.arange(n + 1) / r
        if self._duration - times[-1] > SAMPLE_TIME_RTOL / r:
            times = np.append(times, self._duration)
        else:
            times[-1] = self._duration
        return self.evaluate(times)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(duration={self._duration:.6g} s, "
            f"start={_fmt_pose(self._start)}, goal={_fmt_pose(self._goal)})"
        )


class PathTrajectory(Trajectory):
    """A geometric path of the pose driven by a 1-D profile of its parameter.

    Built by the subclasses; the path parameter ``s`` is the arc length of the platform centre
    (m), or the rotation angle (rad) for a rotation in place.
    """

    def __init__(self, path: _Path, profile: _Profile, start, goal):
        super().__init__(profile.duration, start, goal)
        self._path = path
        self._profile = profile

    @property
    def length(self) -> float:
        """Total path parameter: arc length of the centre, m (rotation angle, rad, in place)."""
        return self._path.length

    def _state(self, t):
        s, sd, sdd = self._profile(t)
        q, dq, ddq = self._path.eval(s)
        # vel = dq sd, acc = ddq sd^2 + dq sdd, column by column (long contiguous loops)
        vel = np.empty_like(dq)
        acc = np.empty_like(ddq)
        sd2 = sd**2
        for j in range(q.shape[1]):
            np.multiply(dq[:, j], sd, out=vel[:, j])
            if self._path.straight:  # ddq = 0 (a line at constant rate of rotation)
                np.multiply(dq[:, j], sdd, out=acc[:, j])
            else:
                np.add(ddq[:, j] * sd2, dq[:, j] * sdd, out=acc[:, j])
        return q, vel, acc

    def progress(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path parameter and its derivatives at times ``t``.

        Parameters
        ----------
        t : float or array_like, any shape S, s

        Returns
        -------
        s, sd, sdd : ndarray, shape S
            Path parameter (m, or rad in place), its rate and its second derivative;
            non-decreasing in ``t``, 0 before the start and ``length`` after the end.
        """
        tt = _times(t)
        s, sd, sdd = self._profile(tt.reshape(-1))
        return s.reshape(tt.shape), sd.reshape(tt.shape), sdd.reshape(tt.shape)

    def pose_at(self, s) -> np.ndarray:
        """Pose on the path at path parameter ``s``.

        Parameters
        ----------
        s : float or array_like, any shape S, m (rad for a rotation in place)
            Clamped to [0, length].

        Returns
        -------
        ndarray, shape S + (3,), (m, m, rad)
        """
        ss = np.asarray(s, dtype=float)
        q, _, _ = self._path.eval(ss.reshape(-1))
        return q.reshape(ss.shape + (3,))


def _frame_check(traj: Trajectory, rig) -> None:
    if rig is not None:
        check_inside_frame(traj, rig)

