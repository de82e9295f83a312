"""Figures of the real-time host side against the virtual rig (software in the loop).

    python benchmarks/bench_realtime.py [--soak SECONDS] [--jitter SECONDS]

1. the virtual rig's speed (rig seconds per wall second), a MOVE of paper-test1 at 200 Hz
   and at 1 kHz, no host (the core configured directly), as fast as it goes;
2. the host's timing jitter at 200 Hz and 1 kHz: intervals between TELEMETRY frames as the
   session's reader receives them, and between the heartbeats it sends (rig at 1x);
3. telemetry frames lost over a soak run (rig at 1x, 200 Hz, holding, armed);
4. paper-test1 and paper-test2 through the virtual rig (10x) beside simulate (firmware in
   the loop, as the rig measures it);
5. time from a lost heartbeat to the stop and to PWM off (rig time, ground truth);
6. the virtual rig's speed with the AVR build in simavr (firmware in the loop, ``--firmware``):
   a MOVE of paper-test1 at 200 Hz, no host, as fast as it goes, per lock-step window.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cablescaffold import protocol as P
from cablescaffold.realtime.compare import as_measured
from cablescaffold.realtime.run import rig_config, run_metrics, run_scenario
from cablescaffold.realtime.session import Session
from cablescaffold.realtime.virtual import VirtualRig
from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario

START1 = [0.5, 0.1, 0.0]


def rig_process(*args):
    cmd = [sys.executable, "-m", "cablescaffold.cli", "virtual", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = proc.stdout.readline()
    if not line.startswith("virtual rig ready on"):
        proc.kill()
        raise RuntimeError(line)
    return proc, line.split()[-1]


def end(proc):
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()


def speed(rate: float, ticks: int) -> float:
    sc = load_scenario("paper-test1").with_(controller="firmware", rate=rate)
    cfg, crc, _, _ = rig_config(sc, heartbeat_ms=60000)
    vr = VirtualRig("paper", pose=START1, speed=1e4)
    core = vr.backend.core
    core.configure(cfg)
    core.tick(np.zeros(4, np.int64))
    spec = sc.trajectory_spec
    for name, f in (("HOME", dict(x=0.5, y=0.1, theta=0.0)), ("ARM", dict(config_crc=crc)),
                    ("MOVE", dict(x=spec["goal"][0], y=spec["goal"][1], theta=0.0,
                                  v_max=spec["v_max"], a_max=spec["a_max"], omega_max=0.0,
                                  alpha_max=0.0))):
        core.rx(P.encode_frame(name, 0, **f))
        core.poll()
        vr.step_tick()
        core.poll()
    vr.run(max_ticks=ticks)
    s = vr.summary()
    state = vr.backend.state
    vr.close()
    return s["achieved_speed"], state


def speed_simavr(rate: float, seconds: float, window: float = 1e-3):
    """Rig seconds per wall second of the simavr backend during a MOVE (no host: the frames
    go straight into the lock-step pipe)."""
    from cablescaffold.realtime.simavr import FIRMWARE_DIR
    from cablescaffold.realtime.virtual import SimavrBackend

    subprocess.run(["make", "-C", str(FIRMWARE_DIR), "all", "fil"], check=True,
                   capture_output=True)
    sc = load_scenario("paper-test1").with_(controller="firmware", rate=rate)
    cfg, crc, _, _ = rig_config(sc, heartbeat_ms=60000)
    be = SimavrBackend(FIRMWARE_DIR / "build" / "cablescaffold.elf", window=window)
    vr = VirtualRig("paper", pose=START1, speed=1e4, backend=be)
    spec = sc.trajectory_spec
    frames = ([("CONFIG_RIG", cfg["rig"])]
              + [("CONFIG_CABLE", c) for c in sorted(cfg["cables"], key=lambda c: c["index"])]
              + [("CONFIG_COMMIT", {}), ("HOME", dict(x=0.5, y=0.1, theta=0.0)),
                 ("ARM", dict(config_crc=crc)),
                 ("MOVE", dict(x=spec["goal"][0], y=spec["goal"][1], theta=0.0,
                               v_max=spec["v_max"], a_max=spec["a_max"], omega_max=0.0,
                               alpha_max=0.0))])
    for i, (name, f) in enumerate([(None, None)] + frames):
        if name is not None:
            be.rx(P.encode_frame(name, i, **f))
        for _ in range(int(0.02 / be.window)):
            vr.step_tick()
    t0 = vr.plant.t
    vr.run(max_ticks=vr.tick + int(seconds / be.window))
    s = vr.summary()
    state = be.state
    vr.close()
    return (vr.plant.t - t0) / s["wall_seconds"], state


def jitter(rate: float, seconds: float) -> dict:
    sc = load_scenario("paper-test1").with_(controller="firmware", rate=rate)
    cfg, crc, _, _ = rig_config(sc)
    proc, port = rig_process("--pose", *START1, "--speed", 1)
    arrivals, beats = [], []
    try:
        s = Session(port)
        s.connect()
        s.configure(cfg)
        s.home(START1)
        s.arm(crc)
        mon = s.telemetry
        orig = mon.on_frame

        def on_frame(fr, wall):
            arrivals.append(time.perf_counter())
            orig(fr, wall)

        mon.on_frame = on_frame
        orig_tx = s._transmit

        def tx(data):
            if data[3] == P.BY_NAME["HEARTBEAT"].id:
                beats.append(time.perf_counter())
            orig_tx(data)

        s._transmit = tx
        time.sleep(seconds)
        st = s.status()
        s.close()
    finally:
        end(proc)
    a = np.diff(np.array(arrivals)) * 1e3
    b = np.diff(np.array(beats)) * 1e3
    period = 1e3 / rate
    return {"period_ms": period, "frames": len(arrivals), "mean_ms": a.mean(),
            "std_ms": a.std(), "p99_dev_ms": np.percentile(np.abs(a - period), 99),
            "max_ms": a.max(), "hb_mean_ms": b.mean() if b.size else float("nan"),
            "hb_max_ms": b.max() if b.size else float("nan"),
            "hb_losses": st["counters"]["heartbeat_losses"], "state": st["state"]}


def soak(seconds: float) -> dict:
    sc = load_scenario("paper-test1").with_(controller="firmware")
    cfg, crc, _, _ = rig_config(sc)
    proc, port = rig_process("--pose", *START1, "--speed", 1)
    try:
        s = Session(port)
        s.connect()
        s.configure(cfg)
        s.home(START1)
        s.arm(crc)
        st0 = s.status()
        first = s.telemetry.latest["tick"]
        time.sleep(seconds)
        last = s.telemetry.latest["tick"]
        st = s.status()
        summ = s.telemetry.summary()
        s.close()
    finally:
        end(proc)
    return summ | {"seconds": seconds, "ticks": last - first + 1,
                   "fw_tlm_dropped": st["counters"]["tlm_dropped"]
                   - st0["counters"]["tlm_dropped"],
                   "hb_losses": st["counters"]["heartbeat_losses"], "state": st["state"]}


def through_the_rig(name: str, mode: str, speed_k: float = 10.0):
    proc, port = rig_process("--pose", *load_scenario(name).trajectory_spec["start"],
                             "--speed", speed_k)
    try:
        with tempfile.TemporaryDirectory() as d:
            rr = run_scenario(name, port, d, mode=mode,
                              home=load_scenario(name).trajectory_spec["start"])
    finally:
        end(proc)
    sc = load_scenario(name).with_(controller="firmware", reference=mode)
    res = simulate(sc)
    meas = run_metrics(as_measured(res, sc, rig_config(sc)[0]), {})
    return rr.metrics, res.metrics, meas


def heartbeat_loss() -> dict:
    out = {}
    sc = load_scenario("paper-test1").with_(controller="firmware")
    cfg, crc, _, _ = rig_config(sc)
    for case in ("holding", "moving"):
        with tempfile.TemporaryDirectory() as d:
            vr = VirtualRig("paper", pose=START1, speed=4.0, log_dir=d).start()
            s = Session(vr.port)
            s.connect()
            s.configure(cfg)
            s.home(START1)
            s.arm(crc)
            if case == "moving":
                spec = sc.trajectory_spec
                s.move(spec["goal"], spec["v_max"], spec["a_max"])
                s.telemetry.wait_tick(s.telemetry.latest["tick"] + 3 * 200, 10)
            else:
                s.telemetry.wait_tick(s.telemetry.latest["tick"] + 100, 10)
            s.close()
            t_end = vr.plant.t + 2.5
            while vr.plant.t < t_end:
                time.sleep(0.05)
            vr.close()
            with open(Path(d) / "plant.csv", newline="") as f:
                rows = list(csv.reader(f))
            names = rows[0]
            g = np.array([list(map(float, r)) for r in rows[1:] if len(r) == len(names)])
            col = {k: g[:, j] for j, k in enumerate(names)}
            k = int(np.nonzero(np.diff(col["rx_frames"]) > 0)[0][-1]) + 1
            t0 = col["t"][k]
            after = np.arange(len(col["t"])) > k
            stop = np.nonzero(after & (col["state"] != P.STATES[
                "MOVING" if case == "moving" else "ARMED"]))[0][0]
            off = np.nonzero(after & (col["enable"] == 0))[0][0]
            out[case] = {"to_stop_s": col["t"][stop] - t0, "to_pwm_off_s": col["t"][off] - t0}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--soak", type=float, default=120.0, help="soak duration, s (issue: 600)")
    ap.add_argument("--jitter", type=float, default=10.0, help="jitter measurement, s")
    a = ap.parse_args(argv)
    print("1. virtual rig speed (SIL, paper-test1 MOVE, no host), rig s per wall s")
    for rate, ticks in ((200.0, 4000), (1000.0, 8000)):
        v, st = speed(rate, ticks)
        print(f"   {rate:6.0f} Hz: {v:6.1f} x real time ({ticks} ticks, ends {st})")
    print("2. host timing at 1x (telemetry arrivals at the reader; heartbeats sent)")
    for rate in (200.0, 1000.0):
        j = jitter(rate, a.jitter)
        print(f"   {rate:6.0f} Hz: period {j['period_ms']:.2f} ms, {j['frames']} frames, "
              f"mean {j['mean_ms']:.3f} ms, std {j['std_ms']:.3f} ms, p99 |dev| "
              f"{j['p99_dev_ms']:.3f} ms, max {j['max_ms']:.2f} ms; heartbeat every "
              f"{j['hb_mean_ms']:.1f} ms (max {j['hb_max_ms']:.1f}), losses {j['hb_losses']}, "
              f"{j['state']}")
    print(f"3. soak: {a.soak:g} s at 1x, 200 Hz, armed and holding")
    s = soak(a.soak)
    print(f"   {s['received']} frames received over {s['ticks']} ticks: {s['lost']} lost in "
          f"{s['gaps']} gaps; firmware drops {s['fw_tlm_dropped']}; recorder drops "
          f"{s['recorder_dropped']}; heartbeat losses {s['hb_losses']}; state {s['state']}")
    print("4. through the virtual rig (10x) beside simulate --controller firmware "
          "(as measured: encoder lengths, FK pose, sense ADC), RMS")
    keys = ["l1", "l2", "l3", "l4", "x", "y"]
    print(f"   {'scenario':12s} {'mode':8s} {'row':4s} {'rig run':>10s} {'sim meas':>10s} "
          f"{'sim true':>10s} {'run/meas':>9s}")
    for name in ("paper-test1", "paper-test2"):
        for mode in ("onboard", "stream"):
            rm, sm, mm = through_the_rig(name, mode)
            for k in keys + ["i1", "i2", "i3", "i4"]:
                grp = ("current", "rms") if k.startswith("i") else ("rms_error",)
                r, t, m = rm, sm, mm
                for g in grp:
                    r, t, m = r[g], t[g], m[g]
                f = 1.0 if k.startswith("i") else 100.0
                unit = "A" if k.startswith("i") else "cm"
                print(f"   {name:12s} {mode:8s} {k:4s} {r[k] * f:10.4f} {m[k] * f:10.4f} "
                      f"{t[k] * f:10.4f} {r[k] / m[k]:9.4f} {unit}")
    print("5. lost heartbeat (timeout 300 ms) -> stop / PWM off, rig time")
    for case, v in heartbeat_loss().items():
        print(f"   {case:8s}: stop after {v['to_stop_s'] * 1e3:7.1f} ms, PWM off after "
              f"{v['to_pwm_off_s'] * 1e3:7.1f} ms")
    print("6. virtual rig speed, firmware in simavr (--firmware, paper-test1 MOVE at 200 Hz, "
          "no host), rig s per wall s")
    for window in (1e-3, 2e-3, 5e-3):
        v, st = speed_simavr(200.0, 8.0, window)
        print(f"   lock-step window {window * 1e3:3.0f} ms: {v:5.1f} x real time (ends {st})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
