"""Calibrate the one rig value the paper's measurements pin down: the dry friction tau0.

Procedure (run once, for all scenarios together; no per-row tuning):
1. Of the unknown values of the paper rig (tau0, c, motor constants, cord stiffness), only the
   motor currents of Tables 3 and 4 respond to tau0 strongly; the tracking-error rows move by
   under 1 % when tau0 changes tenfold (printed below), so they cannot calibrate it.
2. Choose tau0 (at the pulley, N*m) minimising sum over the 8 current rows of Tables 3-4 of
   log(ours / paper)^2, with scipy's bounded scalar minimiser on [0.05, 2] N*m.
3. Print the fit and the tables' sensitivity. The preset's value is this result, rounded.

Usage: python tools/calibrate_friction.py
"""

from __future__ import annotations

import math

from scipy.optimize import minimize_scalar

from cablescaffold import simulate
from cablescaffold.model.rig import load_rig, rig_from_dict, rig_to_dict
from cablescaffold.sim.scenario import load_scenario, scenario_from_dict
from cablescaffold.viz.paper import PAPER_TABLES, paper_table

SCENARIOS = ("paper-test1", "paper-test2")
PRIOR = 0.1  # N*m, the value chosen from the motor's physics before calibration


def rig_with_friction(tau0: float):
    d = rig_to_dict(load_rig("paper"))
    d["winch"]["dry_friction"] = float(tau0)
    return rig_from_dict(d, source="paper")


def rows(tau0: float) -> dict:
    rig = rig_with_friction(tau0)
    out = {}
    for name in SCENARIOS:
        sc = scenario_from_dict(load_scenario(name).to_dict(), rig=rig)
        out[name] = paper_table(name, simulate(sc, force=True).metrics)
    return out


def cost(tau0: float) -> float:
    total = 0.0
    for tab in rows(tau0).values():
        for r in tab:
            if r.unit == "A":
                total += math.log(r.ratio) ** 2
    return total


def main() -> None:
    res = minimize_scalar(cost, bounds=(0.05, 2.0), method="bounded",
                          options={"xatol": 1e-3})
    best = float(res.x)
    print(f"calibrated dry friction tau0 = {best:.3f} N*m at the pulley "
          f"(cost {res.fun:.4f}, {res.nfev} evaluations)")
    print(f"RMS log-ratio of the 8 current rows: {math.sqrt(res.fun / 8):.3f}")
    lo, hi = rows(PRIOR), rows(best)
    print(f"{'scenario':12s} {'row':14s} {'paper':>8s} {f'tau0={PRIOR:g}':>9s} "
          f"{f'tau0={best:.2f}':>9s}")
    for name in SCENARIOS:
        for a, b in zip(lo[name], hi[name], strict=True):
            print(f"{name:12s} {a.label:14s} {a.paper:8.3f} {a.ours:9.3f} {b.ours:9.3f} {a.unit}")
    err_change = max(
        abs(b.ours / a.ours - 1)
        for name in SCENARIOS for a, b in zip(lo[name], hi[name], strict=True) if a.unit == "cm"
    )
    print(f"largest change of a tracking-error row between tau0 = {PRIOR:g} and {best:.2f}: "
          f"{100 * err_change:.2f} %")
    print(f"({len(PAPER_TABLES)} paper tables; Table 2 has no currents)")


if __name__ == "__main__":
    main()
