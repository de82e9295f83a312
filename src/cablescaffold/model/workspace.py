"""Workspace: where the platform can be held, on a grid of positions or along a list of poses.

For each pose: is the platform inside the frame; can tensions within the bounds balance the
wrench (static feasibility, gravity by default); is the pose in the wrench-closure workspace;
how far the best tensions stay from their bounds (the tension margin, N); which cables sit at
their lower bound in the default (minimum-tension) solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleMotionError, InputError
from .kinematics import inside_frame
from .rig import Rig
from .statics import REASONS, feasibility, platform_wrench, tensions

__all__ = [
    "PoseEvaluation",
    "WorkspaceMap",
    "evaluate_poses",
    "inside_frame",
    "workspace_map",
    "check_poses",
    "check_motion",
    "MotionCheck",
    "DEFAULT_RESOLUTION",
    "SagComparison",
    "sag_comparison",
]

DEFAULT_RESOLUTION = 200  # grid points per axis of a workspace map
OUTSIDE_FRAME = 10  # reason code of a pose whose platform leaves the frame
_REASONS = {**REASONS, OUTSIDE_FRAME: "the platform leaves the frame"}


@dataclass(frozen=True)
class PoseEvaluation:
    """Workspace facts for each of a set of poses (shape ``(...)`` of the poses).

    Attributes
    ----------
    poses : ndarray, shape (..., 3), (m, m, rad)
    inside : ndarray of bool, shape (...)
        Every platform corner inside the frame.
    feasible : ndarray of bool, shape (...)
        Inside, and tensions within the bounds balance the wrench.
    wrench_closure : ndarray of bool, shape (...)
    margin : ndarray, shape (...), N
        Tension margin (negative: by how much the bounds are missed).
    tensions : ndarray, shape (..., n), N, or None
        Minimum-tension solution (None when evaluated without details).
    slack : ndarray of bool, shape (..., n), or None
        Cables at their lower bound in that solution (None without details).
    reason : ndarray of int, shape (...)
        0 when feasible; see :meth:`why`.
    """

    poses: np.ndarray
    inside: np.ndarray
    feasible: np.ndarray
    wrench_closure: np.ndarray
    margin: np.ndarray
    tensions: np.ndarray
    slack: np.ndarray
    reason: np.ndarray

    @property
    def ok(self) -> bool:
        """True when every pose is feasible."""
        return bool(np.all(self.feasible))

    @property
    def first_failure(self) -> int | None:
        """Flat index of the first infeasible pose, or None."""
        bad = np.flatnonzero(~np.asarray(self.feasible).ravel())
        return int(bad[0]) if bad.size else None

    def why(self, index: int) -> str:
        """Reason text for the pose at flat ``index``."""
        return _REASONS[int(np.asarray(self.reason).ravel()[index])]


def evaluate_poses(rig: Rig, poses, wrenches=None, details: bool = True) -> PoseEvaluation:
    """Workspace evaluation along a list (or grid) of poses.

    Parameters
    ----------
    rig : Rig
    poses : array_like, shape (..., 3), (m, m, rad)
    wrenches : array_like, shape (3,) or (..., 3), (N, N, N*m), optional
        External wrench at each pose (default gravity). For a moving platform pass gravity
        minus the inertial wrench, ``w = w_g - (m a_x, m a_y, I_p alpha)``.
    details : bool
        Also return the tensions and slack cables (``False``: those fields are None, and a
        rig of four or more cables skips computing them; a motion check needs only
        feasibility).

    Returns
    -------
    PoseEvaluation
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise InputError(f"poses: expected shape (..., 3), got {p.shape}", "poses")
    inside = inside_frame(rig, p)
    if details or rig.n < 4:
        res = tensions(rig, p, wrench=wrenches)
        feas, closure, reason, margin = res.feasible, res.wrench_closure, res.reason, res.margin
        T, slack = (res.tensions, res.slack) if details else (None, None)
    else:
        w = platform_wrench(rig) if wrenches is None else np.asarray(wrenches, float)
        if w.shape[-1:] != (3,):
            raise InputError(f"wrenches: expected shape (..., 3), got {w.shape}", "wrenches")
        feas, closure, reason, margin = feasibility(rig, p, np.broadcast_to(w, p.shape))
        T = slack = None
    return PoseEvaluation(
        poses=p, inside=inside, feasible=inside & feas, wrench_closure=inside & closure,
        margin=margin, tensions=T, slack=slack, reason=np.where(inside, reason, OUTSIDE_FRAME),
    )


