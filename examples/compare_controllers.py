"""The paper's test 1 with three controllers: the paper's PI, PI with model feed-forward, and
PI with feed-forward plus the redundant cord held at a set tension. Prints the RMS errors and
how often each cord went slack.

    python examples/compare_controllers.py

Set ``CABLESCAFFOLD_EXAMPLE_QUICK=1`` to simulate 2 s only.
"""

import os

from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario

QUICK = os.environ.get("CABLESCAFFOLD_EXAMPLE_QUICK") == "1"


def main() -> None:
    base = load_scenario("paper-test1")
    if QUICK:
        base = base.with_(duration=2.0)
    keys = ("l1", "l2", "l3", "l4", "x", "y")
    print(f"paper-test1, {base.duration:.1f} s; RMS errors in mm; slack: cord(events)")
    print(f"{'controller':14s}" + "".join(f"{k:>8s}" for k in keys) + "  slack")
    for controller in ("pi", "pi+ff", "pi+ff+tension"):
        res = simulate(base.with_(controller=controller))
        m = res.metrics
        slack = [f"{k[5:]}({v['events']})" for k, v in m["slack"].items() if v["events"]]
        print(f"{controller:14s}"
              + "".join(f"{m['rms_error'][k] * 1e3:8.3f}" for k in keys)
              + "  " + (", ".join(slack) or "none"))


if __name__ == "__main__":
    main()
