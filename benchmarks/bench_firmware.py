"""Figures of the ATmega2560 firmware, measured in simavr (prints them; not a test).

    python benchmarks/bench_firmware.py

- flash and RAM use against the Mega's 256 KB and 8 KB, and the stack's high-water mark (the
  lowest stack pointer seen by the harness over the heaviest scenario) -> the stack margin;
- the control interrupt's cycles at 200 Hz and at 1 kHz while MOVING, with 4 encoders at the
  rig's top speed (26k edges/s each), telemetry every tick and a host heartbeat: worst case
  inclusive (with the interrupts that nest in it) and exclusive, as a share of the period;
  late ticks (cs_tick_late) and where the tick's cycles go (per function). The default build
  refuses rates above RATE_MAX_HZ = 400 Hz; 500 Hz and 1 kHz run on a build with the limit
  lifted (RATE_MAX_HZ=2000);
- the encoder interrupt's own cycles, its worst latency from the edge to its sample of B,
  against the budget (B changes a quarter pulse after A's rising edge: 9.6 us = 154 cycles at
  26k pulses/s), with the four encoders' edges drifting through every relative phase;
- which control rates carry a MOVE, and up to which encoder speed (no late tick, no MOVE
  underrun, no watchdog reset), with the tick's peak as the firmware itself reports it
  (STATUS_REPLY.tick_peak_us);
- the UART budget at the chosen baud rate: bytes per tick of telemetry and of streamed
  references against the line's capacity, and the CPU the UART interrupts take.

Cycle counts come from the harness's trace of the program counter (vector entry to the
return), +-5 cycles for the interrupt response. simavr is cycle-counted, not cycle-exact for
every peripheral; the figures are the firmware's instruction cycles.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "firmware" / "sim"))
import cs_sim as S  # noqa: E402

from cablescaffold import protocol as P  # noqa: E402

EDGES = 26_000  #: encoder pulses (rising edges of A) per second at the rig's top speed
#: the four encoders slightly apart, so that their edges slide past each other and coincide in
#: every phase (the worst case for the latency)
RATES = (EDGES, EDGES - 100, EDGES - 200, EDGES - 300)
#: cycles from the vector's entry to the handler's sample of B (jmp 3, push 2, in 1)
SAMPLE_AFTER_ENTRY = 6
VEC = {1: "INT0 (encoder 1)", 2: "INT1 (encoder 2)", 3: "INT2 (encoder 3)",
       4: "INT3 (encoder 4)", 17: "TIMER1_COMPA (control tick)", 25: "USART0_RX",
       26: "USART0_UDRE", 29: "ADC"}
RAMEND = 0x21FF
STATE_NAMES = P.STATE_NAMES


def avr_offset(member: str) -> int:
    """offsetof(cs_core_t, member) as avr-gcc lays the struct out."""
    import tempfile

    core = S.FIRMWARE / "core"
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "off.c"
        src.write_text('#include <stddef.h>\n#include "cs_core_impl.h"\n'
                       f"const unsigned short off = offsetof(cs_core_t, {member});\n")
        obj = Path(d) / "off.o"
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-std=c99", f"-I{core}", "-c",
                        str(src), "-o", str(obj)], check=True)
        out = subprocess.run(["avr-objdump", "-s", "-j", ".rodata", str(obj)],
                             capture_output=True, text=True, check=True).stdout
    word = out.strip().splitlines()[-1].split()[1]
    return int(word[2:4] + word[0:2], 16)
BAUD = 1_000_000


def memory(elf: Path) -> dict:
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    sec = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) >= 2 and p[0].startswith(".") and p[1].isdigit():
            sec[p[0]] = int(p[1])
    return sec


def scenario(rate: float, decimation: int, seconds: float, encoders: bool = True,
             move: bool = True, edges: int = EDGES, arm: bool = True):
    """Configure, HOME, ARM, MOVE (0.15 m and 0.2 rad: trig in every tick), heartbeats at
    50 Hz, 4 encoders at EDGES pulses/s (alternating directions), STATUS at the end."""
    rig = S.paper_rig(rate_hz=rate, decimation=decimation, jump_limit=30000)
    s = S.ProtoScript()
    t = s.configure(0.002, rig=rig)
    s.frame(t, "HOME", x=0.30, y=0.35, theta=0.0)
    if move or arm:
        s.frame(t + 0.006, "ARM", config_crc=S.config_crc(rig))
    if move:
        s.frame(t + 0.012, "MOVE", x=0.45, y=0.35, theta=0.2, v_max=0.05, a_max=0.5,
                omega_max=0.2, alpha_max=2.0)
    t_run = t + 0.02
    if encoders:
        for k in range(4):
            rk = RATES[k] * edges / EDGES
            n = int(rk * (seconds - 0.01))
            s.enc(t_run, k, rk, n if k % 2 == 0 else -n)
    s.heartbeats(t_run, t_run + seconds, every=0.02)
    s.frame(t_run + seconds, "STATUS")
    return s, t_run, t_run + seconds + 0.01


def run_profiled(elf, rate, decimation, seconds, encoders=True, move=True, hist=False,
                 late_symbol=True, edges=EDGES):
    s, t0, t1 = scenario(rate, decimation, seconds, encoders, move, edges, arm=move)
    if late_symbol:
        late_addr = S.symbols(elf)["cs_tick_late"][0]
        s.peek(t0, late_addr, 2).peek(t1 - 0.001, late_addr, 2)
    s.end(t1)
    w0 = time.perf_counter()
    r = S.run(elf, s, hist=17 if hist else None, profile=True, stop_on_reset=True)
    wall = time.perf_counter() - w0
    late = [int.from_bytes(d, "little") for _, a, d in r.peeks]
    st = [f.fields for _, f in r.frames() if f.name == "STATUS_REPLY"]
    return dict(r=r, wall=wall, t0=t0, late=(late[1] - late[0]) if len(late) == 2 else None,
                status=st[-1] if st else None, rate=rate, dec=decimation, enc=encoders,
                move=move)


def sleep_addrs(elf) -> set[int]:
    """Byte addresses of main's ``sleep`` and of the instruction after it: the harness's
    main-loop histogram (``--hist 0``) puts the cycles asleep there."""
    out = subprocess.run(["avr-objdump", "-d", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    for line in out.splitlines():
        p = line.split("\t")
        if len(p) >= 3 and p[2].strip() == "sleep":
            a = int(p[0].strip().rstrip(":"), 16)
            return {a, a + 2}
    return set()


def _window_run(elf, rate, dec, t_end, encoders, move, edges, arm=True, hist=None):
    s, t0, _ = scenario(rate, dec, 0.4, encoders, move, edges, arm=arm)
    s.lines = [x for x in s.lines if x[0] < S.cycles(t0 + t_end)]
    core = S.symbols(elf)["core"][0]
    s.peek(t0 + t_end - 1e-6, core + avr_offset("ctl.state"), 1)
    s.end(t0 + t_end)
    return S.run(elf, s, profile=True, hist=hist, stop_on_reset=True)


def window_costs(elf, rate, dec, ta, tb, encoders=False, move=True, edges=EDGES, arm=True):
    """The control tick's own cycles per run and the main loop's busy and asleep cycles per
    millisecond between ``ta`` and ``tb`` seconds into the run (two runs of the same script,
    differenced); the state at both ends (it must be the same)."""
    ra = _window_run(elf, rate, dec, ta, encoders, move, edges, arm, hist=0)
    rb = _window_run(elf, rate, dec, tb, encoders, move, edges, arm, hist=0)
    if ra.resets or rb.resets:
        return None
    wake = sleep_addrs(elf)

    def parts(r):
        busy = asleep = 0
        for ln in r.lines:
            if ln.startswith("hist"):
                _, a, cyc = ln.split()
                if int(a, 16) in wake:
                    asleep += int(cyc)
                else:
                    busy += int(cyc)
        t = r.isr.get(17, {"count": 0, "mean_excl": 0})
        return busy, asleep, t["count"], t["count"] * t["mean_excl"], r.peeks[-1][2][0]

    ba, sa, na, ca, sta = parts(ra)
    bb, sb, nb, cb, stb = parts(rb)
    ms = (rb.end - ra.end) / 16e3
    return dict(tick=(cb - ca) / max(nb - na, 1), busy=(bb - ba) / ms, asleep=(sb - sa) / ms,
                state=(STATE_NAMES.get(sta, sta), STATE_NAMES.get(stb, stb)))


def knot_m(rate: float) -> int:
    """The core's knot interval at a rate (cs_knot_m, through the host build)."""
    from cablescaffold.firmware_host import FirmwareCore

    return int(FirmwareCore().lib.cs_knot_m(rate))


