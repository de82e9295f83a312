"""Fuzz: seeded mutations of the preset rig file and of the built-in scenarios, through the
Python API and the command line (in process). Every case either works or is refused with the
package's own InputError (one ``error:`` line and exit code 2 on the command line): never
another exception, a traceback, or a result with NaN in it.

The mutations are the classes of a hostile campaign: wrong TOML types, huge / NaN / infinite /
negative / tiny numbers, integers too large for C, deep nesting, bytes that are not UTF-8,
truncated files, coincident points, very long strings, removed keys.
"""

from __future__ import annotations

import math
import random
import re
import sys
from importlib import resources

import numpy as np
import pytest

import cablescaffold.cli as cli
from cablescaffold.errors import InputError
from cablescaffold.model.rig import load_rig
from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario, scenario_names

RIG_TEXT = resources.files("cablescaffold.model").joinpath("presets", "paper.toml").read_text()
SCENARIO_TEXT = {name: resources.files("cablescaffold.sim").joinpath("scenarios",
                                                                     f"{name}.toml").read_text()
                 for name in scenario_names()}

# Values put in place of a value: each class the campaign found, and ordinary ones (so that
# some mutants stay valid and run).
VALUES = [
    "1e400", "-1e400", "nan", "inf", "-inf", "-1.0", "0", "0.0", "1e308", "1e-308", "5e-324",
    str(2**70), str(2**63), str(-(2**63)), str(2**31), "-5", '"x"', "[1, 2]", "true",
    "{a = 1}", "[]", '"' + "a" * 5000 + '"', "1e9", "1e-12", "1e20", "1e-20", "1", "2", "3",
    "4", '"motor"', '"pulley"', "[0.0, 0.0]", "1979-05-27", "[[0.0, 0.0], [0.0, 0.0], "
    "[0.0, 0.0], [0.0, 0.0]]", "[[0.05, 0.01], [0.05, 0.01], [-0.05, -0.01], [0.05, -0.01]]",
    "1e150", "1e-150", "0.5", "0.05", "2000.0", "1e-3", "1e-6",
]


def _value_lines(text: str) -> list[int]:
    return [i for i, line in enumerate(text.splitlines()) if re.match(r"^[A-Za-z_]+\s*=", line)]


def mutate(text: str, rng: random.Random) -> bytes:
    """One hostile variant of a TOML file's text."""
    lines = text.splitlines()
    r = rng.random()
    if r < 0.70:  # replace one to three values
        for _ in range(rng.choice([1, 1, 1, 2, 3])):
            i = rng.choice(_value_lines("\n".join(lines)))
            key = lines[i].split("=")[0].strip()
            lines[i] = f"{key} = {rng.choice(VALUES)}"
        return "\n".join(lines).encode()
    if r < 0.75:  # remove a key
        del lines[rng.choice(_value_lines(text))]
        return "\n".join(lines).encode()
    if r < 0.82:  # deep nesting: arrays, inline tables, dotted keys
        d = rng.choice([40, 600, 10_000])
        extra = rng.choice(["zz = " + "[" * d + "]" * d, "zz = " + "{a=" * d + "1" + "}" * d,
                            "a." * d + "b = 1"])
        return (text + "\n" + extra + "\n").encode()
    if r < 0.88:  # bytes that are not UTF-8
        b = bytearray(text.encode())
        for _ in range(rng.choice([1, 5])):
            b[rng.randrange(len(b))] = rng.choice([0xFF, 0xC3, 0x80, 0xFE, rng.randrange(256)])
        return bytes(b)
    if r < 0.94:  # truncated
        return text.encode()[: rng.randrange(len(text))]
    if r < 0.97:  # UTF-16
        return text.encode("utf-16")
    return (text + "\n# " + "#" * rng.choice([1000, 2_000_000]) + "\n").encode()  # huge


def _cases(seed: int, count: int) -> list[bytes]:
    rng = random.Random(seed)
    return [mutate(RIG_TEXT, rng) for _ in range(count)]


