"""Figures of the operator console, measured in a real browser (Playwright driving the
Debian chromium) against ``cablescaffold console --virtual`` (real time).

    python benchmarks/bench_console.py [--seconds S] [--watchers N] [--estops K]

1. the page's update rate (new telemetry states drawn per second) and the end-to-end
   latency, from the host's reception of a TELEMETRY frame to the browser's drawing of it
   (both clocks are this machine's), at rest and during motion; with 1 and with N pages;
2. the server's CPU use while it streams (the console process alone; the virtual rig runs
   in its own process and is given beside it);
3. the emergency stop: rig ticks from the ESTOP's arrival to PWM off (ground truth,
   plant.csv), and in wall time: click to the server, the server's request to the
   firmware's ACK and to the first FAULT telemetry frame, click to FAULT drawn on the page.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import psutil
from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"]
START = (0.30, 0.35, 0.0)


def plant(log: Path) -> dict:
    with (log / "plant.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:] if len(r) == len(names)])
    return {k: data[:, j] for j, k in enumerate(names)}


def status(url: str) -> dict:
    with urllib.request.urlopen(url + "api/status", timeout=5) as r:
        return json.loads(r.read())


def wait(cond, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    raise TimeoutError


def click(page, name):
    page.evaluate("document.getElementById('message').textContent = ''")
    page.get_by_role("button", name=name, exact=True).click()
    page.wait_for_function("document.getElementById('message').textContent.length > 0",
                           timeout=15000)
    return page.locator("#message").inner_text()


def state(page):
    return page.locator("#view").get_attribute("data-state")


def cpu(procs, seconds):
    t0 = [p.cpu_times() for p in procs]
    w0 = time.monotonic()
    time.sleep(seconds)
    w = time.monotonic() - w0
    return [100.0 * ((b.user + b.system) - (a.user + a.system)) / w
            for a, b in zip(t0, [p.cpu_times() for p in procs], strict=True)]


def reset_latency(pages):
    for p in pages:
        p.evaluate("window.consoleStats.latency = []; window.consoleStats.drawTimes = []")


def page_figures(page):
    s = page.evaluate("window.consoleStats")
    lat = np.array(s["latency"])
    return (s["fps"], s["recvRate"], np.median(lat), np.percentile(lat, 95),
            s.get("wsDropped") or 0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--watchers", type=int, default=4)
    ap.add_argument("--estops", type=int, default=5)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-console-"))
    log = tmp / "rig"
    proc = subprocess.Popen([sys.executable, "-m", "cablescaffold.cli", "console", "--virtual",
                             "--pose", *map(str, START), "--http", "127.0.0.1:0", "--log",
                             str(log), "--runs", str(tmp / "runs")], stdout=subprocess.PIPE,
                            text=True)
    try:
        url = proc.stdout.readline().split()[-1]
        server = psutil.Process(proc.pid)
        wait(lambda: server.children(), 10)
        rig = server.children()[0]
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True,
                                   args=ARGS)
            page = b.new_page(viewport={"width": 1280, "height": 1000})
            page.goto(url)
            wait(lambda: page.evaluate("window.consoleStats.states") > 3)
            print(click(page, "Home"), "|", click(page, "Arm"))
            time.sleep(1.0)
            rows = []

            def measure(label, pages, motion):
                reset_latency(pages)
                if motion:
                    jog = {"n": 0}

                    def go():
                        jog["n"] += 1
                        page.fill("#step-mm", "30")
                        click(page, "Jog x+" if jog["n"] % 2 else "Jog x-")
                    go()
                    end = time.monotonic() + a.seconds
                    c = [0.0, 0.0]
                    k = 0
                    while time.monotonic() < end:
                        r = cpu([server, rig], 1.0)
                        c = [c[0] + r[0], c[1] + r[1]]
                        k += 1
                        if state(page) == "ARMED":
                            go()
                    c = [c[0] / k, c[1] / k]
                else:
                    c = cpu([server, rig], a.seconds)
                fps, recv, med, p95, drop = page_figures(page)
                rows.append((label, fps, recv, med, p95, drop, c[0], c[1]))

            measure("1 page, at rest", [page], False)
            measure("1 page, jogging", [page], True)
            wait(lambda: state(page) == "ARMED", 10)
            ctx = [b.new_context() for _ in range(a.watchers)]
            watchers = [c.new_page() for c in ctx]
            for w in watchers:
                w.goto(url)
            time.sleep(1.0)
            measure(f"{a.watchers + 1} pages, at rest", [page, *watchers], False)
            measure(f"{a.watchers + 1} pages, jogging", [page, *watchers], True)
            for c in ctx:
                c.close()
            wait(lambda: state(page) == "ARMED", 10)
            print("\npage update rate and latency (host's reception of the telemetry frame "
                  "-> drawn in the browser), server CPU")
            print(f"{'':24s} {'drawn/s':>8s} {'recv/s':>7s} {'lat med':>8s} {'lat p95':>8s} "
                  f"{'dropped':>7s} {'console CPU':>11s} {'rig CPU':>8s}")
            for r in rows:
                print(f"{r[0]:24s} {r[1]:8.1f} {r[2]:7.1f} {r[3]:6.1f}ms {r[4]:6.1f}ms "
                      f"{r[5]:7d} {r[6]:10.1f}% {r[7]:7.1f}%")
            st = status(url)["server"]
            print(f"state built in {st['build_ms']:.2f} ms (last); broadcasts {st['broadcasts']}, "
                  f"late {st['late']}")
            # the emergency stop
            es = []
            for _ in range(a.estops):
                if state(page) == "FAULT":
                    click(page, "Clear fault")
                    wait(lambda: state(page) == "DISARMED")
                if state(page) == "DISARMED":
                    time.sleep(0.7)
                    g = plant(log)
                    page.fill("#home-x", f"{g['x'][-1]:.5f}")
                    page.fill("#home-y", f"{g['y'][-1]:.5f}")
                    page.fill("#home-th", f"{np.degrees(g['theta'][-1]):.4f}")
                    click(page, "Home")
                    click(page, "Arm")
                page.fill("#step-mm", "40")
                click(page, "Jog y+" if len(es) % 2 == 0 else "Jog y-")
                wait(lambda: state(page) == "MOVING", 5)
                time.sleep(0.4)
                k0 = plant(log)["t"].size
                page.get_by_role("button", name="Emergency stop", exact=True).click()
                wait(lambda: state(page) == "FAULT", 5)
                time.sleep(0.3)
                e = status(url)["estop"]
                shown = page.evaluate("window.consoleStats.estopShownMs")
                time.sleep(0.7)
                g = plant(log)
                kf = int(np.nonzero((g["state"] == 5) & (np.arange(g["t"].size) >= k0))[0][0])
                ka = int(np.nonzero(g["rx_frames"] >= g["rx_frames"][kf])[0][0])
                koff = ka + int(np.nonzero(g["enable"][ka:] == 0)[0][0])
                es.append(((koff - ka), (g["t"][koff] - g["t"][ka]) * 1e3,
                           (e["request"] - e["client_time"]) * 1e3, e["ack_ms"],
                           e["fault_ms"], shown))
            es = np.array(es, float)
            print(f"\nemergency stop ({a.estops} clicks during a move), median [max]")
            names = ("rig ticks, ESTOP arrival -> PWM off (ground truth)",
                     "  = rig time, ms", "click -> server, ms", "server: request -> ACK, ms",
                     "server: request -> first FAULT frame, ms",
                     "click -> FAULT drawn on the page, ms")
            for j, n in enumerate(names):
                print(f"  {n:44s} {np.median(es[:, j]):7.1f} [{np.max(es[:, j]):.1f}]")
            b.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
