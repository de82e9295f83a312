"""The scripts in examples/ run as a new user would run them (short durations)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, cwd: Path, *args: str) -> str:
    env = os.environ | {"CABLESCAFFOLD_EXAMPLE_QUICK": "1", "MPLBACKEND": "Agg"}
    run = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout


def test_examples_folder_lists_the_scripts():
    assert {p.name for p in EXAMPLES.glob("*.py")} >= {
        "own_rig.py", "custom_path.py", "compare_controllers.py"}


def test_own_rig(tmp_path):
    out = _run("own_rig.py", tmp_path, "out")
    assert "rig 'heavy'" in out and "mass 0.3 kg" in out
    assert (tmp_path / "out" / "heavy.toml").is_file()
    assert (tmp_path / "out" / "figures" / "fig7_tracking.png").is_file()


def test_custom_path(tmp_path):
    out = _run("custom_path.py", tmp_path, "out")
    for name in ("rectangle", "half-circle"):
        assert f"scenario '{name}'" in out
        assert (tmp_path / "out" / name / "workspace_path.png").is_file()


@pytest.fixture(scope="module")
def controller_table(tmp_path_factory):
    return _run("compare_controllers.py", tmp_path_factory.mktemp("controllers"))


@pytest.mark.parametrize("controller", ["pi", "pi+ff", "pi+ff+tension"])
def test_compare_controllers(controller_table, controller):
    lines = controller_table.splitlines()
    assert lines[0].startswith("paper-test1, 2.0 s")
    rows = {line.split()[0]: line.split() for line in lines[2:] if line.strip()}
    assert controller in rows
    cells = rows[controller]
    assert len(cells) >= 8  # name, six RMS errors, slack
    # the printed figures are the simulation's, rounded to the printed micrometre
    from cablescaffold import simulate
    from cablescaffold.sim.scenario import load_scenario

    sc = load_scenario("paper-test1").with_(duration=2.0, controller=controller)
    rms = simulate(sc).metrics["rms_error"]
    for cell, key in zip(cells[1:7], ("l1", "l2", "l3", "l4", "x", "y"), strict=True):
        assert float(cell) == pytest.approx(rms[key] * 1e3, abs=5e-4), key
