"""The firmware core's controller in the simulator (software in the loop,
``controller.type = "firmware"``): the host build of the C core replaces the numba PI against
the same plant.

The two run the same law on the same plan; they differ only in float32 arithmetic, in the
core's own float32 trapezoid and inverse kinematics (on board) or the streamed set points
rounded to float32 counts, and in the current-sense ADC (which the position loop does not
read). Measured: every RMS row within 0.15 % of the numba PI's on the three built-in
scenarios; the test allows 1 % (the issue's target is 5 %).
"""

from __future__ import annotations

import numpy as np
import pytest

import cablescaffold as cs
from cablescaffold.cli import main
from cablescaffold.errors import ScenarioError
from cablescaffold.sim.scenario import load_scenario, scenario_from_dict

RTOL = 0.01


@pytest.fixture(scope="module")
def numba_runs():
    return {s: cs.simulate(s) for s in ("paper-test1", "paper-test2")}


@pytest.mark.parametrize("reference", ["onboard", "stream"])
@pytest.mark.parametrize("scenario", ["paper-test1", "paper-test2"])
def test_firmware_matches_the_numba_pi(numba_runs, scenario, reference):
    base = numba_runs[scenario]
    fw = cs.simulate(load_scenario(scenario).with_(controller="firmware", reference=reference))
    assert fw.status == "ok" and fw.t.shape == base.t.shape
    for k, v in base.metrics["rms_error"].items():
        assert fw.metrics["rms_error"][k] == pytest.approx(v, rel=RTOL), k
    for k, v in base.metrics["current"]["rms"].items():
        assert fw.metrics["current"]["rms"][k] == pytest.approx(v, rel=RTOL), k
    # the duties are the PI's PWM levels; the same law gives the same levels nearly always
    levels = float(base.rig.pwm_resolution[0])
    assert np.all(fw.duty * levels == np.rint(fw.duty * levels))
    same = np.mean(fw.duty == base.duty)
    assert same > 0.9, same


@pytest.mark.parametrize("change, field", [
    (dict(controller="firmware", rate=5000.0), "controller.rate"),
    (dict(controller="firmware", reference="sideways"), "controller.reference"),
], ids=["rate-beyond-the-mcu", "unknown-reference"])
def test_firmware_scenario_refusals(change, field):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-test1").with_(**change)
    assert info.value.field == field


def test_onboard_needs_a_trapezoid():
    d = load_scenario("paper-test1").to_dict()
    d["trajectory"] = {"type": "waypoints", "points": [[0.3, 0.2, 0.0], [0.3, 0.3, 0.0]],
                       "v_max": 0.05, "a_max": 0.1}
    d["controller"] |= {"type": "firmware", "reference": "onboard"}
    with pytest.raises(ScenarioError, match="needs reference = \"stream\"") as info:
        scenario_from_dict(d)
    assert info.value.field == "controller.reference"
    d["controller"]["reference"] = "stream"
    res = cs.simulate(scenario_from_dict(d).with_(duration=1.0))
    assert res.status == "ok"
    assert res.metrics["rms_error"]["y"] < 2e-3  # follows a streamed 0.1 m line


def test_firmware_drives_four_cables_only():
    from cablescaffold.model.rig import rig_from_dict, rig_to_dict

    d = rig_to_dict(cs.load_rig("paper"))
    d["cables"]["anchors"] = [*d["cables"]["anchors"], [0.3, 0.7]]
    d["cables"]["attachments"] = [*d["cables"]["attachments"], [0.0, 0.014]]
    rig5 = rig_from_dict(d, source="five")
    with pytest.raises(ScenarioError, match="the firmware drives 4 cables") as info:
        scenario_from_dict(load_scenario("paper-test1").to_dict(), rig=rig5).with_(
            controller="firmware")
    assert info.value.field == "controller.type"


def test_cli_simulate_with_the_firmware(tmp_path, capsys, monkeypatch):
    out = tmp_path / "fw"
    monkeypatch.setattr("sys.argv", ["cablescaffold", "simulate", "paper-test2", "--controller",
                                     "firmware", "--reference", "stream", "--no-figures",
                                     "--out", str(out)])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code in (0, None)
    assert (out / "timeseries.csv").is_file() and (out / "metrics.json").is_file()
    assert "scenario 'paper-test2'" in capsys.readouterr().out