def us(c: float) -> float:
    return c / 16.0


def report(title: str, x: dict, detail: bool) -> None:
    r, rate = x["r"], x["rate"]
    period = 16e6 / rate
    sim_s = r.end / 16e6
    print(f"\n== {title}; {sim_s:.2f} s simulated in {x['wall']:.2f} s "
          f"({sim_s / x['wall']:.1f}x real time)")
    tick = r.isr.get(17)
    if tick:
        print(f"control tick: {int(tick['count'])} runs; own cycles mean {tick['mean_excl']:.0f} "
              f"({100 * tick['mean_excl'] / period:.0f} % of the {1e3 / rate:.0f} ms period), "
              f"worst {int(tick['max_excl'])} ({100 * tick['max_excl'] / period:.0f} %); "
              f"worst with the interrupts nested in it {int(tick['max_incl'])} "
              f"({us(tick['max_incl']):.0f} us, {100 * tick['max_incl'] / period:.0f} %)")
    if r.resets:
        print(f"WATCHDOG RESET at {r.resets[0][0] / 16e6:.3f} s "
              f"({(r.resets[0][0] / 16e6 - x['t0']) * 1e3:.0f} ms into the run): the ticks "
              f"ran back to back and starved the main loop; run stopped there")
    elif x["late"] is not None:
        print(f"late ticks (cs_tick_late): {x['late']}")
    cli = [ln.split() for ln in r.lines if ln.startswith("cli max")]
    if cli:
        print(f"longest stretch with interrupts off after boot: {cli[0][2]} cycles "
              f"({us(int(cli[0][2])):.1f} us), at 0x{int(cli[0][4], 16):04x}")
    st = x["status"]
    if st and not r.resets:
        print(f"STATUS: state {st['state']}, fault {st['fault']}, stop_cause "
              f"{st['stop_cause']}, encoder_events {st['encoder_events']}, tlm_dropped "
              f"{st['tlm_dropped']}, rx_dropped {st['rx_dropped']}, move_underruns "
              f"{st['move_underruns']}, tick_late (layer) {st['tick_late']}, tick {st['tick']}")
    tl = [f.fields for _, f in r.frames() if f.name == "TELEMETRY"]
    if x["enc"]:
        print(f"edges merged before their interrupt ran: {len(r.merged)}" + (
            f"; last TELEMETRY counts {[int(c) for c in tl[-1]['counts']]}"
            if tl and not r.resets else ""))
    worst_lat = max((r.isr[v].get("max_latency", 0) for v in (1, 2, 3, 4) if v in r.isr),
                    default=0)
    vecs = (1, 2, 3, 4, 25, 26, 29) if detail else ()
    for v in vecs:
        if v in r.isr:
            y = r.isr[v]
            line = (f"  {VEC[v]:18s} n={int(y['count']):7d} own max {int(y['max_excl']):3d} "
                    f"mean {y['mean_excl']:5.1f} cycles")
            if "max_latency" in y:
                line += f"; worst latency {int(y['max_latency'])} cycles"
            print(line)
    if x["enc"]:
        budget = 16e6 / EDGES / 4
        lat = worst_lat + SAMPLE_AFTER_ENTRY
        print(f"encoder: worst edge-to-sample {lat:.0f} cycles ({us(lat):.1f} us; vector entry "
              f"+{SAMPLE_AFTER_ENTRY}) against {budget:.0f} ({us(budget):.1f} us: B changes a "
              f"quarter pulse after A's edge at {EDGES}/s) -> margin {budget / lat:.1f}x")
    load = {}
    for name, vs in (("encoders", (1, 2, 3, 4)), ("UART", (25, 26)), ("ADC", (29,)),
                     ("control tick", (17,))):
        load[name] = sum(r.isr[v]["mean_excl"] * r.isr[v]["count"] for v in vs
                         if v in r.isr) / r.end
    print("CPU share: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in load.items()))


def main() -> None:
    S.check_toolchain()
    print("building (make -C firmware, the stub-core variant, and the real core with the rate "
          "limit lifted) ...")
    elf = S.build()
    stub = S.build("stub-1k", CORE="stub", TICK_HZ="1000")
    fast = S.build("fast", RATE_MAX_HZ="2000")  # 500 Hz and 1 kHz: beyond the default's 400

    def build_for(rate: float):
        return elf if rate <= 400 else fast
    syms = S.symbols(elf)
    sec = memory(elf)
    flash = sec.get(".text", 0) + sec.get(".data", 0)
    static = sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".noinit", 0)
    print("\n== memory (default build: real core, 200 Hz at boot, 1 Mbaud)")
    print(f"flash: {flash} B of 262144 ({100 * flash / 262144:.1f} %)")
    print(f"RAM static: {static} B of 8192 ({100 * static / 8192:.1f} %) "
          f"(.data {sec.get('.data', 0)}, .bss {sec.get('.bss', 0)})")
    big = sorted(((n, sz) for n, (a, sz) in syms.items() if sz >= 64), key=lambda x: -x[1])
    print("largest RAM objects: " + ", ".join(f"{n} {sz} B" for n, sz in big[:4]))

    runs = {
        "200 Hz, MOVING, 4 encoders at 25.7k-26k/s, TELEMETRY every tick":
            run_profiled(elf, 200.0, 1, 0.6, hist=True),
        "200 Hz, MOVING, encoders still, TELEMETRY every tick":
            run_profiled(elf, 200.0, 1, 0.3, encoders=False),
        # the build carries at most TLM_MAX_HZ = 250 telemetry frames/s: decimation 4
        "1 kHz, MOVING, 4 encoders at 25.7k-26k/s, TELEMETRY every 4th tick":
            run_profiled(fast, 1000.0, 4, 0.3),
        "1 kHz, MOVING, 4 encoders at 2.6k/s (a tenth of full speed), TELEMETRY every 4th tick":
            run_profiled(fast, 1000.0, 4, 0.3, edges=EDGES // 10),
        "1 kHz, MOVING, encoders still, TELEMETRY every 4th tick":
            run_profiled(fast, 1000.0, 4, 0.3, encoders=False),
        "1 kHz, configured and disarmed, encoders still, TELEMETRY every 4th tick":
            run_profiled(fast, 1000.0, 4, 0.2, encoders=False, move=False),
    }
    print("\n== the control tick's own cycles per state, and the main loop's budget (cycles per ms "
          "of 16000: busy = its own work, asleep = idle; windows of 40-50 ms, MOVING from 60 ms "
          "after the MOVE frame)")
    for rate, dec in ((200.0, 1), (1000.0, 4)):
        for enc in (False, True):
            parts = []
            for name, kw, ta, tb in (("DISARMED", dict(move=False, arm=False), 0.0, 0.05),
                                     ("ARMED", dict(move=False), 0.0, 0.05),
                                     ("MOVING", dict(move=True), 0.06, 0.1)):
                w = window_costs(build_for(rate), rate, dec, ta, tb, encoders=enc, **kw)
                if w is None:
                    parts.append(f"{name}: watchdog reset")
                    continue
                st = w["state"][0] if w["state"][0] == w["state"][1] else "->".join(w["state"])
                share = 100 * w["tick"] * rate / 16e6
                parts.append(f"{name} tick {w['tick']:.0f} ({share:.0f} %), "
                             f"main busy {w['busy']:.0f} asleep {w['asleep']:.0f}"
                             + ("" if st == name else f" [state {st}]"))
            print(f"{rate:6.0f} Hz, encoders {'26k/s x4' if enc else 'still'}: " + "; ".join(parts))
    print("main-loop budget while MOVING: a knot (profile, sin, cos, 4 IK) ~13k cycles every "
          "M ticks (M = 1 up to 200 Hz, knots at <= 125 Hz above: cs_knot_m) + a TELEMETRY "
          "frame's framing ~1.5k + a config check step ~3k every 2M ticks")

    print("\n== which control rates carry a MOVE (0.15 m, 0.2 rad, a_max 0.5 m/s^2), and up to "
          "which encoder speed (4 encoders at a share of 26k pulses/s; 0.4 s MOVING: no late "
          "tick, no MOVE underrun, no watchdog reset); peak: the longest tick, nested interrupts "
          "included, as the firmware reports it (STATUS_REPLY.tick_peak_us)")
    for rate, dec in ((200.0, 1), (250.0, 1), (400.0, 2), (500.0, 2), (1000.0, 4)):
        carried, why = None, ""
        for frac in (1.0, 0.5, 0.2, 0.1, 0.05):
            x = run_profiled(build_for(rate), rate, dec, 0.4, edges=int(EDGES * frac))
            st, t = x["status"], x["r"].isr[17]
            if x["r"].resets or st is None:
                why = why or f"at {frac:g} of full speed: watchdog reset (ticks back to back)"
                continue
            ok = x["late"] == 0 and st["move_underruns"] == 0
            if ok:
                carried = (frac, st["tick_peak_us"], t["mean_excl"])
                break
            why = why or (f"at {frac:g}: {x['late']} late ticks, {st['move_underruns']} MOVE "
                          f"underruns, state {STATE_NAMES.get(st['state'], st['state'])}")
        period = 1e6 / rate
        lim = "" if rate <= 400 else " [beyond the default build's 400 Hz]"
        if carried:
            frac, peak, mean = carried
            print(f"  {rate:5.0f} Hz (M = {knot_m(rate)}){lim}: carries it up to {frac:g} of "
                  f"full speed ({int(EDGES * frac)}/s); tick mean {mean:.0f} cycles "
                  f"({100 * mean * rate / 16e6:.0f} %), peak {peak} us of {period:.0f} "
                  f"({100 * peak / period:.0f} %)" + (f"; {why}" if why else ""))
        else:
            print(f"  {rate:5.0f} Hz (M = {knot_m(rate)}){lim}: does not carry it even at 0.05 "
                  f"of full speed; {why}")
    heap = syms.get("__heap_start", (static + 0x200, 0))[0]
    min_sp = min(x["r"].min_sp for x in runs.values())
    print(f"stack: high-water 0x{min_sp:04x} -> {RAMEND - min_sp} B used at most; "
          f"margin between the static data (ends 0x{heap:04x}) and the deepest stack: "
          f"{min_sp - heap} B")
    for i, (title, x) in enumerate(runs.items()):
        report(title, x, detail=(i == 0))
        if i == 0:
            r, tick = x["r"], x["r"].isr[17]
            h = S.histogram_by_function(elf, [ln for ln in r.lines if ln.startswith("hist")])
            tot = sum(h.values()) or 1
            print("where the tick's own cycles go: " + ", ".join(
                f"{k} {100 * v / tot:.0f} %" for k, v in list(h.items())[:8]))
            layer = sum(v for k, v in h.items()
                        if k in ("control_tick", "hal_pwm_apply", "__vector_17"))
            print(f"  the AVR layer (snapshot, 32-bit counts, PWM registers): "
                  f"{layer / tick['count']:.0f} cycles a tick; the core: "
                  f"{(tot - layer) / tick['count']:.0f}")

    # the layer alone: the stub core (a few hundred cycles a tick) at 1 kHz
    s = S.Script()
    ns = [int(RATES[k] * 0.29) * (1 if k % 2 == 0 else -1) for k in range(4)]
    for k in range(4):
        s.enc(0.005, k, RATES[k], ns[k])
    s.text(0.1, "S").text(0.2, "S").text(0.3, "S").end(0.31)
    w0 = time.perf_counter()
    r = S.run(stub, s, profile=True)
    x = dict(r=r, wall=time.perf_counter() - w0, t0=0.005, late=None, status=None,
             rate=1000.0, dec=0, enc=True, move=False)
    report("the AVR layer on the stub core at 1 kHz, 4 encoders at 25.7k-26k/s", x,
           detail=False)
    last = r.tx_bytes().decode().strip().split("\n")[-1].split()
    print(f"stub's counts after the run: {[int(c) for c in last[1:5]]} (injected {ns})")

    print(f"\n== UART budget at {BAUD} baud (8N1: 10 bits a byte on the wire, "
          f"{BAUD // 10} B/s each way)")
    tlm = P.BY_NAME["TELEMETRY"].size + P.OVERHEAD
    sp = P.BY_NAME["STREAM_POINTS"].size + P.OVERHEAD
    hb = P.BY_NAME["HEARTBEAT"].size + P.OVERHEAD
    ack = P.BY_NAME["ACK"].size + P.OVERHEAD
    for rate in (200, 500, 1000):
        cap = BAUD / 10 / rate
        dec = max(1, -(-rate // 250))  # the build's TLM_MAX_HZ = 250
        out = tlm / dec + ack / P.STREAM_K  # telemetry + an ACK per STREAM_POINTS frame
        inn = sp / P.STREAM_K  # STREAM_POINTS: 3 set points a frame (heartbeats not needed)
        print(f"{rate:5d} Hz: {cap:5.0f} B per tick each way; out {out:5.1f} B/tick "
              f"(TELEMETRY {tlm} B every {dec} + ACKs) = {100 * out / cap:3.0f} %; "
              f"in {inn:5.1f} B/tick "
              f"(STREAM_POINTS {sp} B per {P.STREAM_K} ticks) = {100 * inn / cap:3.0f} %")
    r200 = runs["200 Hz, MOVING, 4 encoders at 25.7k-26k/s, TELEMETRY every tick"]["r"]
    rx = r200.isr.get(25, {}).get("mean_excl", 83)
    tx = r200.isr.get(26, {}).get("mean_excl", 69)
    cpu1k = (tlm / 4 + ack / 3) * 1000 * tx + sp / 3 * 1000 * rx
    cpu200 = ((tlm + ack / 3) * tx + sp / 3 * rx) * 200
    print(f"UART interrupts: {rx:.0f} cycles a byte received, {tx:.0f} a byte sent -> "
          f"{100 * cpu1k / 16e6:.0f} % of the CPU at 1 kHz (telemetry every 4th tick), "
          f"{100 * cpu200 / 16e6:.0f} % at 200 Hz (every tick)")
    print(f"500000 baud would give 50 B per 1 kHz tick: TELEMETRY alone ({tlm} B) would not fit; "
          f"hence 1000000 (exact at 16 MHz with U2X, UBRR0 = 1)")
    print(f"(HEARTBEAT, {hb} B, is needed only when nothing else is sent: any good frame "
          f"feeds the host watchdog)")


if __name__ == "__main__":
    main()