@dataclass(frozen=True)
class WorkspaceMap:
    """Workspace over a grid of platform positions.

    Attributes
    ----------
    rig : Rig
    x : ndarray, shape (nx,), m
    y : ndarray, shape (ny,), m
    thetas : ndarray, shape (k,), rad
        Orientations evaluated; a cell counts as feasible only if it is for all of them.
    feasible : ndarray of bool, shape (ny, nx)
        Statically feasible (inside the frame, tensions within bounds) at every theta.
    wrench_closure : ndarray of bool, shape (ny, nx)
        In the wrench-closure workspace at every theta.
    margin : ndarray, shape (ny, nx), N
        Smallest tension margin over the thetas (negative where infeasible).
    slack : ndarray of int, shape (ny, nx)
        1-based number of the lowest-numbered cable at its lower bound at the first theta
        (0: none; -1: infeasible there).
    inside : ndarray of bool, shape (ny, nx)
    """

    rig: Rig
    x: np.ndarray
    y: np.ndarray
    thetas: np.ndarray
    feasible: np.ndarray
    wrench_closure: np.ndarray
    margin: np.ndarray
    slack: np.ndarray
    inside: np.ndarray

    @property
    def feasible_fraction(self) -> float:
        """Share of grid cells that are feasible."""
        return float(np.mean(self.feasible))

    @property
    def closure_fraction(self) -> float:
        """Share of grid cells in the wrench-closure workspace."""
        return float(np.mean(self.wrench_closure))

    def to_dict(self) -> dict:
        """Summary (SI, JSON-ready)."""
        return {
            "rig": self.rig.name,
            "x_range": [float(self.x[0]), float(self.x[-1])],
            "y_range": [float(self.y[0]), float(self.y[-1])],
            "resolution": [int(self.x.size), int(self.y.size)],
            "thetas": [float(t) for t in self.thetas],
            "feasible_fraction": self.feasible_fraction,
            "wrench_closure_fraction": self.closure_fraction,
            "max_margin": float(np.max(self.margin)) if self.margin.size else None,
        }


def workspace_map(
    rig: Rig,
    theta: float | None = 0.0,
    theta_range: tuple[float, float] | None = None,
    n_theta: int = 9,
    resolution: int | tuple[int, int] = DEFAULT_RESOLUTION,
    x=None,
    y=None,
    wrench=None,
) -> WorkspaceMap:
    """Evaluate the workspace on a grid of positions, for one orientation or a range.

    Parameters
    ----------
    rig : Rig
    theta : float, rad
        Orientation (ignored when ``theta_range`` is given).
    theta_range : (float, float), rad, optional
        Evaluate ``n_theta`` orientations evenly over this range; a cell is feasible (or in
        wrench closure) only if it is for every one of them.
    n_theta : int
        Number of orientations in ``theta_range``.
    resolution : int or (int, int)
        Grid points along x and y (over the whole frame).
    x, y : array_like, m, optional
        Explicit grid coordinates (override ``resolution``).
    wrench : array_like, shape (3,), (N, N, N*m), optional
        External wrench (default gravity).

    Returns
    -------
    WorkspaceMap
    """
    nx, ny = (resolution, resolution) if np.isscalar(resolution) else resolution
    if int(nx) < 2 or int(ny) < 2:
        raise InputError(f"resolution: need at least 2 points per axis, got {resolution}",
                         "resolution")
    xs = np.linspace(0.0, rig.frame_width, int(nx)) if x is None else np.asarray(x, float)
    ys = np.linspace(0.0, rig.frame_height, int(ny)) if y is None else np.asarray(y, float)
    if theta_range is not None:
        lo, hi = float(theta_range[0]), float(theta_range[1])
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
            raise InputError(f"theta_range: need finite lo <= hi, got {theta_range}",
                             "theta_range")
        if n_theta < 1:
            raise InputError(f"n_theta: must be at least 1, got {n_theta}", "n_theta")
        thetas = np.linspace(lo, hi, int(n_theta))
    else:
        if theta is None or not np.isfinite(theta):
            raise InputError(f"theta: must be finite, got {theta}", "theta")
        thetas = np.array([float(theta)])
    X, Y = np.meshgrid(xs, ys)  # (ny, nx)
    feasible = np.ones(X.shape, bool)
    closure = np.ones(X.shape, bool)
    inside = np.ones(X.shape, bool)
    margin = np.full(X.shape, np.inf)
    slack = np.zeros(X.shape, int)
    for k, th in enumerate(thetas):
        poses = np.stack([X, Y, np.full_like(X, th)], -1)
        ev = evaluate_poses(rig, poses, wrench)
        feasible &= ev.feasible
        closure &= ev.wrench_closure
        inside &= ev.inside
        margin = np.minimum(margin, np.where(ev.inside, ev.margin, -np.inf))
        if k == 0:
            first = np.argmax(ev.slack, -1) + 1
            slack = np.where(ev.feasible, np.where(np.any(ev.slack, -1), first, 0), -1)
    return WorkspaceMap(rig=rig, x=xs, y=ys, thetas=thetas, feasible=feasible,
                        wrench_closure=closure, margin=margin, slack=slack, inside=inside)