RIG_CASES = 150
SCENARIO_CASES = 240
CLI_CASES = 150


@pytest.mark.parametrize("chunk", range(3))
def test_mutated_rig_files_load_or_raise_input_error(tmp_path, chunk):
    for k, data in enumerate(_cases(1000 + chunk, RIG_CASES // 3)):
        path = tmp_path / f"rig{k}.toml"
        path.write_bytes(data)
        try:
            rig = load_rig(path)
        except InputError as exc:
            assert str(exc) and "\n" not in str(exc).strip()
            continue
        # accepted: every derived quantity is finite
        for v in (rig.winch_inertia, rig.counts_per_meter, rig.t_max, rig.weight,
                  rig.output_torque_constant, rig.max_voltage):
            assert np.all(np.isfinite(v)), (data[:200], v)


def _scenario_case(rng: random.Random, tmp_path, k: int):
    name = rng.choice(sorted(SCENARIO_TEXT))
    path = tmp_path / f"sc{k}.toml"
    path.write_bytes(mutate(SCENARIO_TEXT[name], rng))
    return path


@pytest.mark.parametrize("chunk", range(3))
def test_mutated_scenarios_run_or_raise_input_error(tmp_path, chunk):
    rng = random.Random(2000 + chunk)
    for k in range(SCENARIO_CASES // 3):
        path = _scenario_case(rng, tmp_path, k)
        try:
            sc = load_scenario(path)
            # a short stretch of the run: the budgets were checked for the whole run; this
            # exercises planning, the workspace check and the loop on the mutated values
            res = simulate(sc.with_(duration=min(sc.duration, 0.3)), force=True)
        except InputError as exc:  # SimulationDiverged is one too
            assert str(exc)
            continue
        assert np.all(np.isfinite(res.pose))
        for v in res.metrics["rms_error"].values():
            assert math.isfinite(v)


def _run_main(monkeypatch, capsys, args: list[str]) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["cablescaffold", *args])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out, err = capsys.readouterr()
    return info.value.code, out, err


CLI_NUMBERS = ["1e400", "nan", "inf", "-inf", "1e308", str(2**70), "abc", "", "0x10", "1_0",
               "0.3", "0.35", "0", "-0.1", "1e-320", "-", "9" * 500]


def test_mutated_command_lines(tmp_path, monkeypatch, capsys):
    rng = random.Random(3000)
    for k in range(CLI_CASES):
        rig_path = tmp_path / f"r{k}.toml"
        rig_path.write_bytes(mutate(RIG_TEXT, rng) if rng.random() < 0.5 else RIG_TEXT.encode())
        pick = rng.randrange(5)
        if pick == 0:
            args = ["ik", *[rng.choice(CLI_NUMBERS) for _ in range(3)], "--rig", str(rig_path)]
        elif pick == 1:
            args = ["tensions", *[rng.choice(CLI_NUMBERS) for _ in range(3)], "--rig",
                    str(rig_path)]
        elif pick == 2:
            args = ["fk", *[rng.choice(CLI_NUMBERS) for _ in range(4)], "--rig", str(rig_path)]
        elif pick == 3:
            args = ["rig", "show", str(rig_path), *rng.choice([[], ["--toml"], ["--json"]])]
        else:
            sc_path = _scenario_case(rng, tmp_path, k)
            text = sc_path.read_bytes()
            if b"duration" not in text:  # keep the valid runs short
                sc_path.write_bytes(text.replace(b"settle = 0.5", b"duration = 0.2"))
            out_dir = tmp_path / f"out{k}"
            args = ["simulate", str(sc_path), "--no-figures", "--force", "--out", str(out_dir)]
        if rng.random() < 0.5 and pick in (0, 1):
            args.append("--deg")
        code, out, err = _run_main(monkeypatch, capsys, args)
        assert code in (0, 2), (args, err)
        assert "Traceback" not in err
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), (args, err)
            assert out == ""
        else:
            assert not re.search(r"\bnan\b|\binf\b", out, re.IGNORECASE), (args, out)
