"""Closed-loop simulation: scenario -> :class:`SimulationResult`.

The loop runs at the control rate: sample the sensors (encoder counts, currents), run the
controller (:func:`cablescaffold.control.controller_step`), hold the PWM duties (zero-order
hold) while the plant (:func:`cablescaffold.dynamics.rk4_step`) takes ``rate * step``
Runge-Kutta steps. The whole loop is compiled; it calls the same kernels as the Python
objects ``CordController`` and ``Plant``.

Before running, the planned motion is checked against the workspace (tensions within bounds
all along, inertial wrench included): an infeasible motion is refused with its first failing
time and pose, unless ``force=True``, in which case it runs and the result is flagged.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from . import _kernels
from . import control as _control
from . import dynamics as _dynamics
from .control import CordController, controller_update, plan
from .dynamics import derivative, initial_state, plant_params, rk4_stages, state_size
from .errors import InfeasibleMotionError, SimulationDiverged
from .kinematics import lengths_and_rates
from .rig import GRAVITY
from .scenario import Scenario, load_scenario

__all__ = ["simulate", "SimulationResult", "check_motion", "compute_metrics",
           "DIVERGENCE_LIMIT"]

# A state component above this (m, rad, m/s, A) counts as a runaway.
DIVERGENCE_LIMIT = 1e3
# Window of the moving mean for the current fluctuation figure, s.
FLUCTUATION_WINDOW = 0.2
# A cable with tension at or below this counts as slack, N.
SLACK_TENSION = 1e-6


def _source_stamp(*modules) -> int:
    """A number that changes whenever the source of ``modules`` changes."""
    h = hashlib.sha256()
    for mod in modules:
        h.update(Path(mod.__file__).read_bytes())
    return int.from_bytes(h.digest()[:7], "little")


def _make_run(size: int, stamp: int):
    """The compiled closed loop for states of length ``size`` (0: any length): a constant
    length lets the compiler unroll the Runge-Kutta updates (same arithmetic).

    ``stamp`` (>= 0) identifies the source of the plant and controller kernels that the loop
    compiles in: numba keys its on-disk cache on this file only, so without it an edit of
    dynamics.py, control.py or _kernels.py would keep running the old, cached loop.
    """

    def _run(X, P, C, K, sub, h, quantize, cpr, noise, cur_res, vmax, n,
             log_X, log_T, log_duty, log_counts):
        """Compiled closed loop over K control periods; returns (status, k_fail).

        ``P``: plant kernel arguments; ``C``: controller kernel arguments (after counts, currents).
        Logs the state at the start of each period and the duty applied over it, time along the
        last axis (``log_X`` (m, K + 1), the others (n, K + 1)): each signal is one contiguous
        row, so the numpy post-processing runs along long rows.

        Per period: log and check the state, sample the sensors (``noise`` (K + 1, n), or one row
        of zeros), run the controller, then one right-hand side evaluation at the state with the
        new voltages gives both the logged tensions (they depend on the state only) and the first
        Runge-Kutta stage (:func:`~cablescaffold.dynamics.rk4_finish` completes the step).
        """
        if stamp < 0:  # never: makes the stamp part of the cache key
            return 2, -1
        m = X.shape[0] if size == 0 else size
        k1 = np.empty(m)
        k2 = np.empty(m)
        k3 = np.empty(m)
        k4 = np.empty(m)
        Xt = np.empty(m)
        T = np.empty(n)
        counts = np.empty(n)
        currents = np.empty(n)
        V = np.zeros(n)
        for k in range(K + 1):
            bad = False
            for j in range(m):
                v = X[j]
                log_X[j, k] = v
                if not (abs(v) < 1e3):  # NaN or runaway (DIVERGENCE_LIMIT)
                    bad = True
            if bad:
                return 1, k
            kn = k if k < noise.shape[0] else noise.shape[0] - 1  # one row of zeros: no noise
            for i in range(n):
                q = X[6 + i] * cpr[i]
                counts[i] = math.floor(q) if quantize else q
                log_counts[i, k] = counts[i]
                c = X[6 + 2 * n + i] + noise[kn, i]
                if cur_res > 0:
                    c = cur_res * np.rint(c / cur_res)  # as np.round: half to even
                currents[i] = c
            if k < K:
                controller_update(k, counts, currents, C)
                duty = C[-1]
                for i in range(n):
                    log_duty[i, k] = duty[i]
                    V[i] = duty[i] * vmax[i]
            for s in range(sub):
                # derivative + rk4_finish is rk4_step; at the start of a period the same right-hand
                # side gives the logged tensions
                derivative(X, V, *P, k1, T)
                if s == 0:
                    for i in range(n):
                        log_T[i, k] = T[i]
                    if k == K:
                        break
                rk4_stages(X, V, h, P, k1, k2, k3, k4, Xt, T, m)  # inlined, rk4_finish
        return 0, -1

    return njit(cache=True, error_model="numpy")(_run)


_STAMP = _source_stamp(_dynamics, _control, _kernels)
# the paper rig's four cables (6 + 3 * 4 states), and any other size
_run_4 = _make_run(18, _STAMP)
_run = _make_run(0, _STAMP)


@dataclass
class SimulationResult:
    """Time series and figures of one closed-loop run (SI; time first).

    Attributes
    ----------
    t : ndarray, shape (T,), s
    pose, velocity, pose_ref, velocity_ref : ndarray, shape (T, 3)
    lengths, lengths_ref : ndarray, shape (T, n), m
        Geometric cable lengths (anchor to attachment) and their references.
    tensions : ndarray, shape (T, n), N
    q, qd : ndarray, shape (T, n), rad, rad/s
        Pulley angles (positive = wound in) and rates.
    voltage, current, duty : ndarray, shape (T, n), V, A, 1
        Motor voltage applied over the period starting at t, motor current at t, PWM duty.
    power_mech, power_elec : ndarray, shape (T, n), W
        Motor shaft power at the pulley (N Kt i q') and electrical power (V i) per motor.
    counts : ndarray, shape (T, n)
        Encoder counts the controller saw.
    metrics : dict
    status : str
        ``"ok"``, ``"forced"`` (ran although refused by the workspace check).
    scenario : Scenario
    feasibility : dict
        Result of the workspace check (``ok``, first failure time/pose/reason).
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    pose_ref: np.ndarray
    velocity_ref: np.ndarray
    lengths: np.ndarray
    lengths_ref: np.ndarray
    tensions: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    duty: np.ndarray
    power_mech: np.ndarray
    power_elec: np.ndarray
    counts: np.ndarray
    scenario: Scenario
    status: str = "ok"
    feasibility: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of cables."""
        return self.lengths.shape[1]

    @property
    def rig(self):
        """The rig simulated."""
        return self.scenario.rig

    def plot(self, kind: str = "tracking", **kwargs):
        """One figure of this run (matplotlib Figure); see :func:`cablescaffold.plots.plot`."""
        from .plots import plot

        return plot(self, kind, **kwargs)

    def columns(self) -> dict:
        """The time series as named 1-D columns (the CSV layout)."""
        cols = {"t": self.t}
        for j, k in enumerate(("x", "y", "theta")):
            cols[k] = self.pose[:, j]
        for j, k in enumerate(("vx", "vy", "omega")):
            cols[k] = self.velocity[:, j]
        for j, k in enumerate(("x_ref", "y_ref", "theta_ref")):
            cols[k] = self.pose_ref[:, j]
        for i in range(self.n):
            s = i + 1
            cols[f"l{s}"] = self.lengths[:, i]
            cols[f"l{s}_ref"] = self.lengths_ref[:, i]
            cols[f"tension{s}"] = self.tensions[:, i]
            cols[f"voltage{s}"] = self.voltage[:, i]
            cols[f"current{s}"] = self.current[:, i]
            cols[f"q{s}"] = self.q[:, i]
            cols[f"power{s}"] = self.power_mech[:, i]
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write the time series as CSV: a header of bare column names, SI values."""
        p = Path(path)
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([cols[k] for k in names])
        with p.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            for row in data:
                w.writerow([repr(float(v)) for v in row])
        return p

    def write(self, out: str | Path) -> dict:
        """Write ``timeseries.csv`` and ``metrics.json`` into folder ``out`` (created).

        Returns
        -------
        dict
            ``{"timeseries": path, "metrics": path}``.
        """
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        csv_path = self.to_csv(d / "timeseries.csv")
        m_path = d / "metrics.json"
        m_path.write_text(json.dumps(self.metrics, indent=2))
        return {"timeseries": csv_path, "metrics": m_path}


def check_motion(scenario: Scenario, reference) -> dict:
    """Workspace check of a planned motion (gravity + inertial wrench at every sample).

    Returns
    -------
    dict
        ``ok`` (bool) and, when not ok, ``time`` (s), ``pose`` (m, m, rad), ``reason``.
    """
    from .workspace import evaluate_poses

    rig = scenario.rig
    acc = reference.acceleration
    w = np.empty(acc.shape)  # (-m a_x, -m a_y - m g, -I alpha), column by column
    np.multiply(-rig.mass, acc[:, 0], out=w[:, 0])
    np.subtract(-rig.mass * acc[:, 1], rig.mass * GRAVITY, out=w[:, 1])
    np.multiply(-rig.inertia, acc[:, 2], out=w[:, 2])
    ev = evaluate_poses(rig, reference.pose, w, details=False)
    k = ev.first_failure
    out: dict = {"ok": k is None,
                 "wrench_closure_all_along": bool(np.all(ev.wrench_closure)),
                 "min_margin": float(np.min(ev.margin))}
    if not np.all(ev.wrench_closure):
        j = int(np.flatnonzero(~ev.wrench_closure)[0])
        out["leaves_wrench_closure_at"] = float(reference.t[j])
    if k is not None:
        out |= {"time": float(reference.t[k]), "pose": reference.pose[k].tolist(),
                "reason": ev.why(k)}
    return out


def simulate(scenario="paper-sim", force: bool = False, progress=None,
             timings: dict | None = None) -> SimulationResult:
    """Run a closed-loop simulation.

    Parameters
    ----------
    scenario : str or Path or Scenario
        Built-in name (``"paper-sim"``, ``"paper-test1"``, ``"paper-test2"``), a scenario TOML
        file, or a :class:`~cablescaffold.scenario.Scenario`.
    force : bool
        Run a motion that the workspace check refuses (the result is flagged ``"forced"``).
    progress : callable, optional
        Called as ``progress(fraction)`` a few times during the run.
    timings : dict, optional
        Filled with the wall time of each stage, s: ``load``, ``plan``, ``check`` (workspace),
        ``setup`` (controller, plant, logs), ``loop`` (the compiled closed loop), ``post``
        (result arrays) and ``metrics`` (for benchmarks).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InfeasibleMotionError
        The motion cannot be held somewhere (first time, pose and reason), unless ``force``.
    SimulationDiverged
        Non-finite or runaway state; names the time.
    """
    clock = [time.perf_counter()]

    def stage(name):
        if timings is not None:
            clock.append(time.perf_counter())
            timings[name] = clock[-1] - clock[-2]

    sc = load_scenario(scenario)
    rig = sc.rig
    n = rig.n
    stage("load")
    ref = plan(rig, sc.trajectory, sc.rate, duration=sc.duration, controller=sc.controller,
               tension_set=sc.tension_set, pretension=sc.pretension)
    stage("plan")
    feas = check_motion(sc, ref)
    stage("check")
    status = "ok"
    if not feas["ok"]:
        if not force:
            p = feas["pose"]
            raise InfeasibleMotionError(
                f"scenario '{sc.name}': the motion cannot be held at t = {feas['time']:.3f} s, "
                f"pose ({p[0]:.4f} m, {p[1]:.4f} m, {p[2]:.4f} rad): {feas['reason']} "
                "(use --force to run it anyway)",
                time=feas["time"], pose=p, reason=feas["reason"],
            )
        status = "forced"
    ctrl = CordController(rig, ref, sc.rate, sc.kp, sc.ki, sc.gain_units,
                          pwm_levels=None if sc.pwm else 0)
    X0, l0z = initial_state(rig, ref.pose[0], ref.initial_tensions)
    params = plant_params(rig, l0z)
    dt = 1.0 / sc.rate
    # never a longer step than asked for (rounding to nearest could give up to 1.5x)
    sub = max(1, math.ceil(dt / sc.step * (1.0 - 1e-9)))
    h = dt / sub
    K = ref.t.size - 1
    if sc.current_noise > 0:
        noise = np.random.default_rng(sc.seed).normal(0.0, sc.current_noise, (K + 1, n))
    else:
        noise = np.zeros((1, n))
    m = state_size(n)
    # every entry is written by _run, but the duty over the period after the last sample
    log_X = np.empty((m, K + 1))
    log_T = np.empty((n, K + 1))
    log_duty = np.empty((n, K + 1))
    log_duty[:, K] = 0.0
    log_counts = np.empty((n, K + 1))
    X = X0.copy()
    P = params.as_tuple()
    C = ctrl.kernel_args()
    quantize = sc.encoder == "quantized"
    if progress is not None:
        progress(0.0)
    stage("setup")
    run = _run_4 if m == 18 else _run
    code, kf = run(X, P, C, K, sub, h, quantize, ctrl.cpr, noise, float(sc.current_resolution),
                    ctrl.vmax, n, log_X, log_T, log_duty, log_counts)
    stage("loop")
    if progress is not None:
        progress(1.0)
    if code != 0:
        raise SimulationDiverged(
            f"scenario '{sc.name}': the simulation diverged at t = {kf * dt:.4f} s "
            "(non-finite or runaway state); try a smaller plant.step", time=kf * dt)
    t = ref.t
    # (T, ...) views of the signal-major logs (time first, as everywhere; each column
    # contiguous)
    pose = log_X[:3].T
    vel = log_X[3:6].T
    q = log_X[6:6 + n].T
    qd = log_X[6 + n:6 + 2 * n].T
    cur = log_X[6 + 2 * n:].T
    volt = log_duty.T * ctrl.vmax
    pm = rig.gear_ratio * rig.torque_constant * cur * qd
    pe = volt * cur
    res = SimulationResult(
        t=t, pose=pose, velocity=vel, pose_ref=ref.pose, velocity_ref=ref.velocity,
        lengths=lengths_and_rates(rig, pose), lengths_ref=ref.lengths, tensions=log_T.T, q=q,
        qd=qd, voltage=volt, current=cur, duty=log_duty.T, power_mech=pm, power_elec=pe,
        counts=log_counts.T, scenario=sc, status=status, feasibility=feas,
    )
    stage("post")
    res.metrics = compute_metrics(res)
    stage("metrics")
    return res


@njit(cache=True, error_model="numpy")
def _moving_mean_rows(x, w, out):
    """Centred moving mean of each row of ``x`` (n, T) over ``w`` samples, edges held (as
    ``np.pad(mode="edge")`` then a box filter); fills ``out`` (n, T).

    A running window sum with compensated (Kahan) additions: O(T) and more accurate than a
    convolution (error below one rounding of the mean, with no drift along the row). The rows
    advance together, so that their dependency chains overlap.
    """
    n, K = x.shape
    left = w // 2
    s = np.zeros(n)
    c = np.zeros(n)
    for k in range(w):
        idx = min(max(k - left, 0), K - 1)
        for i in range(n):
            y = x[i, idx] - c[i]
            t = s[i] + y
            c[i] = (t - s[i]) - y
            s[i] = t
    for i in range(n):
        out[i, 0] = s[i] / w
    for j in range(1, K):
        i_in = min(max(j + w - 1 - left, 0), K - 1)
        i_out = min(max(j - 1 - left, 0), K - 1)
        for i in range(n):
            si = s[i]
            ci = c[i]
            y = x[i, i_in] - ci
            t = si + y
            ci = (t - si) - y
            si = t
            y = -x[i, i_out] - ci
            t = si + y
            ci = (t - si) - y
            si = t
            s[i] = si
            c[i] = ci
            out[i, j] = si / w


def _moving_mean(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving mean over ``w`` samples along the time axis of ``x`` (T, n)."""
    if w <= 1:
        return x
    rows = np.ascontiguousarray(np.asarray(x, float).T)
    out = np.empty_like(rows)
    _moving_mean_rows(rows, int(w), out)
    return out.T


@njit(cache=True, error_model="numpy")
def _row_stats(a, b, diff, rms, amax, last):
    """Per row of ``e = a - b`` (or ``e = a`` when not ``diff``), rows (k, T): RMS
    ``sqrt(mean(e**2))``, ``max(|e|)`` (NaN if any is) and the last value, into the (k,)
    arrays ``rms``, ``amax``, ``last``. One pass, no temporaries; the sum of squares is
    accumulated in order (relative error below T * 2**-53, 1e-12 for a 10 s run at 1 kHz)."""
    k, T = a.shape
    for r in range(k):
        m = 0.0
        acc = 0.0
        nan = False
        for j in range(T):
            e = a[r, j] - b[r, j] if diff else a[r, j]
            acc += e * e
            v = abs(e)
            if v > m:
                m = v
            elif v != v:
                nan = True
        rms[r] = math.sqrt(acc / T)
        amax[r] = np.nan if nan else m
        last[r] = a[r, T - 1] - b[r, T - 1] if diff else a[r, T - 1]


def _rows(x) -> np.ndarray:
    """A time series (T, k) as contiguous, writeable rows (k, T): one signal per row (a view
    when the series is stored that way; read-only arrays would compile a second kernel
    signature)."""
    return np.require(np.asarray(x, float).T, float, ["C", "W"])


def _stats(a, b=None):
    """RMS, max |.|, last value per row of ``a - b`` (or ``a``), rows (k, T): see _row_stats."""
    out = np.empty((3, a.shape[0]))
    _row_stats(a, a if b is None else b, b is not None, out[0], out[1], out[2])
    return out


def compute_metrics(res: SimulationResult) -> dict:
    """Figures of a run: RMS and max errors, power, currents, slack events (SI).

    Returns
    -------
    dict
        ``rms_error`` and ``max_error`` (maps ``l1..ln, x, y, theta``), ``power``
        (``peak_mech_total``, ``rms_mech_total``, ``peak_elec_total``, ``energy_elec``),
        ``current`` (``rms``, ``peak``, ``fluctuation`` per motor: RMS about a 0.2 s moving
        mean), ``slack`` (per cable: ``events``, ``time``), ``final_error``, ``status``,
        ``duration``, ``steps``.
    """
    # Each signal as one contiguous row (k, T), reduced in one compiled pass per group.
    n = res.n
    rms_l, max_l, last_l = _stats(_rows(res.lengths), _rows(res.lengths_ref))
    rms_p, max_p, last_p = _stats(_rows(res.pose), _rows(res.pose_ref))
    rms = {f"l{i + 1}": float(rms_l[i]) for i in range(n)}
    mx = {f"l{i + 1}": float(max_l[i]) for i in range(n)}
    for j, k in enumerate(("x", "y", "theta")):
        rms[k] = float(rms_p[j])
        mx[k] = float(max_p[j])
    dt = float(res.t[1] - res.t[0]) if res.t.size > 1 else 1.0
    pm = _rows(res.power_mech)
    pe = _rows(res.power_elec)
    tot = np.empty((2, res.t.size))
    ptot, etot = tot[0], tot[1]
    ptot[:] = pm[0]
    etot[:] = pe[0]
    for i in range(1, n):  # summed over the cables in order, as np.sum(..., -1)
        ptot += pm[i]
        etot += pe[i]
    rms_tot, peak_tot, _ = _stats(tot)
    cur = _rows(res.current)
    w = max(1, int(round(FLUCTUATION_WINDOW / dt)))
    cur_rms, cur_peak, _ = _stats(cur)
    if w > 1:
        mean = np.empty_like(cur)
        _moving_mean_rows(cur, w, mean)
        fl_rms = _stats(cur, mean)[0]
    else:
        fl_rms = np.zeros(n)
    ten = _rows(res.tensions)
    t_max = np.max(ten, axis=1)
    t_min = np.min(ten, axis=1)
    sl = ten <= SLACK_TENSION
    events = np.sum(sl[:, 1:] & ~sl[:, :-1], axis=1) + sl[:, 0]
    slack_n = np.sum(sl, axis=1)
    slack = {f"cable{i + 1}": {"events": int(events[i]), "time": float(slack_n[i] * dt)}
             for i in range(n)}
    return {
        "scenario": res.scenario.name,
        "status": res.status,
        "duration": float(res.t[-1]),
        "samples": int(res.t.size),
        "rms_error": rms,
        "max_error": mx,
        "final_error": {**{f"l{i + 1}": float(last_l[i]) for i in range(n)},
                        "x": float(last_p[0]), "y": float(last_p[1]),
                        "theta": float(last_p[2])},
        "power": {
            "peak_mech_total": float(peak_tot[0]),
            "rms_mech_total": float(rms_tot[0]),
            "peak_elec_total": float(peak_tot[1]),
            "energy_elec": float(np.sum(etot) * dt),
        },
        "current": {
            "rms": {f"i{i + 1}": float(cur_rms[i]) for i in range(n)},
            "peak": {f"i{i + 1}": float(cur_peak[i]) for i in range(n)},
            "fluctuation": {f"i{i + 1}": float(fl_rms[i]) for i in range(n)},
        },
        "tension": {
            "max": {f"t{i + 1}": float(t_max[i]) for i in range(n)},
            "min": {f"t{i + 1}": float(t_min[i]) for i in range(n)},
        },
        "slack": slack,
        "feasibility": res.feasibility,
    }