@dataclass(frozen=True)
class MotionCheck:
    """The verdict of :func:`check_motion` on a motion (poses over time).

    Attributes
    ----------
    ok : bool
        Every pose can be held (inside the frame, tensions within their bounds).
    time : float or None, s
        First failing time (None when ok).
    pose : tuple of float or None, (m, m, rad)
        The pose there.
    reason : str
        Why it fails there ("" when ok).
    wrench_closure_all_along : bool
    leaves_wrench_closure_at : float or None, s
        First time outside the wrench-closure workspace (feasible there, but one cable's
        tension is then fixed by the statics: docs/paper-notes.md §5).
    min_margin : float, N
        Smallest tension margin along the motion.
    """

    ok: bool
    time: float | None
    pose: tuple | None
    reason: str
    wrench_closure_all_along: bool
    leaves_wrench_closure_at: float | None
    min_margin: float

    def message(self, label: str = "") -> str:
        """The one message of a refused motion (empty when ok)."""
        if self.ok:
            return ""
        p = self.pose
        head = f"{label}: " if label else ""
        return (f"{head}the motion cannot be held at t = {self.time:.3f} s, pose "
                f"({p[0]:.4f} m, {p[1]:.4f} m, {p[2]:.4f} rad): {self.reason}")

    def error(self, label: str = "", hint: str = "") -> InfeasibleMotionError:
        """The exception that refuses this motion (call only when not ok)."""
        msg = self.message(label) + (f" ({hint})" if hint else "")
        return InfeasibleMotionError(msg, time=self.time, pose=self.pose, reason=self.reason)

    def as_dict(self) -> dict:
        """JSON-ready form (the ``feasibility`` entry of a run's metrics)."""
        out: dict = {"ok": self.ok, "wrench_closure_all_along": self.wrench_closure_all_along,
                     "min_margin": self.min_margin}
        if self.leaves_wrench_closure_at is not None:
            out["leaves_wrench_closure_at"] = self.leaves_wrench_closure_at
        if not self.ok:
            out |= {"time": self.time, "pose": list(self.pose), "reason": self.reason}
        return out


def check_motion(rig: Rig, times, poses, accelerations=None, wrenches=None) -> MotionCheck:
    """The one motion check: can the rig hold every pose of a motion?

    Parameters
    ----------
    rig : Rig
    times : array_like, shape (T,), s
    poses : array_like, shape (T, 3), (m, m, rad)
    accelerations : array_like, shape (T, 3), (m/s^2, m/s^2, rad/s^2), optional
        Platform accelerations: their inertial wrench is added to gravity
        (:func:`~cablescaffold.model.statics.platform_wrench`).
    wrenches : array_like, shape (3,) or (T, 3), optional
        The external wrench instead (default: from ``accelerations``, else gravity).

    Returns
    -------
    MotionCheck
    """
    t = np.asarray(times, float).ravel()
    p = np.asarray(poses, float).reshape(-1, 3)
    if wrenches is None:
        wrenches = platform_wrench(rig, accelerations)
    ev = evaluate_poses(rig, p, wrenches, details=False)
    k = ev.first_failure
    closure = np.asarray(ev.wrench_closure)
    leaves = None if np.all(closure) else float(t[int(np.flatnonzero(~closure)[0])])
    return MotionCheck(
        ok=k is None, time=None if k is None else float(t[k]),
        pose=None if k is None else tuple(float(v) for v in p[k]),
        reason="" if k is None else ev.why(k), wrench_closure_all_along=leaves is None,
        leaves_wrench_closure_at=leaves, min_margin=float(np.min(ev.margin)))


def check_poses(rig: Rig, times, poses, wrenches=None) -> PoseEvaluation:
    """Refuse a motion that cannot be held: raise at its first infeasible pose
    (:func:`check_motion`'s verdict and message).

    Parameters
    ----------
    rig : Rig
    times : array_like, shape (T,), s
    poses : array_like, shape (T, 3), (m, m, rad)
    wrenches : array_like, shape (3,) or (T, 3), optional
        External wrench per pose (default gravity).

    Returns
    -------
    PoseEvaluation
        When every pose is feasible.

    Raises
    ------
    InfeasibleMotionError
        Naming the first failing time, pose and reason.
    """
    verdict = check_motion(rig, times, poses, wrenches=wrenches)
    if not verdict.ok:
        raise verdict.error()
    return evaluate_poses(rig, poses, wrenches)


