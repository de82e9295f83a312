"""Scenarios: rig + trajectory + controller + sensors + rates + duration, from TOML or built in.

File format (SI units)::

    name = "my-run"
    rig = "paper"                  # preset name or rig file (relative to the scenario file)
    duration = 12.0                # s, optional (default: trajectory + settle)
    settle = 0.5                   # s after the trajectory ends, when duration is not given

    [trajectory]
    type = "trapezoid"             # trapezoid | scurve | waypoints | arc
    start = [0.10, 0.10, 0.0]      # (x, y, theta), m, m, rad
    goal = [0.30, 0.60, 0.0]
    v_max = 0.05                   # m/s
    a_max = 0.10                   # m/s^2
    # scurve: j_max; waypoints: points, blend_radius; arc: center, radius, start_angle,
    # end_angle, theta_start, theta_end; trapezoid/scurve: omega_max, alpha_max (pure rotation)

    [controller]
    type = "pi"                    # pi | pi+ff | pi+ff+tension
    kp = 2000.0
    ki = 500.0
    gain_units = "N*m/m"           # V/m | N*m/m | pwm/count
    rate = 1000.0                  # Hz
    pwm = true                     # quantise duties to the driver's PWM resolution
    tension_set = 1.0              # N, redundant cable (pi+ff+tension) and lowest planned

    [sensors]
    encoder = "quantized"          # quantized | ideal
    current_noise = 0.0            # A, RMS of white noise on the current measurement
    current_resolution = 0.0       # A per ADC step (0: none)
    seed = 0

    [plant]
    step = 1e-4                    # s, integration step (divides the control period)
    pretension = 0.5               # N, lowest tension of the static start
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from ..control import DEFAULT_TENSION_SET
from ..errors import ScenarioError, TrajectoryError
from ..model.rig import Rig, load_rig

__all__ = ["Scenario", "load_scenario", "scenario_names", "scenario_from_dict"]


@dataclass(frozen=True)
class Scenario:
    """A validated simulation scenario (SI units). See the module docstring for the fields."""

    name: str
    rig: Rig
    trajectory: Any
    trajectory_spec: dict
    controller: str = "pi"
    kp: float = 2000.0
    ki: float = 500.0
    gain_units: str = "N*m/m"
    rate: float = 1000.0
    pwm: bool = True
    tension_set: float = DEFAULT_TENSION_SET
    encoder: str = "quantized"
    current_noise: float = 0.0
    current_resolution: float = 0.0
    seed: int = 0
    step: float = 1e-4
    pretension: float = 0.5
    duration: float = 0.0
    description: str = ""
    notes: dict = field(default_factory=dict)
    source: str = ""

    def with_(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        d = self.to_dict()
        for k, v in changes.items():
            if k in ("step", "rate", "kp", "ki", "controller", "gain_units", "pwm", "encoder",
                     "current_noise", "current_resolution", "seed", "tension_set"):
                section = _FIELD_SECTION[k]
                key = "type" if k == "controller" else k
                d[section][key] = v
            elif k in ("duration", "name"):
                d[k] = v
            elif k == "pretension":
                d["plant"]["pretension"] = v
            else:
                raise ScenarioError(f"unknown scenario field {k!r}")
        return scenario_from_dict(d, rig=self.rig, source=self.source)

    def to_dict(self) -> dict:
        """The scenario in file form (the rig by name or source)."""
        return {
            "name": self.name,
            "description": self.description,
            "rig": self.rig.source or self.rig.name,
            "duration": self.duration,
            "trajectory": dict(self.trajectory_spec),
            "controller": {"type": self.controller, "kp": self.kp, "ki": self.ki,
                           "gain_units": self.gain_units, "rate": self.rate, "pwm": self.pwm,
                           "tension_set": self.tension_set},
            "sensors": {"encoder": self.encoder, "current_noise": self.current_noise,
                        "current_resolution": self.current_resolution, "seed": self.seed},
            "plant": {"step": self.step, "pretension": self.pretension},
        }


_FIELD_SECTION = {"step": "plant", "rate": "controller", "kp": "controller",
                  "ki": "controller", "controller": "controller", "gain_units": "controller",
                  "pwm": "controller", "tension_set": "controller", "encoder": "sensors",
                  "current_noise": "sensors", "current_resolution": "sensors",
                  "seed": "sensors"}

_SECTIONS = {
    "controller": {"type": str, "kp": float, "ki": float, "gain_units": str, "rate": float,
                   "pwm": bool, "tension_set": float},
    "sensors": {"encoder": str, "current_noise": float, "current_resolution": float,
                "seed": int},
    "plant": {"step": float, "pretension": float},
}
_TRAJ_KEYS = {
    "trapezoid": {"start", "goal", "v_max", "a_max", "omega_max", "alpha_max"},
    "scurve": {"start", "goal", "v_max", "a_max", "j_max", "omega_max", "alpha_max"},
    "waypoints": {"points", "v_max", "a_max", "blend_radius"},
    "arc": {"center", "radius", "start_angle", "end_angle", "v_max", "a_max", "theta_start",
            "theta_end"},
}
TOP = {"name", "description", "rig", "duration", "settle", "trajectory", "controller",
       "sensors", "plant", "notes"}
DEFAULT_SETTLE = 0.5  # s simulated after the trajectory ends


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    files = resources.files("cablescaffold.sim").joinpath("scenarios")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_scenario(source: str | Path | Scenario) -> Scenario:
    """Load a scenario from a built-in name, a TOML path, or pass one through.

    Parameters
    ----------
    source : str or Path or Scenario

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Missing file, bad TOML, unknown or bad value (the message names the field).
    """
    if isinstance(source, Scenario):
        return source
    if isinstance(source, str) and source in scenario_names():
        # a built-in scenario is package data: parsed and validated once per process; each
        # caller gets its own copy of the mutable parts (the rig and trajectory are immutable)
        sc = _BUILTIN.get(source)
        if sc is None:
            text = resources.files("cablescaffold.sim").joinpath("scenarios", f"{source}.toml")\
                .read_text()
            sc = _BUILTIN[source] = _parse(text, source, None)
        return replace(sc, trajectory_spec=copy.deepcopy(sc.trajectory_spec),
                       notes=copy.deepcopy(sc.notes))
    path = Path(source)
    if not path.is_file():
        if isinstance(source, str) and not source.endswith(".toml") and "/" not in source:
            raise ScenarioError(
                f"scenario '{source}': no such built-in scenario (built in: "
                f"{', '.join(scenario_names())}) and no such file"
            )
        raise ScenarioError(f"scenario file '{path}' not found")
    text = path.read_text(encoding="utf-8")
    return _parse(text, str(path), path.parent)


_BUILTIN: dict[str, Scenario] = {}  # built-in scenario name -> validated scenario


def _parse(text: str, label: str, base: Path | None) -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file '{label}' is not valid TOML: {exc}") from None
    return scenario_from_dict(data, source=label, base=base)


def _num(name: str, v: Any, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{name}: expected a number, got {v!r}", name)
    v = float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{name}: must be finite, got {v}", name)
    if positive and v <= 0:
        raise ScenarioError(f"{name}: must be positive, got {v}", name)
    if nonneg and v < 0:
        raise ScenarioError(f"{name}: must not be negative, got {v}", name)
    return v


def _build_trajectory(spec: dict, rig: Rig):
    from .. import trajectory as tr

    if not isinstance(spec, dict):
        raise ScenarioError("trajectory: expected a table", "trajectory")
    kind = spec.get("type")
    if kind not in _TRAJ_KEYS:
        raise ScenarioError(
            f"trajectory.type: must be one of {', '.join(_TRAJ_KEYS)}, got {kind!r}",
            "trajectory.type",
        )
    args = {k: v for k, v in spec.items() if k != "type"}
    for k in args:
        if k not in _TRAJ_KEYS[kind]:
            raise ScenarioError(
                f"unknown key 'trajectory.{k}' for a {kind} trajectory "
                f"(known: {', '.join(sorted(_TRAJ_KEYS[kind]))})",
                f"trajectory.{k}",
            )
    try:
        if kind == "trapezoid":
            return tr.trapezoid(args.pop("start"), args.pop("goal"), args.pop("v_max"),
                                args.pop("a_max"), rig=rig, **args)
        if kind == "scurve":
            return tr.scurve(args.pop("start"), args.pop("goal"), args.pop("v_max"),
                             args.pop("a_max"), args.pop("j_max"), rig=rig, **args)
        if kind == "waypoints":
            return tr.waypoints(args.pop("points"), args.pop("v_max"), args.pop("a_max"),
                                rig=rig, **args)
        return tr.arc(args.pop("center"), args.pop("radius"), args.pop("start_angle"),
                      args.pop("end_angle"), args.pop("v_max"), args.pop("a_max"), rig=rig,
                      **args)
    except KeyError as exc:
        key = exc.args[0]
        raise ScenarioError(f"missing key 'trajectory.{key}' for a {kind} trajectory",
                            f"trajectory.{key}") from None
    except TrajectoryError as exc:
        raise ScenarioError(f"trajectory: {exc}", exc.field) from None
    except TypeError as exc:
        raise ScenarioError(f"trajectory: {exc}", "trajectory") from None


def scenario_from_dict(data: dict, rig: Rig | None = None, source: str = "",
                       base: Path | None = None) -> Scenario:
    """Validate a scenario given as nested dicts (parsed TOML).

    Parameters
    ----------
    data : dict
    rig : Rig, optional
        Use this rig instead of ``data["rig"]``.
    source : str
        For messages.
    base : Path, optional
        Folder that a relative rig path is relative to.

    Returns
    -------
    Scenario
    """
    for k in data:
        if k not in TOP:
            raise ScenarioError(f"unknown key '{k}' at top level (known: {', '.join(sorted(TOP))})",
                                k)
    if rig is None:
        rig_src = data.get("rig", "paper")
        if not isinstance(rig_src, str):
            raise ScenarioError(f"rig: expected a preset name or a file path, got {rig_src!r}",
                                "rig")
        if base is not None and (rig_src.endswith(".toml") or "/" in rig_src):
            p = Path(rig_src)
            rig_src = str(p if p.is_absolute() else base / p)
        rig = load_rig(rig_src)
    if "trajectory" not in data:
        raise ScenarioError("missing section [trajectory]", "trajectory")
    vals: dict[str, Any] = {}
    for sec, keys in _SECTIONS.items():
        table = data.get(sec, {})
        if not isinstance(table, dict):
            raise ScenarioError(f"{sec}: expected a table", sec)
        for k, v in table.items():
            name = f"{sec}.{k}"
            if k not in keys:
                raise ScenarioError(f"unknown key '{name}' (known: {', '.join(keys)})", name)
            typ = keys[k]
            if typ is str:
                if not isinstance(v, str):
                    raise ScenarioError(f"{name}: expected a string, got {v!r}", name)
            elif typ is bool:
                if not isinstance(v, bool):
                    raise ScenarioError(f"{name}: expected true or false, got {v!r}", name)
            elif typ is int:
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ScenarioError(f"{name}: expected an integer, got {v!r}", name)
            else:
                v = _num(name, v)
            vals["controller" if (sec, k) == ("controller", "type") else k] = v
    from ..control import CONTROLLERS, GAIN_UNITS

    if vals.get("controller", "pi") not in CONTROLLERS:
        raise ScenarioError(f"controller.type: must be one of {', '.join(CONTROLLERS)}, got "
                            f"{vals['controller']!r}", "controller.type")
    if vals.get("gain_units", "N*m/m") not in GAIN_UNITS:
        raise ScenarioError(f"controller.gain_units: must be one of {', '.join(GAIN_UNITS)}, "
                            f"got {vals['gain_units']!r}", "controller.gain_units")
    if vals.get("encoder", "quantized") not in ("quantized", "ideal"):
        raise ScenarioError("sensors.encoder: must be 'quantized' or 'ideal'", "sensors.encoder")
    for k, sec in (("rate", "controller"), ("step", "plant")):
        if k in vals:
            _num(f"{sec}.{k}", vals[k], positive=True)
    for k, sec in (("kp", "controller"), ("ki", "controller"), ("tension_set", "controller"),
                   ("current_noise", "sensors"), ("current_resolution", "sensors"),
                   ("pretension", "plant")):
        if k in vals:
            _num(f"{sec}.{k}", vals[k], nonneg=True)
    rate = vals.get("rate", 1000.0)
    step = vals.get("step", 1e-4)
    if step > 1.0 / rate * (1 + 1e-9):
        raise ScenarioError(
            f"plant.step: {step:g} s is longer than the control period {1 / rate:g} s",
            "plant.step",
        )
    spec = dict(data["trajectory"]) if isinstance(data["trajectory"], dict) else data["trajectory"]
    traj = _build_trajectory(spec, rig)
    if "duration" in data:
        duration = _num("duration", data["duration"], positive=True)
    else:
        settle = _num("settle", data.get("settle", DEFAULT_SETTLE), nonneg=True)
        duration = traj.duration + settle
    name = data.get("name", Path(source).stem if source else "scenario")
    desc = data.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        raise ScenarioError("name/description: expected strings")
    notes = data.get("notes", {})
    sc = Scenario(name=name, rig=rig, trajectory=traj, trajectory_spec=spec, duration=duration,
                  description=desc, notes=notes if isinstance(notes, dict) else {},
                  source=source)
    return replace(sc, **vals)
