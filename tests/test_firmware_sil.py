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
    (dict(controller="firmware", plan="pi+ff"), "controller.plan"),
    (dict(controller="pi", plan="pi+ff+tension"), "controller.plan"),
    (dict(controller="firmware", reference="stream", plan="pid"), "controller.plan"),
], ids=["rate-beyond-the-mcu", "unknown-reference", "feed-forward-on-board",
        "plan-without-firmware", "unknown-plan"])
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


def test_firmware_streams_the_feed_forward():
    """plan = "pi+ff": the model feed-forward streamed as PWM levels with each set point;
    the same law as the numba pi+ff (measured: every RMS row within 0.1 %)."""
    sc = load_scenario("paper-test1")
    base = cs.simulate(sc.with_(controller="pi+ff"))
    fw = cs.simulate(sc.with_(controller="firmware", reference="stream", plan="pi+ff"))
    for k, v in base.metrics["rms_error"].items():
        assert fw.metrics["rms_error"][k] == pytest.approx(v, rel=RTOL), k


def test_firmware_holds_the_redundant_cable_by_its_current():
    """plan = "pi+ff+tension" on paper-test1 (inside the wrench-closure workspace): the core
    holds the redundant cable with its current loop and no cord goes slack, where the plain
    PI slackens cords. Against the numba pi+ff+tension with the same 10-bit current sense the
    RMS rows agree within 50 %, not to 1 %: the numba law reads the signed current, the core
    the sense resistor's |i| in a direction it infers (measured: rows 0.68 to 1.0 of the
    numba law's)."""
    from cablescaffold import protocol as P

    sc = load_scenario("paper-test1")
    step = P.ADC_VREF / P.ADC_FULL_SCALE / P.R_SENSE
    base = cs.simulate(sc.with_(controller="pi+ff+tension", current_resolution=step))
    fw = cs.simulate(sc.with_(controller="firmware", reference="stream", plan="pi+ff+tension"))
    plain = cs.simulate(sc.with_(controller="firmware", reference="stream"))
    slack = lambda r: sum(v["events"] for v in r.metrics["slack"].values())  # noqa: E731
    assert fw.status == "ok"
    assert slack(fw) == 0 and slack(base) == 0 and slack(plain) > 0, slack(plain)
    for k, v in base.metrics["rms_error"].items():
        assert 1 / 1.5 < fw.metrics["rms_error"][k] / v < 1.5, (k, fw.metrics["rms_error"][k], v)
    assert min(fw.metrics["tension"]["min"].values()) > 0.0


def test_stream_plan_holds_one_cable_by_its_current():
    from cablescaffold.control import CordController, plan
    from cablescaffold.firmware_host import stream_plan

    sc = load_scenario("paper-test1")
    ref = plan(sc.rig, sc.trajectory, sc.rate, controller="pi+ff+tension",
               tension_set=sc.tension_set, pretension=sc.pretension)
    ctrl = CordController(sc.rig, ref, sc.rate, sc.kp, sc.ki, sc.gain_units)
    sp = stream_plan(ctrl.tables, ctrl.params)
    p, t = ctrl.params, ctrl.tables
    held = t.mode != 0
    k = int(np.argmax(held.any(axis=1)))
    c = int(np.argmax(held[k]))
    assert sp["tension"][k] == c + 1 and sp["iset"][k] == t.current_ff[k, c]
    v = p.R[c] * t.current_ff[k, c] + p.Ke_out[c] * t.rate[k, c]
    assert sp["ff"][k, c] == pytest.approx(v * p.levels[c] / p.vmax[c])
    other = (c + 1) % 4
    assert sp["ff"][k, other] == pytest.approx(t.voltage_ff[k, other] * p.levels[other]
                                               / p.vmax[other])
    two = t._replace(mode=np.ones_like(t.mode))
    with pytest.raises(ValueError, match="holds 4 cables by their current"):
        stream_plan(two, p)


def test_a_run_streams_the_scenarios_plan():
    """On the rig (realtime.run): rig_config plans controller.plan, and stream_of gives the
    stream its feed-forward and tension-held cable; the on-board MOVE refuses such a plan."""
    from cablescaffold.realtime.run import rig_config, stream_of

    sc = load_scenario("paper-test1").with_(controller="firmware", reference="stream",
                                            plan="pi+ff+tension")
    cfg, crc, ctrl, ref = rig_config(sc)
    st = stream_of(ctrl)
    assert st["c_ref"].shape == ref.encoder_lengths.shape
    assert np.all(st["tension"] > 0) and np.any(st["ff"] != 0)
    assert all(c["ke"] > 0 for c in cfg["cables"])
    plain = stream_of(rig_config(sc.with_(plan="pi"))[2])
    assert np.all(plain["tension"] == 0) and np.all(plain["ff"] == 0)
    with pytest.raises(ScenarioError, match="needs reference = \"stream\""):
        sc.with_(reference="onboard")


@pytest.mark.parametrize("argv, opt", [
    (["--controller", "pi", "--plan", "pi+ff"], "--plan"),
    (["--controller", "firmware", "--plan", "pi+ff"], "--plan"),
    (["--controller", "firmware", "--reference", "sideways"], "--reference"),
], ids=["plan-without-firmware", "plan-on-board", "bad-reference"])
def test_cli_simulate_names_the_option(tmp_path, capsys, monkeypatch, argv, opt):
    monkeypatch.setattr("sys.argv", ["cablescaffold", "simulate", "paper-test1", *argv,
                                     "--no-figures", "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {opt}: ") and "Traceback" not in err, err


def test_a_plan_on_board_is_refused_before_the_port(tmp_path):
    """run: a scenario that streams a feed-forward plan, asked on board, is refused naming
    the flag, before any port is opened; without a flag the scenario's reference is used."""
    from cablescaffold.realtime.run import RunError, run_scenario

    d = load_scenario("paper-test1").to_dict()
    d["controller"] |= {"type": "firmware", "reference": "stream", "plan": "pi+ff"}
    sc = scenario_from_dict(d)
    with pytest.raises(RunError, match="--onboard: controller.plan") as info:
        run_scenario(sc, "/dev/no-such-port-cs", tmp_path / "o", mode="onboard")
    assert info.value.field == "--onboard"
    # mode None takes the scenario's "stream": it gets as far as the port
    with pytest.raises(Exception, match="no-such-port-cs"):
        run_scenario(sc, "/dev/no-such-port-cs", tmp_path / "o", mode=None)