@dataclass(frozen=True)
class SagComparison:
    """The straight cable model against the catenary over a grid of positions (one angle).

    Where both models hold the platform, what the straight model gets wrong: the unstrained
    lengths the drums would be commanded with, and the largest tension along each rope.

    Attributes
    ----------
    rig : Rig
        The rig with its sagging cables.
    x, y : ndarray, shapes (nx,), (ny,), m
    theta : float, rad
    inside : ndarray of bool, shape (ny, nx)
        The platform fits in the frame.
    feasible_catenary, feasible_straight : ndarray of bool, shape (ny, nx)
        Held (inside the frame, tensions within the bounds) by each model.
    length_error : ndarray, shape (ny, nx, n), m
        Straight minus catenary unstrained length (NaN where either model fails).
    tension_error : ndarray, shape (ny, nx, n), 1
        Straight tension over the catenary's largest tension along the rope, minus one.
    sag_ratio : ndarray, shape (ny, nx, n), 1
        ``w L0 / T`` of each catenary (its weight over its tension at the platform): the
        number that says whether sag matters (the sag is about a tenth of it times the
        chord, and the straight model's errors grow with it).
    sag : ndarray, shape (ny, nx, n), m
    """

    rig: Rig
    x: np.ndarray
    y: np.ndarray
    theta: float
    inside: np.ndarray
    feasible_catenary: np.ndarray
    feasible_straight: np.ndarray
    length_error: np.ndarray
    tension_error: np.ndarray
    sag_ratio: np.ndarray
    sag: np.ndarray

    @property
    def cell_area(self) -> float:
        """Area of one grid cell, m^2."""
        return float((self.x[1] - self.x[0]) * (self.y[1] - self.y[0]))

    def summary(self) -> dict:
        """The figures of the comparison (SI, JSON-ready)."""
        both = self.feasible_catenary & self.feasible_straight
        a = self.cell_area

        def top(v):
            v = np.abs(v[both])
            return float(np.nanmax(v)) if v.size and np.any(np.isfinite(v)) else None

        return {
            "rig": self.rig.name, "theta": self.theta,
            "area_catenary": float(self.feasible_catenary.sum() * a),
            "area_straight": float(self.feasible_straight.sum() * a),
            "area_lost": float((self.feasible_straight & ~self.feasible_catenary).sum() * a),
            "area_gained": float((self.feasible_catenary & ~self.feasible_straight).sum() * a),
            "max_length_error": top(self.length_error),
            "max_tension_error": top(self.tension_error),
            "max_sag": top(self.sag),
            "max_sag_ratio": top(self.sag_ratio),
        }


def sag_comparison(rig: Rig, theta: float = 0.0, resolution=(121, 151)) -> SagComparison:
    """Compare the straight and the catenary model of ``rig``'s cables over its frame.

    Parameters
    ----------
    rig : Rig
        A rig with sagging cables (its straight twin is ``rig.with_(cable_model=
        "straight")``: the same ropes, massless along their chords).
    theta : float, rad
    resolution : (int, int)
        Grid points along x and y.

    Returns
    -------
    SagComparison
    """
    from .equilibrium import solve_inverse

    if not rig.sagging:
        raise InputError(f"rig '{rig.name}': no sagging cables to compare (cables.model "
                         "catenary with a mass_per_length)", "rig")
    nx, ny = resolution
    xs = np.linspace(0.0, rig.frame_width, int(nx))
    ys = np.linspace(0.0, rig.frame_height, int(ny))
    X, Y = np.meshgrid(xs, ys)
    poses = np.stack([X, Y, np.full_like(X, float(theta))], -1)
    inside = inside_frame(rig, poses)
    cat = solve_inverse(rig, poses)
    flat = solve_inverse(rig.with_(cable_model="straight"), poses)
    fc = inside & cat.statics.feasible
    fs = inside & flat.statics.feasible
    both = (fc & fs)[..., None]
    nan = np.nan
    top_c = np.maximum(cat.cables.tension_platform, cat.cables.tension_anchor)
    with np.errstate(invalid="ignore", divide="ignore"):
        dl = np.where(both, flat.cables.unstrained_length - cat.cables.unstrained_length, nan)
        dt = np.where(both, flat.cables.tension_platform / top_c - 1.0, nan)
        ratio = np.where(fc[..., None], rig.cable_weight * cat.cables.unstrained_length
                         / cat.cables.tension_platform, nan)
    return SagComparison(rig=rig, x=xs, y=ys, theta=float(theta), inside=inside,
                         feasible_catenary=fc, feasible_straight=fs, length_error=dl,
                         tension_error=dt, sag_ratio=ratio,
                         sag=np.where(fc[..., None], cat.cables.sag, nan))
