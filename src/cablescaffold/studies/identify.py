"""Identification of the winches from a run's logs: dry friction ``tau0`` and viscous damping
``c`` per winch, and optionally the motor's ``R`` and ``Kt = Ke``.

The logs are a run folder's ``timeseries.csv`` (:meth:`cablescaffold.sim.SimulationResult.
write`, or a real rig's log with the same columns): time ``t``, motor currents ``current<i>``
(A), encoder counts ``counts<i>`` (or, in a simulated log, the pulley angle ``q<i>``, rad,
turned into the counts the rig's encoder would give), motor voltages ``voltage<i>`` (V; or PWM
duties ``duty<i>``, times supply - drop), and the start pose ``x, y, theta`` of the first row
(the homed pose every session starts from).

Method (the winch equation of :mod:`cablescaffold.model.winch`, averaged over blocks)::

    J q'' = N Kt i - T r - c q' - tau0 sign(q')          L i' = V - R i - N Ke q'

1. The log is cut into non-overlapping blocks of :data:`BLOCK_TIME`. Per block: the mean
   pulley rate is the encoder counts differenced over the block (exact for the average, up
   to one count), the acceleration the central difference of neighbouring block rates, the
   current and voltage their block means. Only blocks moving one way (this block and both
   neighbours faster than :data:`MIN_SPEED`, same sign) are used: constant-speed segments
   and accelerations alike; at rest dry friction is indeterminate.
2. The cord load ``T r``: ``T`` is not measured on a rig. At the pose estimated by forward
   kinematics of the encoder cord lengths (``l = l(home) - r (q - q0)``) the statics fix it
   up to the internal force of the redundant cords: ``T = t_p + H lam`` (``W t_p + w = 0``
   for gravity and the inertial wrench of the estimated acceleration, ``H`` the null space
   of ``W``). The position loops fight over the redundant cord, so ``lam`` is not the
   least-tension one (it reaches 10 N on the paper rig): it is one more unknown per block,
   shared by the winches.
3. Optionally (``motor=True``), ``R`` and ``Ke`` per motor by linear least squares on the
   electrical equation ``V = R i + N Ke q'`` (``L i'`` averages out over a block; L/R is
   under a millisecond), and ``Kt = Ke`` (SI).
4. ``c`` and ``tau0`` of every winch and ``lam`` of every block by one linear least squares
   on ``N Kt i - J q'' - t_p r = c q' + tau0 sign(q') + (H lam) r``.

Confidence intervals: from the residuals, the parameter covariance of the linear least
squares ``s^2 (X^T X)^-1`` with ``s^2 = RSS / (m - p)``, and Student's t quantile (blocks do
not overlap, so their errors are close to independent).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import validate as V
from ..model.kinematics import cable_lengths, forward_kinematics, structure_matrix
from ..model.rig import Rig, load_rig, rig_to_toml
from ..model.statics import platform_wrench
from . import StudyError

__all__ = ["Fit", "Identification", "read_log", "identify", "identify_run", "BLOCK_TIME",
           "MIN_SPEED", "CONFIDENCE", "MAX_LOG_BYTES"]

# Block length, s: 0.1 s holds 20 control periods at 200 Hz, and at the paper's 2 rad/s
# pulley speed about 250 encoder counts (0.4 % quantisation of the block's mean rate).
BLOCK_TIME = 0.1
# Slowest pulley rate of a block used, rad/s (2.5 mm/s of cord on a 2.5 cm pulley): slower
# blocks are mostly starts and stops, where dry friction is indeterminate.
MIN_SPEED = 0.1
# Two-sided confidence level of the intervals.
CONFIDENCE = 0.95
# Fitted tension below which a block counts as having a slack cord, N (a tenth of the
# paper's lowest planned tension, well above the fit's scatter of about 0.01 N).
SLACK_TENSION = 0.1
# Largest log read, bytes: a 10-minute run at 1 kHz with 4 cables is about 200 MB.
MAX_LOG_BYTES = 512 * 1024**2


@dataclass(frozen=True)
class Fit:
    """One identified parameter of one winch.

    Attributes
    ----------
    value : float
        Estimate, SI (N*m for tau0, N*m*s/rad for c, ohm for R, V*s/rad for Ke).
    half_width : float
        Half width of the confidence interval, same unit.
    """

    value: float
    half_width: float

    @property
    def interval(self) -> tuple:
        """(low, high), same unit."""
        return (self.value - self.half_width, self.value + self.half_width)


@dataclass
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    rig : Rig
        The rig with the identified values (and a note on each).
    fits : dict
        Parameter name (``dry_friction``, ``viscous_damping``, ``resistance``,
        ``torque_constant``) -> list of :class:`Fit`, one per winch.
    blocks : list of int
        Blocks used per winch.
    segments : dict
        ``constant_speed`` and ``accelerating`` block counts per winch.
    rms_residual : list of float, N*m
        Residual of the torque fit per winch.
    source : str
    """

    rig: Rig
    fits: dict
    blocks: list
    segments: dict
    rms_residual: list
    source: str

    def to_dict(self) -> dict:
        """JSON-ready form (SI)."""
        return {"source": self.source, "rig": self.rig.name, "confidence": CONFIDENCE,
                "block_time": BLOCK_TIME,
                "fits": {k: [{"value": f.value, "half_width": f.half_width} for f in v]
                         for k, v in self.fits.items()},
                "blocks": self.blocks, "segments": self.segments,
                "rms_residual": self.rms_residual}


