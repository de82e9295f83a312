"""The figures of the built-in scenarios do not move by accident.

Recorded in ``tests/data/scenario_figures.json`` before the house issue's refactor; every
scenario with every controller must give them again to 1e-12 relative (the refactor changed no
arithmetic; 1e-12 leaves room for a reordered sum of ~1e4 terms, not for a change of physics).
This is a regression guard, not a validation: the physics is validated against the laws it
must obey in test_dynamics.py, test_simulation.py and test_mujoco.py.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import cablescaffold as cs
from cablescaffold.sim.scenario import load_scenario

DATA = Path(__file__).parent / "data" / "scenario_figures.json"
RTOL = 1e-12
CASES = [k for k in json.loads(DATA.read_text()) if not k.startswith("_")]


def figures(case: str) -> dict:
    scenario, controller = case.split("/")
    m = cs.simulate(load_scenario(scenario).with_(controller=controller), force=True).metrics
    out = {g: m[g] for g in ("rms_error", "max_error", "final_error")}
    out["current_rms"] = m["current"]["rms"]
    out["slack_events"] = {c: v["events"] for c, v in m["slack"].items()}
    return out


@pytest.mark.parametrize("case", CASES)
def test_scenario_figures_unchanged(case):
    want = json.loads(DATA.read_text())[case]
    got = figures(case)
    for group, values in want.items():
        for key, v in values.items():
            assert got[group][key] == pytest.approx(v, rel=RTOL, abs=1e-300), (group, key)


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    data = json.loads(DATA.read_text())
    data |= {case: figures(case) for case in CASES}
    DATA.write_text(json.dumps(data, indent=1, sort_keys=True))
