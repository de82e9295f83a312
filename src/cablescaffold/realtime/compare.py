"""A run on a rig beside its simulation.

:func:`compare` loads a run folder (``cablescaffold run``'s ``timeseries.csv`` and
``metrics.json``) and a simulation of the same scenario and mode: a ``simulate`` folder, or,
without one, ``simulate`` run now with the firmware core in the loop
(``controller = "firmware"``, the run's reference mode). Besides the simulation's own
figures (true pose and geometric cord lengths) it computes the simulation *as the rig
measures it*: the cord lengths from its encoder counts, the pose by forward kinematics of
those, the currents through the same 10-bit sense ADC; so the run and the simulation are
compared like for like (a slack cord's encoder length is its unstretched length, not the
geometric one; the estimated pose inherits that).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import validate as V
from ..errors import InputError
from .run import measured_result, rig_config, run_metrics

__all__ = ["compare", "load_run", "load_simulation", "as_measured", "RMS_KEYS", "Comparison"]

RMS_KEYS = ("l1", "l2", "l3", "l4", "x", "y", "theta")


class Comparison(dict):
    """``run``, ``sim``, ``sim_measured`` (SimulationResults), their ``metrics``, and
    ``rows``: (key, run, sim, sim as measured, run / sim as measured or None, the reason
    there is no ratio or None)."""


def _run_columns(n: int) -> tuple[str, ...]:
    """The columns a run's (and a simulation's) timeseries.csv must have to be compared."""
    per = [f"{p}{i + 1}{s}" for i in range(n) for p, s in
           (("l", ""), ("l", "_ref"), ("q", ""), ("voltage", ""), ("current", ""))]
    return ("t", "x", "y", "theta", "x_ref", "y_ref", "theta_ref", *per)


def _sim_columns(n: int) -> tuple[str, ...]:
    return (*_run_columns(n), "vx", "vy", "omega",
            *(f"{p}{i + 1}" for i in range(n) for p in ("tension", "power")))


def _figures(m: dict, n: int, path: Path, label: str) -> dict:
    """The figures compared of a metrics.json (``rms_error`` of the cords and the pose,
    ``current.rms`` of the motors), each a finite number or None when absent; anything else
    is refused, naming the file and the key."""
    def table(obj, key, where):
        v = obj.get(key, {})
        if not isinstance(v, dict):
            raise InputError(f"{label}: '{path}' {where}{key} is {V.type_name(v)}, not a "
                             "table of figures", label)
        return v

    def number(tab, key, where):
        v = tab.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{label}: '{path}' {where}{key} is {V.short_repr(v)}, not a "
                             "finite number", label)
        return float(v)

    rms = table(m, "rms_error", "")
    rms_i = table(table(m, "current", ""), "rms", "current.")
    return {"rms_error": {k: number(rms, k, "rms_error.") for k in RMS_KEYS},
            "current": {"rms": {f"i{i + 1}": number(rms_i, f"i{i + 1}", "current.rms.")
                                for i in range(n)}}}


def _scenario(m: dict, path: Path):
    from ..sim.scenario import load_scenario

    src = m.get("scenario_source") or m.get("scenario")
    if not isinstance(src, str) or not src:
        raise InputError(f"RUN_DIR: '{path}' names no scenario (scenario_source or scenario)",
                         "RUN_DIR")
    mode = m.get("mode", "onboard")
    if mode not in ("onboard", "stream"):
        raise InputError(f"RUN_DIR: '{path}' mode is {V.short_repr(mode)}, not onboard or "
                         "stream", "RUN_DIR")
    return load_scenario(src).with_(controller="firmware", reference=mode)


def _samples(t: np.ndarray, sc, K: int, path: Path, label: str) -> np.ndarray:
    """The plan's sample of each row (t on the control grid of ``sc``, within its K + 1
    samples), or a refusal naming the file."""
    k = np.rint(t * sc.rate)
    off = np.abs(t * sc.rate - k) > 1e-6 * max(1.0, float(np.max(np.abs(k))))
    if np.any(off) or np.any(k < 0) or np.any(k > K):
        j = int(np.flatnonzero(off | (k < 0) | (k > K))[0])
        raise InputError(f"{label}: '{path}' line {j + 2}: t = {t[j]:.6g} s is not a sample "
                         f"of scenario '{sc.name}' (0 to {K / sc.rate:g} s at "
                         f"{sc.rate:g} Hz): a run of another scenario or rate?", label)
    return k.astype(np.int64)


def load_run(run_dir) -> tuple:
    """(SimulationResult, metrics, scenario, config, plan) of a run folder.

    Raises
    ------
    InputError
        A missing, unreadable or inconsistent file of the folder, named: no run_status, no
        scenario, a missing or non-finite column, a truncated or empty series, times off the
        scenario's control grid, figures of the wrong type.
    """
    from ..sim.result import SimulationResult

    d = Path(run_dir)
    mpath = d / "metrics.json"
    m = V.read_json_object(mpath, "RUN_DIR")
    if "run_status" not in m:
        raise InputError(f"RUN_DIR: '{d}' is not a run folder (its metrics.json has no "
                         "run_status: was it written by cablescaffold run?)", "RUN_DIR")
    sc = _scenario(m, mpath)
    n = sc.rig.n
    cols = V.read_series(d / "timeseries.csv", "RUN_DIR", required=_run_columns(n),
                         finite=_run_columns(n))
    figures = _figures(m, n, mpath, "RUN_DIR")
    cfg, _, _, ref = rig_config(sc)
    T = cols["t"].size

    def per(prefix, suffix=""):
        return np.column_stack([cols[f"{prefix}{i + 1}{suffix}"] for i in range(n)])

    nan = np.full((T, n), np.nan)
    k = _samples(cols["t"], sc, ref.t.size - 1, d / "timeseries.csv", "RUN_DIR")
    res = SimulationResult(
        t=cols["t"], pose=np.column_stack([cols[c] for c in ("x", "y", "theta")]),
        velocity=np.full((T, 3), np.nan),
        pose_ref=np.column_stack([cols[c] for c in ("x_ref", "y_ref", "theta_ref")]),
        velocity_ref=ref.velocity[k], lengths=per("l"), lengths_ref=per("l", "_ref"),
        tensions=nan, q=per("q"), qd=nan, voltage=per("voltage"), current=per("current"),
        duty=nan, power_mech=nan, power_elec=per("voltage") * per("current"),
        counts=per("q") * np.asarray(sc.rig.counts_per_radian, float), scenario=sc,
        status=str(m.get("status", "ok")), feasibility={})
    res.metrics = {**m, **figures}
    return res, res.metrics, sc, cfg, ref


def load_simulation(sim_dir, sc):
    """A simulate folder's time series as a SimulationResult of scenario ``sc``.

    Raises
    ------
    InputError
        A missing, unreadable or inconsistent file, named: a missing or non-finite column, a
        truncated or empty series, a simulation of another scenario or of another length,
        figures of the wrong type.
    """
    from ..control.reference import control_samples
    from ..sim.result import SimulationResult

    d = Path(sim_dir)
    mpath = d / "metrics.json"
    m = V.read_json_object(mpath, "SIM_DIR")
    n = sc.rig.n
    if m.get("scenario") != sc.name:
        raise InputError(f"SIM_DIR: '{mpath}' is a simulation of scenario "
                         f"{V.short_repr(m.get('scenario'))}, the run is of '{sc.name}'",
                         "SIM_DIR")
    cols = V.read_series(d / "timeseries.csv", "SIM_DIR", required=_sim_columns(n),
                         finite=_sim_columns(n))
    want = control_samples(sc.duration, sc.rate)
    if cols["t"].size != want:
        raise InputError(f"SIM_DIR: '{d / 'timeseries.csv'}' has {cols['t'].size} samples, "
                         f"scenario '{sc.name}' runs {want} ({sc.duration:g} s at "
                         f"{sc.rate:g} Hz): a simulation of another length", "SIM_DIR")
    _samples(cols["t"], sc, want - 1, d / "timeseries.csv", "SIM_DIR")
    figures = _figures(m, n, mpath, "SIM_DIR")

    def per(prefix, suffix=""):
        return np.column_stack([cols[f"{prefix}{i + 1}{suffix}"] for i in range(n)])

    q = per("q")
    volt = per("voltage")
    feas = m.get("feasibility", {})
    res = SimulationResult(
        t=cols["t"], pose=np.column_stack([cols[c] for c in ("x", "y", "theta")]),
        velocity=np.column_stack([cols[c] for c in ("vx", "vy", "omega")]),
        pose_ref=np.column_stack([cols[c] for c in ("x_ref", "y_ref", "theta_ref")]),
        velocity_ref=np.zeros((cols["t"].size, 3)), lengths=per("l"),
        lengths_ref=per("l", "_ref"), tensions=per("tension"), q=q, qd=np.zeros_like(q),
        voltage=volt, current=per("current"), duty=volt / np.asarray(sc.rig.max_voltage),
        power_mech=per("power"), power_elec=volt * per("current"),
        counts=np.floor(q * np.asarray(sc.rig.counts_per_radian, float)), scenario=sc,
        status=str(m.get("status", "ok")), feasibility=feas if isinstance(feas, dict) else {})
    res.metrics = {**m, **figures}
    return res


def as_measured(sim, sc, cfg, ref=None):
    """The simulation as the rig measures it: encoder lengths, FK pose, sense-ADC currents
    (the same :func:`~.run.measured_result` as a run). ``ref``: the run's plan
    (:func:`~.run.rig_config`'s), planned here when not given."""
    if ref is None:
        from ..control import plan

        ref = plan(sc.rig, sc.trajectory, sc.rate, duration=sc.duration, controller=sc.plan,
                   tension_set=sc.tension_set, pretension=sc.pretension)
    k = np.rint(sim.t * sc.rate).astype(np.int64)
    cab = sorted(cfg["cables"], key=lambda c: int(c["index"]))
    cpm = np.array([c["cpm"] for c in cab])
    levels = np.array([c["levels"] for c in cab], float)
    per_amp = np.array([1023.0 * c["r_sense"] / c["adc_vref"] for c in cab])
    counts = sim.counts - sim.counts[0]
    # the firmware's reference is the plan's encoder lengths (the geometric ones but for the
    # stretch a feed-forward plan compensates), in counts from home
    enc = ref.encoder_lengths[np.minimum(k, len(ref.encoder_lengths) - 1)]
    refc = (ref.lengths[0] - enc) * cpm
    pwm = np.rint(sim.voltage / np.array([c["vmax"] for c in cab]) * levels)
    adc = np.clip(np.rint(np.abs(sim.current) * per_amp), 0, 1023)
    return measured_result(sc, ref, cfg, k, counts, refc, pwm, adc, ref.pose[0], sim.status)


def _ratio(run, sim) -> tuple:
    """run / sim as measured, and why there is none (None, reason) when it has no meaning."""
    if run is None or sim is None or not (math.isfinite(run) and math.isfinite(sim)):
        return None, "a figure is missing"
    if sim == 0.0:
        return None, "the simulation's figure is zero"
    return run / sim, None


def compare(run_dir, sim_dir=None, progress=None) -> Comparison:
    """A run beside its simulation (simulated now when ``sim_dir`` is None)."""
    run, rm, sc, cfg, ref = load_run(run_dir)
    if sim_dir is None:
        from ..sim import simulate

        sim = simulate(sc, force=True, progress=progress)
    else:
        sim = load_simulation(sim_dir, sc)
    meas = as_measured(sim, sc, cfg, ref)
    mm = run_metrics(meas, {})
    sim_m = sim.metrics
    rows = []
    for key in RMS_KEYS:
        r, s, sm = (rm["rms_error"].get(key), sim_m["rms_error"].get(key),
                    mm["rms_error"].get(key))
        rows.append((key, r, s, sm, *_ratio(r, sm)))
    for i in range(sc.rig.n):
        key = f"i{i + 1}"
        r, s, sm = (rm["current"]["rms"].get(key), sim_m["current"]["rms"].get(key),
                    mm["current"]["rms"].get(key))
        rows.append((f"I{i + 1}", r, s, sm, *_ratio(r, sm)))
    return Comparison(run=run, sim=sim, sim_measured=meas, run_metrics=rm, sim_metrics=sim_m,
                      sim_measured_metrics=mm, rows=rows, scenario=sc)
