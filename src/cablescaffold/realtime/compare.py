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

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .run import measured_result, rig_config, run_metrics

__all__ = ["compare", "load_run", "load_simulation", "as_measured", "RMS_KEYS", "Comparison"]

RMS_KEYS = ("l1", "l2", "l3", "l4", "x", "y", "theta")


class Comparison(dict):
    """``run``, ``sim``, ``sim_measured`` (SimulationResults), their ``metrics``, and
    ``rows``: (key, run, sim, sim as measured, run / sim as measured)."""


def _read_csv(path: Path) -> dict:
    try:
        with path.open(newline="") as f:
            r = csv.reader(f)
            names = next(r)
            rows = [list(map(float, row)) for row in r if len(row) == len(names)]
    except (OSError, StopIteration, ValueError) as exc:
        raise InputError(f"cannot read '{path}': {exc}", "RUN_DIR") from None
    data = np.array(rows, float).reshape(len(rows), len(names))
    return {k: data[:, j] for j, k in enumerate(names)}


def _read_metrics(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read '{path}': {exc}", "RUN_DIR") from None


def _scenario(m: dict):
    from ..sim.scenario import load_scenario

    src = m.get("scenario_source") or m.get("scenario")
    return load_scenario(src).with_(controller="firmware", reference=m.get("mode", "onboard"))


def load_run(run_dir) -> tuple:
    """(SimulationResult, metrics, scenario, config, plan) of a run folder."""
    from ..sim.result import SimulationResult

    d = Path(run_dir)
    m = _read_metrics(d / "metrics.json")
    if "run_status" not in m:
        raise InputError(f"RUN_DIR: '{d}' is not a run folder (its metrics.json has no "
                         "run_status: was it written by cablescaffold run?)", "RUN_DIR")
    cols = _read_csv(d / "timeseries.csv")
    sc = _scenario(m)
    cfg, _, _, ref = rig_config(sc)
    n = sc.rig.n
    T = cols["t"].size

    def per(prefix, suffix=""):
        return np.column_stack([cols[f"{prefix}{i + 1}{suffix}"] for i in range(n)]) \
            if T else np.zeros((0, n))

    nan = np.full((T, n), np.nan)
    k = np.rint(cols["t"] * sc.rate).astype(np.int64)
    res = SimulationResult(
        t=cols["t"], pose=np.column_stack([cols[c] for c in ("x", "y", "theta")]),
        velocity=np.full((T, 3), np.nan),
        pose_ref=np.column_stack([cols[c] for c in ("x_ref", "y_ref", "theta_ref")]),
        velocity_ref=ref.velocity[k], lengths=per("l"), lengths_ref=per("l", "_ref"),
        tensions=nan, q=per("q"), qd=nan, voltage=per("voltage"), current=per("current"),
        duty=nan, power_mech=nan, power_elec=per("voltage") * per("current"),
        counts=per("q") * np.asarray(sc.rig.counts_per_radian, float), scenario=sc,
        status=m.get("status", "ok"), feasibility={})
    res.metrics = m
    return res, m, sc, cfg, ref


def load_simulation(sim_dir, sc):
    """A simulate folder's time series as a SimulationResult of scenario ``sc``."""
    from ..sim.result import SimulationResult

    d = Path(sim_dir)
    cols = _read_csv(d / "timeseries.csv")
    m = _read_metrics(d / "metrics.json")
    n = sc.rig.n

    def per(prefix, suffix=""):
        return np.column_stack([cols[f"{prefix}{i + 1}{suffix}"] for i in range(n)])

    try:
        q = per("q")
        volt = per("voltage")
        res = SimulationResult(
            t=cols["t"], pose=np.column_stack([cols[c] for c in ("x", "y", "theta")]),
            velocity=np.column_stack([cols[c] for c in ("vx", "vy", "omega")]),
            pose_ref=np.column_stack([cols[c] for c in ("x_ref", "y_ref", "theta_ref")]),
            velocity_ref=np.zeros((cols["t"].size, 3)), lengths=per("l"),
            lengths_ref=per("l", "_ref"), tensions=per("tension"), q=q, qd=np.zeros_like(q),
            voltage=volt, current=per("current"), duty=volt / np.asarray(sc.rig.max_voltage),
            power_mech=per("power"), power_elec=volt * per("current"),
            counts=np.floor(q * np.asarray(sc.rig.counts_per_radian, float)), scenario=sc,
            status=m.get("status", "ok"), feasibility=m.get("feasibility", {}))
    except KeyError as exc:
        raise InputError(f"SIM_DIR: '{d}/timeseries.csv' has no column {exc} (is it a "
                         "simulate folder?)", "SIM_DIR") from None
    res.metrics = m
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
        r, s, sm = (rm.get("rms_error", {}).get(key), sim_m["rms_error"].get(key),
                    mm["rms_error"].get(key))
        rows.append((key, r, s, sm, r / sm if r is not None and sm else float("nan")))
    for i in range(sc.rig.n):
        key = f"i{i + 1}"
        r, s, sm = (rm.get("current", {}).get("rms", {}).get(key),
                    sim_m["current"]["rms"][key], mm["current"]["rms"][key])
        rows.append((f"I{i + 1}", r, s, sm, r / sm if r is not None and sm else float("nan")))
    return Comparison(run=run, sim=sim, sim_measured=meas, run_metrics=rm, sim_metrics=sim_m,
                      sim_measured_metrics=mm, rows=rows, scenario=sc)