def read_log(run_dir: str | Path, rig: Rig) -> dict:
    """The columns of a run folder's ``timeseries.csv`` that identification needs.

    Parameters
    ----------
    run_dir : str or Path
    rig : Rig

    Returns
    -------
    dict
        ``t`` (T,) s; ``counts``, ``current``, ``voltage`` (T, n) in counts, A, V;
        ``home`` (3,) the first row's pose, (m, m, rad).

    Raises
    ------
    StudyError
        No such file, a missing column, too few rows, a non-numeric or non-finite value.
    """
    path = Path(run_dir) / "timeseries.csv"
    n = rig.n
    head = V.read_series(path, "RUN_DIR", StudyError, max_bytes=MAX_LOG_BYTES, min_rows=0)
    # the columns used: a run's counts and voltages, or a simulation's pulley angles and
    # duties; only those must be finite (a run leaves what the rig does not measure, its
    # tensions and speeds, NaN)
    counts_cols = [f"counts{i + 1}" for i in range(n)]
    if not all(c in head for c in counts_cols):
        counts_cols = [f"q{i + 1}" for i in range(n)]
    volt_cols = [f"voltage{i + 1}" for i in range(n)]
    if not all(c in head for c in volt_cols):
        volt_cols = [f"duty{i + 1}" for i in range(n)]
    used = ["t", "x", "y", "theta", *(f"current{i + 1}" for i in range(n)), *counts_cols,
            *volt_cols]
    rows = next(iter(head.values())).size
    if rows < 10:
        raise StudyError(f"RUN_DIR: '{V.clip(str(path), 200)}' needs at least 10 rows, has "
                         f"{rows}", "RUN_DIR")
    for name in used:
        if name not in head:
            raise StudyError(f"RUN_DIR: timeseries.csv has no column '{name}' (rig "
                             f"'{rig.name}' has {n} cables)", "RUN_DIR")
    for name in used:
        V.finite_array("RUN_DIR", head[name], error=StudyError,
                       what=f"the logged column '{name}'")

    def need(name):
        return head[name]

    t = need("t")
    current = np.column_stack([need(f"current{i + 1}") for i in range(n)])
    if counts_cols[0].startswith("counts"):
        counts = np.column_stack([need(f"counts{i + 1}") for i in range(n)])
    else:  # a simulated log: the counts its encoders would give
        q = np.column_stack([need(f"q{i + 1}") for i in range(n)])
        counts = np.floor(q * rig.counts_per_radian)
    if volt_cols[0].startswith("voltage"):
        voltage = np.column_stack([need(f"voltage{i + 1}") for i in range(n)])
    else:
        voltage = np.column_stack([need(f"duty{i + 1}") for i in range(n)]) * rig.max_voltage
    home = np.array([need(k)[0] for k in ("x", "y", "theta")])
    return {"t": t, "counts": counts, "current": current, "voltage": voltage, "home": home}


