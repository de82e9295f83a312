"""Tension-up: wind each cord in slowly until its motor current shows it taut.

Before the final HOME the cords may hang slack. :func:`tension_up` homes provisionally at
the given pose (so that the firmware can hold and move the cords), arms, and for each cord
in turn streams a slow wind-in ramp (the other cords held) while it watches that cord's
sense current in the telemetry: the current while the winch slides (its dry friction; on the
paper rig about 1.2 A, against some 0.03 A per newton of cord tension) is the baseline, and a
rise of ``rise`` above it means the cord is taut; the ramp is then stopped (a category-1
stop). Every cord is bounded by ``travel`` (the ramp's length: reported "travel limit") and
by ``i_max`` (stopped at once: "current limit"). It ends DISARMED; the caller homes again at
the pose (``cablescaffold home --tension-up`` does).
"""

from __future__ import annotations

import numpy as np

from .. import protocol as P
from .run import Streamer
from .session import STATE_NAMES, Session, SessionError

__all__ = ["tension_up", "TensionUpError"]


class TensionUpError(SessionError):
    """The rig stopped or faulted while winding."""


def tension_up(s: Session, cfg: dict, crc: int, pose, speed: float = 0.002,
               travel: float = 0.01, rise: float = 0.1, i_max: float = 2.5,
               baseline_delay: float = 0.3, baseline_time: float = 0.3,
               echo=None) -> dict:
    """Wind each cord in until taut (see the module's docstring); returns a report
    ``{"cords": [{"cord", "travel" (m), "current" (A), "result"}]}``."""
    say = echo or (lambda t: None)
    rate = float(cfg["rig"]["rate_hz"])
    cc = P.cable_constants(cfg)
    cpm, amps = cc["cpm"], cc["amps"]
    s.home(pose)
    s.arm(crc)
    report = []
    try:
        for i in range(P.CABLES):
            latest = s.telemetry.wait_tick(0, 2.0)
            if latest is None:
                raise TensionUpError("no telemetry from the rig", "--port")
            start = np.asarray(latest["ref"], float)
            K = int(np.ceil(travel / speed * rate))
            ramp = np.repeat(start[None, :], K, axis=0)
            ramp[:, i] += np.arange(1, K + 1) * speed / rate * cpm[i]
            first = int(latest["tick"]) + max(8, int(0.1 * s.ticks_per_second()))
            st = Streamer(s, {"c_ref": ramp}, first)
            base: list[float] = []
            result, cur = "travel limit (not taut)", 0.0
            last = -1
            n_base = max(3, int(baseline_time * rate))
            while True:
                tl = s.telemetry.wait_tick(last + 1, 0.05)
                if not st.done:
                    st.pump()
                if tl is None or int(tl["tick"]) == last:
                    continue
                last = int(tl["tick"])
                state = STATE_NAMES.get(tl["state"])
                if state == "FAULT":
                    raise TensionUpError(f"the rig faulted while winding cord {i + 1}: "
                                         f"{s.status()['fault']}", "--port")
                if last < first + 2:
                    continue
                if last < first + baseline_delay * rate:  # break-away: not yet sliding
                    if tl["adc"][i] * amps[i] > i_max:
                        s.stop()
                        result = "current limit"
                        break
                    continue
                cur = float(tl["adc"][i] * amps[i])
                if cur > i_max:
                    s.stop()
                    result = "current limit"
                    break
                if len(base) < n_base:
                    base.append(cur)
                elif cur > float(np.mean(base)) + rise:
                    s.stop()
                    result = "taut"
                    break
                if state == "ARMED" and st.done and last >= first + K:
                    break
            st.cancel()
            end = s.wait_state(("ARMED",), 10.0)
            if end is None:
                raise TensionUpError(f"the rig did not come to rest after cord {i + 1}",
                                     "--port")
            wound = float((np.asarray(end["ref"], float)[i] - start[i]) / cpm[i])
            report.append({"cord": i + 1, "travel": wound, "current": cur,
                           "baseline": float(np.mean(base)) if base else None,
                           "result": result})
            say(f"cord {i + 1}: {result} after {wound * 1e3:.2f} mm ({cur:.3f} A)")
    finally:
        try:
            if STATE_NAMES.get((s.telemetry.latest or {}).get("state")) == "ARMED":
                s.disarm()
        except SessionError:
            pass
    return {"cords": report}
