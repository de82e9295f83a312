"""Identification of the winches from a run's logs (cablescaffold.studies.identify): simulated
runs of rigs whose friction and damping are changed (tau0 x 0.5, c x 3) are recovered within
10 %, the motor's R and Kt within 1 %; the rig file written carries the values and their
notes; bad run folders are refused naming the argument."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cablescaffold as cs
from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario
from cablescaffold.studies import StudyError
from cablescaffold.studies.identify import identify_run

RIG = cs.load_rig("paper")
CHANGED = RIG.with_(dry_friction=RIG.dry_friction * 0.5,
                    viscous_damping=RIG.viscous_damping * 3.0)


@pytest.fixture(scope="module", params=["paper-sim", "paper-test1"])
def run_dir(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    simulate(load_scenario(request.param).with_(rig=CHANGED)).write(d)
    return d


def test_friction_and_damping_recovered_within_10_percent(run_dir, tmp_path):
    """The issue's criterion. Measured: tau0 within 0.3 %, c within 7.3 % (paper-test1, whose
    cord 4 goes slack) and 4.1 % (paper-sim)."""
    out = tmp_path / "identified.toml"
    res = identify_run(run_dir, rig="paper", out=out)
    tau0 = np.array([f.value for f in res.fits["dry_friction"]])
    c = np.array([f.value for f in res.fits["viscous_damping"]])
    np.testing.assert_allclose(tau0, CHANGED.dry_friction, rtol=0.10)
    np.testing.assert_allclose(c, CHANGED.viscous_damping, rtol=0.10)
    # the rig file holds them, with a note each
    back = cs.load_rig(out)
    np.testing.assert_array_equal(back.dry_friction, tau0)
    np.testing.assert_array_equal(back.viscous_damping, c)
    assert back.notes["winch.dry_friction"].startswith("identified: cablescaffold identify")
    assert "95%" in back.notes["winch.viscous_damping"]
    # both constant-speed and accelerating blocks were used
    assert min(res.segments["constant_speed"]) > 10 and min(res.segments["accelerating"]) > 5


def test_intervals_come_from_the_residuals(run_dir):
    res = identify_run(run_dir, rig="paper")
    for f in res.fits["dry_friction"]:
        # positive and narrow: hundreds of blocks of 0.1 s
        assert 0 < f.half_width < 0.01 * f.value
        lo, hi = f.interval
        assert lo < f.value < hi


def test_motor_resistance_and_torque_constant(run_dir):
    """The electrical equation V = R i + N Ke q' holds block by block up to L di/dt and the
    sampling of the current (measured: R within 0.4 %, Ke within 0.2 %)."""
    res = identify_run(run_dir, rig="paper", motor=True)
    R = np.array([f.value for f in res.fits["resistance"]])
    Kt = np.array([f.value for f in res.fits["torque_constant"]])
    np.testing.assert_allclose(R, RIG.resistance, rtol=0.01)
    np.testing.assert_allclose(Kt, RIG.torque_constant, rtol=0.01)
    np.testing.assert_array_equal(res.rig.back_emf_constant, res.rig.torque_constant)
    np.testing.assert_allclose([f.value for f in res.fits["dry_friction"]],
                               CHANGED.dry_friction, rtol=0.10)


@pytest.mark.parametrize("content, match", [
    (None, "not found"),
    ("t,x\n", "at least 10 rows"),
    ("t,x,y,theta\n" + "\n".join(f"{i},0,0,0" for i in range(20)), "no column 'current1'"),
], ids=["missing", "too-short", "no-currents"])
def test_bad_run_folder(tmp_path, content, match):
    if content is not None:
        (tmp_path / "timeseries.csv").write_text(content)
    with pytest.raises(StudyError, match=match) as exc:
        identify_run(tmp_path, rig="paper")
    assert exc.value.field == "RUN_DIR"


def test_cli_identify(run_dir, tmp_path):
    out = tmp_path / "rig.toml"
    p = subprocess.run([sys.executable, "-m", "cablescaffold.cli", "identify", str(run_dir),
                        "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "dry_friction" in p.stdout and out.exists()
    bad = subprocess.run([sys.executable, "-m", "cablescaffold.cli", "identify", str(run_dir),
                          "--out", str(tmp_path / "rig.txt")], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and bad.stderr.startswith("error: --out")