def _blocks(t: np.ndarray, block_time: float) -> np.ndarray:
    """Start indices of the non-overlapping blocks (the last one closes the log), (B + 1,)."""
    dt = float(np.median(np.diff(t)))
    size = max(2, int(round(block_time / dt)))
    return np.arange(0, t.size, size)


def _lstsq(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Linear least squares with the covariance from the residuals: (beta (p,), half widths
    of the CONFIDENCE intervals (p,), RMS residual)."""
    from scipy import stats

    m, p = X.shape
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ beta
    dof = max(1, m - p)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, dof) * np.sqrt(np.maximum(np.diag(cov), 0.0))
    return beta, half, float(np.sqrt(np.mean(r**2)))


def _tension_family(rig: Rig, poses: np.ndarray, wrenches: np.ndarray):
    """Every tension distribution balancing ``wrenches`` at ``poses``, ``T = t_p + H lam``:
    the least-norm particular solution and a basis of the null space of ``W``.

    Parameters
    ----------
    rig : Rig
    poses : ndarray, shape (B, 3), (m, m, rad)
    wrenches : ndarray, shape (B, 3), (N, N, N*m)

    Returns
    -------
    t_p : ndarray, shape (B, n), N
    H : ndarray, shape (B, n, n - 3), 1
        Orthonormal columns, ``W H = 0``.
    """
    W = structure_matrix(rig, poses)                              # (B, 3, n)
    t_p = -(np.linalg.pinv(W) @ wrenches[..., None])[..., 0]      # W t_p + w = 0
    _, _, Vt = np.linalg.svd(W)                                   # (B, n, n)
    return t_p, np.swapaxes(Vt[:, 3:, :], -1, -2)


def _joint_fit(use, w, sign, H, t_p, i_b, acc, N, Kt, J, r) -> dict:
    """The joint least squares of :func:`identify` over the (block, winch) pairs ``use``
    (B, n): parameters ``(c_1, tau0_1, ..., c_n, tau0_n, lam of each block used)``."""
    n = use.shape[1]
    b_idx, k_idx = np.nonzero(use)
    blocks_used = np.unique(b_idx)
    col = np.searchsorted(blocks_used, b_idx)
    d = H.shape[-1]
    m, p = b_idx.size, 2 * n + d * blocks_used.size
    X = np.zeros((m, p))
    rows = np.arange(m)
    X[rows, 2 * k_idx] = w[b_idx, k_idx]
    X[rows, 2 * k_idx + 1] = sign[b_idx, k_idx]
    for j in range(d):
        X[rows, 2 * n + d * col + j] = H[b_idx, k_idx, j] * r[k_idx]
    y = (N[k_idx] * Kt[k_idx] * i_b[b_idx, k_idx] - J[k_idx] * acc[b_idx, k_idx]
         - t_p[b_idx, k_idx] * r[k_idx])
    beta, half, _ = _lstsq(X, y)
    lam = beta[2 * n:].reshape(blocks_used.size, d)
    T = t_p[blocks_used] + (H[blocks_used] @ lam[..., None])[..., 0]
    return {"beta": beta, "half": half, "X": X, "y": y, "k": k_idx, "blocks": blocks_used,
            "tensions": T}


def identify(log: dict, rig: Rig, motor: bool = False, block_time: float = BLOCK_TIME,
             source: str = "", min_speed: float = MIN_SPEED) -> Identification:
    """Fit ``tau0`` and ``c`` per winch (and ``R``, ``Kt = Ke`` with ``motor``) to a log.

    Parameters
    ----------
    log : dict
        As :func:`read_log` returns.
    rig : Rig
        The nominal rig: geometry, pulley radius, gear ratio, inertia, encoder (and ``Kt``
        unless ``motor``).
    motor : bool
        Also fit the motor's ``R`` and ``Ke`` (``Kt = Ke``).
    block_time : float, s
    source : str
        For the notes.

    Returns
    -------
    Identification

    Raises
    ------
    StudyError
        Too few moving blocks to fit a winch (names it); a rig with sagging cables (not
        implemented for catenaries).
    """
    block_time = V.number("block_time", block_time, "s", error=StudyError, positive=True)
    if rig.sagging:
        # the fit's tension family is the null space of the chords' structure matrix, and
        # the drums' tensions are the platform's: both wrong for sagging ropes
        raise StudyError(f"rig '{rig.name}': identification is written for straight cables "
                         "(its tensions are the chords' null-space family); the rig has "
                         "sagging cables", "rig")
    t, counts, cur, volt = log["t"], log["counts"], log["current"], log["voltage"]
    n = rig.n
    edges = _blocks(t, block_time)
    if edges.size < 5:
        raise StudyError(f"RUN_DIR: the log is shorter than 5 blocks of {block_time:g} s",
                         "RUN_DIR")
    s, e = edges[:-1], edges[1:]
    span = t[e] - t[s]                                           # (B,) s
    q = counts / rig.counts_per_radian                           # (T, n) rad
    w = (q[e] - q[s]) / span[:, None]                            # (B, n) rad/s
    size = (e - s)[:, None]
    i_b = np.add.reduceat(cur[:e[-1]], s, axis=0) / size         # (B, n) A
    v_b = np.add.reduceat(volt[:e[-1]], s, axis=0) / size        # (B, n) V
    mid = 0.5 * (t[s] + t[e])
    acc = np.zeros_like(w)                                       # (B, n) rad/s^2
    acc[1:-1] = (w[2:] - w[:-2]) / (mid[2:] - mid[:-2])[:, None]
    # the pose of each block from the encoder cord lengths, then the statics there
    l_home = cable_lengths(rig, log["home"])
    qm = 0.5 * (q[s] + q[e])
    lengths = l_home - rig.pulley_radius * (qm - q[0])
    pose = np.asarray(forward_kinematics(rig, lengths, guess=log["home"]).pose)  # (B, 3)
    pacc = np.zeros_like(pose)
    pacc[1:-1] = (pose[2:] - 2 * pose[1:-1] + pose[:-2]) / np.diff(mid)[:-1, None] ** 2
    t_p, H = _tension_family(rig, pose, platform_wrench(rig, pacc))  # (B, n), (B, n, n - 3)
    sign = np.sign(w)
    moving = np.abs(w) > min_speed
    use = np.zeros_like(moving)
    use[1:-1] = (moving[1:-1] & moving[:-2] & moving[2:]
                 & (sign[1:-1] == sign[:-2]) & (sign[1:-1] == sign[2:]))
    # a block's internal force is one unknown shared by its winches: a block with a single
    # moving winch tells nothing about that winch
    use &= (np.sum(use, axis=1) >= 2)[:, None] if H.shape[-1] else True
    fits = {"dry_friction": [], "viscous_damping": []}
    if motor:
        fits |= {"resistance": [], "torque_constant": []}
    N, r, J = rig.gear_ratio, rig.pulley_radius, rig.winch_inertia
    new = {"dry_friction": rig.dry_friction.copy(), "viscous_damping": rig.viscous_damping.copy(),
           "resistance": rig.resistance.copy(), "torque_constant": rig.torque_constant.copy()}
    used = [int(v) for v in np.sum(use, axis=0)]
    for k in range(n):
        if used[k] < 4:
            raise StudyError(f"RUN_DIR: winch {k + 1} moves in only {used[k]} blocks of "
                             f"{block_time:g} s faster than {min_speed:g} rad/s (with another "
                             "winch moving); need 4", "RUN_DIR")
    Kt = rig.torque_constant.copy()
    if motor:
        for k in range(n):
            sel = use[:, k]
            X = np.column_stack([i_b[sel, k], N[k] * w[sel, k]])
            (R_k, Ke_k), half, _ = _lstsq(X, v_b[sel, k])
            fits["resistance"].append(Fit(float(R_k), float(half[0])))
            fits["torque_constant"].append(Fit(float(Ke_k), float(half[1])))
            Kt[k] = Ke_k
            new["resistance"][k] = R_k
            new["torque_constant"][k] = Ke_k
    # one least-squares problem for all winches: c_k, tau0_k and each block's internal force;
    # then once more without the blocks in which the fitted tensions leave a cord slack (its
    # winch then runs free of the geometry, and the pose estimate is off)
    fit = _joint_fit(use, w, sign, H, t_p, i_b, acc, N, Kt, J, r)
    slack = np.zeros(use.shape[0], bool)
    slack[fit["blocks"]] = np.min(fit["tensions"], axis=1) < SLACK_TENSION
    if np.any(slack):
        use = use & ~slack[:, None]
        used = [int(v) for v in np.sum(use, axis=0)]
        if min(used) >= 4:
            fit = _joint_fit(use, w, sign, H, t_p, i_b, acc, N, Kt, J, r)
        else:
            use = use | slack[:, None] & (np.abs(w) > min_speed)
            used = [int(v) for v in np.sum(use, axis=0)]
    beta, half, X, y, k_idx = fit["beta"], fit["half"], fit["X"], fit["y"], fit["k"]
    resid = y - X @ beta
    rms = [float(np.sqrt(np.mean(resid[k_idx == k] ** 2))) for k in range(n)]
    const, accel = [], []
    for k in range(n):
        c_k, tau0_k = float(beta[2 * k]), float(beta[2 * k + 1])
        fits["viscous_damping"].append(Fit(c_k, float(half[2 * k])))
        fits["dry_friction"].append(Fit(tau0_k, float(half[2 * k + 1])))
        new["viscous_damping"][k] = c_k
        new["dry_friction"][k] = tau0_k
        sel = use[:, k]
        steady = np.abs(acc[sel, k]) * block_time < 0.02 * np.abs(w[sel, k])
        const.append(int(np.sum(steady)))
        accel.append(used[k] - int(np.sum(steady)))
    for key in ("dry_friction", "viscous_damping"):
        if np.any(new[key] < 0):
            k = int(np.flatnonzero(new[key] < 0)[0])
            raise StudyError(f"RUN_DIR: winch {k + 1}: the fitted {key} is negative "
                             f"({new[key][k]:.3g}); the log does not determine it", "RUN_DIR")
    changes = {"dry_friction": new["dry_friction"], "viscous_damping": new["viscous_damping"]}
    if motor:
        changes |= {"resistance": new["resistance"], "torque_constant": new["torque_constant"],
                    "back_emf_constant": new["torque_constant"]}
    notes = dict(rig.notes)
    label = source or "a run log"
    units = {"dry_friction": ("winch.dry_friction", "N m"),
             "viscous_damping": ("winch.viscous_damping", "N m s/rad"),
             "resistance": ("motor.resistance", "ohm"),
             "torque_constant": ("motor.torque_constant", "V s/rad")}
    for key, fl in fits.items():
        name, unit = units[key]
        vals = ", ".join(f"{f.value:.4g} +- {f.half_width:.2g}" for f in fl)
        notes[name] = (f"identified: cablescaffold identify {label} ({CONFIDENCE:.0%} "
                       f"intervals per winch: {vals} {unit}; {sum(used)} blocks of "
                       f"{block_time:g} s, statics cord load at the encoder pose)")
    if motor:
        notes["motor.back_emf_constant"] = "identified: equal to torque_constant (SI units)"
    ident = rig.with_(**changes, notes=notes)
    return Identification(rig=ident, fits=fits, blocks=used,
                          segments={"constant_speed": const, "accelerating": accel},
                          rms_residual=rms, source=label)


def identify_run(run_dir: str | Path, rig="paper", out: str | Path | None = None,
                 motor: bool = False) -> Identification:
    """Identify the winches from a run folder and write the rig file ``out`` (atomically,
    with ``out`` checked before the log is read).

    Parameters
    ----------
    run_dir : str or Path
    rig : Rig or str or Path
        The nominal rig.
    out : str or Path, optional
        Rig TOML file to write.
    motor : bool

    Returns
    -------
    Identification
    """
    if out is not None:
        if Path(out).suffix != ".toml":
            raise StudyError(f"--out: expected a .toml rig file, got '{V.clip(str(out), 200)}'",
                             "--out")
        V.check_writable(out, "--out", error=StudyError, is_dir=False)
    r = load_rig(rig)
    log = read_log(run_dir, r)
    res = identify(log, r, motor=motor, source=str(run_dir))
    if out is not None:
        V.atomic_write_text(out, rig_to_toml(res.rig))
    return res
