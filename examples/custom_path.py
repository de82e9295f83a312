"""Your own motion: a scenario with a waypoint path and one with an arc, built from a dict
(the same keys as a scenario TOML file), simulated, and their figures written.

    python examples/custom_path.py [OUT_DIR]

Set ``CABLESCAFFOLD_EXAMPLE_QUICK=1`` to simulate 1 s of each only.
"""

import math
import os
import sys
from pathlib import Path

from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import scenario_from_dict
from cablescaffold.viz.plots import write_figures

QUICK = os.environ.get("CABLESCAFFOLD_EXAMPLE_QUICK") == "1"

# A rectangle on the facade, corners rounded (5 cm), level platform: (x, y, theta) in m, rad.
WAYPOINTS = {
    "name": "rectangle",
    "rig": "paper",
    "trajectory": {
        "type": "waypoints",
        "points": [[0.15, 0.15, 0.0], [0.45, 0.15, 0.0], [0.45, 0.45, 0.0],
                   [0.15, 0.45, 0.0], [0.15, 0.15, 0.0]],
        "v_max": 0.05,         # m/s
        "a_max": 0.10,         # m/s^2
        "blend_radius": 0.05,  # m
    },
    # The paper's simulation controller and gains (see src/cablescaffold/sim/scenarios/).
    "controller": {"type": "pi", "kp": 2000.0, "ki": 500.0, "gain_units": "N*m/m",
                   "rate": 1000.0, "pwm": False},
    "sensors": {"encoder": "ideal"},
    "plant": {"step": 1e-3},
}

# A half circle of 12 cm radius around the centre of the frame, turning the platform by 20 deg.
ARC = {
    "name": "half-circle",
    "rig": "paper",
    "trajectory": {
        "type": "arc",
        "center": [0.30, 0.35],
        "radius": 0.12,
        "start_angle": -math.pi / 2,
        "end_angle": math.pi / 2,
        "v_max": 0.05,
        "a_max": 0.10,
        "theta_start": 0.0,
        "theta_end": math.radians(20.0),
    },
    "controller": WAYPOINTS["controller"],
    "sensors": {"encoder": "ideal"},
    "plant": {"step": 1e-3},
}


def main(out: Path) -> None:
    for spec in (WAYPOINTS, ARC):
        if QUICK:
            spec = spec | {"duration": 1.0}
        sc = scenario_from_dict(spec, source=spec["name"])
        print(f"scenario '{sc.name}': {sc.trajectory.duration:.2f} s of motion, "
              f"{sc.duration:.2f} s simulated")
        res = simulate(sc)  # refused here, with time and pose, if the motion cannot be held
        rms = res.metrics["rms_error"]
        print(f"  RMS error x {rms['x'] * 1e3:.3f} mm, y {rms['y'] * 1e3:.3f} mm, "
              f"theta {rms['theta']:.4f} rad")
        for p in write_figures(res, out / sc.name):
            print(f"  wrote {p}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("custom-path-out"))
