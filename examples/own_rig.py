"""Your own rig, starting from the paper's: write the preset as a rig file, change a value,
load it back, simulate the paper's motion with it, and compare.

    python examples/own_rig.py [OUT_DIR]

The same from the shell: ``cablescaffold rig show --toml > my-rig.toml``, edit it, then
``cablescaffold simulate paper-sim --rig my-rig.toml --out OUT_DIR``.
Set ``CABLESCAFFOLD_EXAMPLE_QUICK=1`` to simulate 1 s only.
"""

import os
import re
import sys
from pathlib import Path

from cablescaffold.model.rig import load_rig, rig_to_toml
from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario, scenario_from_dict
from cablescaffold.viz.plots import write_figures

QUICK = os.environ.get("CABLESCAFFOLD_EXAMPLE_QUICK") == "1"


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    # 1. The preset as a complete rig file: every value, its unit and its source as a comment.
    text = rig_to_toml(load_rig("paper"))
    # 2. Edit it as you would by hand: a platform three times as heavy. The comment after the
    #    value becomes its note (where the number comes from).
    text = re.sub(r"(?m)^name = .*$", 'name = "heavy"', text)
    text = re.sub(r"(?m)^mass = .*$", "mass = 0.3  # [kg] weighed: 300 g with the tool", text)
    path = out / "heavy.toml"
    path.write_text(text, encoding="utf-8")
    # 3. Load it back: validated, with the note kept.
    rig = load_rig(path)
    print(f"rig '{rig.name}' from {path}: mass {rig.mass} kg ({rig.notes['platform.mass']})")

    # 4. The paper's simulation scenario, on the new rig.
    base = load_scenario("paper-sim")
    if QUICK:
        base = base.with_(duration=1.0)
    mine = scenario_from_dict(base.to_dict() | {"name": "paper-sim-heavy"}, rig=rig)
    for sc in (base, mine):
        res = simulate(sc)
        m = res.metrics
        print(f"{sc.rig.name:>6s}: RMS error l1 {m['rms_error']['l1'] * 1e3:.3f} mm, "
              f"x {m['rms_error']['x'] * 1e3:.3f} mm, y {m['rms_error']['y'] * 1e3:.3f} mm; "
              f"peak power {m['power']['peak_mech_total']:.2f} W; "
              f"max tension {max(m['tension']['max'].values()):.1f} N")
    paths = write_figures(res, out / "figures")
    print(f"figures of the heavy rig: {', '.join(str(p) for p in paths)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("own-rig-out"))
