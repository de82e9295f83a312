"""Speed of the closed-loop simulation, measured in one run: ``python benchmarks/bench_sim.py``.

1. A whole ``cablescaffold.simulate("paper-sim")`` run, warm (11.77 s of motion, controller at
   1 kHz, plant RK4 at 1 ms, everything logged): wall time, best of many repeats, and the
   real-time factor (target >= 1000x), with the share of each stage.
2. The first call in a fresh process (import included), with numba's on-disk cache warm and
   cleared (target < 5 s), and whether the compiled loop (``sim.loop._run_4``, the loop
   specialised to four cables) was loaded from the cache.
1b. With ``--baseline DIR`` (a checkout of an earlier commit, e.g. ``git worktree add DIR
   HEAD~1``): the warm whole run of that checkout and of this one, timed in alternating fresh
   processes on the same machine, and their ratio (target: within 5 %).
3. Side by side on paper-sim, whole runs: (a) the plant as a plain numpy right-hand side under
   ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6) with a Python PI controller
   (baseline_scipy.py), (b) MuJoCo stepping the platform on four tension-only tendons at the
   same 1 ms RK4 step, winches and PI in Python (baseline_mujoco.py). Their RMS tracking errors
   against ours, and the speed ratios (target: ours >= 100x faster than each).
4. Batch throughput (``cablescaffold.batch.run_batch``) over a 128-run kp x ki sweep of
   paper-sim: one worker (in this process) against ``os.cpu_count()`` worker processes.

Every figure and every ratio comes from this one run. Nothing is asserted: the script prints
each figure, its target and PASS/FAIL.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import baseline_mujoco  # noqa: E402
import baseline_scipy  # noqa: E402

import cablescaffold  # noqa: E402
from cablescaffold import batch  # noqa: E402
from cablescaffold.sim.scenario import load_scenario  # noqa: E402

SCENARIO = "paper-sim"
REPEATS = 40  # warm whole runs timed
BATCH_KP = [1000.0, 1500.0, 2000.0, 2500.0]
BATCH_KI = [float(v) for v in np.linspace(200.0, 900.0, 32)]  # 128 runs with BATCH_KP

COLD_CODE = """
import json, time
t0 = time.perf_counter()
import cablescaffold
from cablescaffold.sim import loop
res = cablescaffold.simulate("paper-sim")
t1 = time.perf_counter()
st = loop._run_4.stats  # the compiled closed loop for four cables (the paper rig)
print(json.dumps({"first_call": t1 - t0, "hits": sum(st.cache_hits.values()),
                  "misses": sum(st.cache_misses.values()), "cache": st.cache_path,
                  "rms_l1": res.metrics["rms_error"]["l1"]}))
"""


WARM_CODE = """
import json, sys, time
import cablescaffold
try:
    from cablescaffold.sim.scenario import load_scenario
except ImportError:  # a checkout from before the subpackages
    from cablescaffold.scenario import load_scenario
sc = load_scenario("paper-sim")
cablescaffold.simulate(sc)
ts = []
for _ in range(int(sys.argv[1])):
    t0 = time.perf_counter()
    cablescaffold.simulate(sc)
    ts.append(time.perf_counter() - t0)
print(json.dumps(ts))
"""


def warm_runs(src: Path, repeats: int) -> list[float]:
    """Warm whole paper-sim runs in a fresh process importing the package from ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", WARM_CODE, str(repeats)], capture_output=True,
                         text=True, env=env, check=True, cwd=tempfile.gettempdir()).stdout
    return json.loads(out.strip().splitlines()[-1])


def against_baseline(baseline: Path, rounds: int = 4, repeats: int = 40) -> None:
    """Section 1b: this checkout against ``baseline`` in alternating fresh processes."""
    ours_src = Path(cablescaffold.__file__).resolve().parents[1]
    base_src = baseline / "src"
    ours, base = [], []
    for _ in range(rounds):
        base += warm_runs(base_src, repeats)
        ours += warm_runs(ours_src, repeats)
    b, o = min(base), min(ours)
    bm, om = statistics.median(base), statistics.median(ours)
    print(f"1b. against the baseline checkout {baseline} ({rounds} alternating rounds of "
          f"{repeats} warm runs)")
    report("   baseline: best (median)", f"{b * 1e3:.2f} ({bm * 1e3:.2f}) ms", None, None)
    report("   this checkout: best (median)", f"{o * 1e3:.2f} ({om * 1e3:.2f}) ms", None, None)
    report("   ratio this / baseline, best", f"{o / b:.3f}", "<= 1.05", o / b <= 1.05)
    report("   ratio this / baseline, median", f"{om / bm:.3f}", None, None)


def timed(fn, repeats: int) -> list[float]:
    """Wall-clock times of ``repeats`` calls of ``fn``, s."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def report(label: str, value: str, target: str | None, ok: bool | None) -> None:
    """One figure line; ``ok=None`` for a reference figure without a target."""
    verdict = "" if ok is None else ("PASS" if ok else "FAIL")
    tgt = f"target {target:<10s} " if target else " " * 18
    print(f"{label:<50s} {value:>16s}   {tgt}{verdict}".rstrip())


def cold_call(env_extra: dict) -> dict:
    """First simulate() in a fresh interpreter; adds the process wall time (start to exit)."""
    env = {**os.environ, **env_extra}
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", COLD_CODE], capture_output=True, text=True,
                         env=env, check=True).stdout
    wall = time.perf_counter() - t0
    rec = json.loads(out.strip().splitlines()[-1])
    rec["process"] = wall
    return rec


def main(baseline: Path | None = None) -> None:
    import mujoco
    import numba
    import scipy

    sc = load_scenario(SCENARIO)
    motion = float(sc.duration)
    print(f"cablescaffold closed-loop benchmark: python {sys.version.split()[0]}, numpy "
          f"{np.__version__}, numba {numba.__version__}, scipy {scipy.__version__}, mujoco "
          f"{mujoco.__version__}, {os.cpu_count()} cores")
    print(f"scenario {SCENARIO}: {motion:.2f} s of motion, controller {sc.rate:g} Hz, plant RK4 "
          f"at {sc.step * 1e3:g} ms, {sc.controller}")

    # 1. warm whole run
    cablescaffold.simulate(SCENARIO)  # warm (loads the compiled kernels); result dropped
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t_all = timed(lambda: cablescaffold.simulate(SCENARIO), REPEATS)
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / REPEATS
    t_best, t_med = min(t_all), statistics.median(t_all)
    t_obj = min(timed(lambda: cablescaffold.simulate(sc), REPEATS // 2))
    stages: dict[str, list] = {}
    for _ in range(REPEATS // 2):  # the same runs again, timed stage by stage
        tm: dict = {}
        cablescaffold.simulate(SCENARIO, timings=tm)
        for k, v in tm.items():
            stages.setdefault(k, []).append(v)
    res = cablescaffold.simulate(SCENARIO)  # kept from here on
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t_kept = min(timed(lambda: cablescaffold.simulate(SCENARIO), REPEATS // 2))
    faults_kept = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / (REPEATS // 2)
    print(f"1. whole run, warm: simulate({SCENARIO!r}), {REPEATS} repeats")
    report("   wall time, best (median)", f"{t_best * 1e3:.2f} ({t_med * 1e3:.2f}) ms", None,
           None)
    report("   real-time factor (best)", f"{motion / t_best:.0f} x", ">= 1000 x",
           motion / t_best >= 1000)
    report("   real-time factor (median)", f"{motion / t_med:.0f} x", None, None)
    report("   simulate(Scenario object), best", f"{t_obj * 1e3:.2f} ms", None, None)
    report("   memory pages first touched per run", f"{faults:.0f}", None, None)
    report("   with an earlier result kept alive: best", f"{t_kept * 1e3:.2f} ms", None, None)
    report("     pages first touched per run (~1 us each here)", f"{faults_kept:.0f}", None,
           None)
    names = {"load": "load_scenario (built-in, parsed once per process)",
             "plan": "plan (trajectory, lengths, rates)", "check": "workspace check",
             "setup": "packs: controller, plant, sensors, logs",
             "loop": "compiled closed loop (sim.loop._run_4)",
             "post": "result arrays (lengths, power)", "metrics": "metrics"}
    print("   stages (median of 20 runs, simulate(..., timings=...)):")
    for key, label in names.items():
        report(f"     {label}", f"{statistics.median(stages[key]) * 1e3:.2f} ms", None, None)

    if baseline is not None:
        against_baseline(baseline)

    # 2. cold first call
    print("2. first call in a fresh process (import + simulate), numba on-disk cache")
    warm = [cold_call({}) for _ in range(3)]
    cleared = []
    for _ in range(2):
        d = tempfile.mkdtemp(prefix="numba-cache-")
        try:
            cleared.append(cold_call({"NUMBA_CACHE_DIR": d}))
        finally:
            shutil.rmtree(d, ignore_errors=True)
    w = min(warm, key=lambda r: r["first_call"])
    c = min(cleared, key=lambda r: r["first_call"])
    c_worst = max(cleared, key=lambda r: r["first_call"])
    loaded = all(r["hits"] >= 1 and r["misses"] == 0 for r in warm)
    report("   cache warm: first call (process)",
           f"{w['first_call']:.2f} ({w['process']:.2f}) s", "< 5 s", w["first_call"] < 5)
    report("   cache cleared: first call (process), best of 2",
           f"{c['first_call']:.2f} ({c['process']:.2f}) s", None, None)
    report("   cache cleared: first call (process), worst of 2",
           f"{c_worst['first_call']:.2f} ({c_worst['process']:.2f}) s", "< 5 s",
           c_worst["first_call"] < 5)
    report("   sim._run_4 (the loop) loaded from the cache",
           f"hits {sum(r['hits'] for r in warm)}, misses {sum(r['misses'] for r in warm)}",
           "loaded", loaded)
    report("   sim._run_4 with the cache cleared", f"compiled: misses {c['misses']}", None, None)
    same = all(r["rms_l1"] == res.metrics["rms_error"]["l1"] for r in warm + cleared)
    report("   same result as this process", "yes" if same else "NO", None, None)

    # 3. side by side
    print(f"3. side by side, whole {SCENARIO} run")
    t0 = time.perf_counter()
    out_a = baseline_scipy.run(SCENARIO)
    t_a = time.perf_counter() - t0
    t_b_all = []
    for _ in range(3):
        t0 = time.perf_counter()
        out_b = baseline_mujoco.run(SCENARIO)
        t_b_all.append(time.perf_counter() - t0)
    t_b = min(t_b_all)
    ours = res.metrics["rms_error"]
    keys = list(ours)
    print("   RMS tracking error   " + "".join(f"{k:>10s}" for k in keys))
    for label, rms in (("ours (mm, mrad)", ours), ("(a) scipy RK45", out_a["rms_error"]),
                       ("(b) MuJoCo", out_b["rms_error"])):
        print(f"   {label:<20s} " + "".join(f"{rms[k] * 1e3:10.4f}" for k in keys))
    dev_a = max(abs(out_a["rms_error"][k] / ours[k] - 1) for k in keys)
    dev_b = max(abs(out_b["rms_error"][k] / ours[k] - 1) for k in keys)
    report("   (a) largest RMS difference from ours", f"{dev_a * 100:.3f} %", "< 5 %",
           dev_a < 0.05)
    report("   (b) largest RMS difference from ours", f"{dev_b * 100:.2f} %", None, None)
    report("   (a) scipy solve_ivp RK45 + Python PI", f"{t_a:.2f} s", None, None)
    report(f"       ({out_a['evaluations']} right-hand sides)", "", None, None)
    report("   (b) MuJoCo mj_step + Python winches/PI, best of 3", f"{t_b:.3f} s", None, None)
    report("   ours (best of section 1)", f"{t_best * 1e3:.2f} ms", None, None)
    report("   ours vs (a): speed ratio", f"{t_a / t_best:.0f} x", ">= 100 x", t_a / t_best >= 100)
    report("   ours vs (b): speed ratio", f"{t_b / t_best:.0f} x", ">= 100 x", t_b / t_best >= 100)
    report("   ours vs (b): speed ratio, our median", f"{t_b / t_med:.0f} x", None, None)

    # 4. batch
    runs = batch.sweep(SCENARIO, kp=BATCH_KP, ki=BATCH_KI)
    nw = os.cpu_count() or 1
    print(f"4. batch: {len(runs)} runs ({len(BATCH_KP)} kp x {len(BATCH_KI)} ki), run_batch")
    t0 = time.perf_counter()
    batch.run_batch(runs[:nw], workers=nw)  # start the pool (workers load the cache)
    t_start = time.perf_counter() - t0
    seq = min(timed(lambda: batch.run_batch(runs, workers=1), 3))
    par = min(timed(lambda: batch.run_batch(runs, workers=nw), 3))
    same = batch.run_batch(runs, workers=nw) == batch.run_batch(runs, workers=1)
    batch.shutdown()
    report("   pool start-up (spawn, first call)", f"{t_start:.2f} s", None, None)
    report("   1 worker (in this process)", f"{len(runs) / seq:.1f} runs/s", None, None)
    report(f"   {nw} worker processes", f"{len(runs) / par:.1f} runs/s", None, None)
    report(f"   scaling {nw} workers / 1", f"{seq / par:.2f} x", f"~{nw} x", None)
    report("   metrics identical to the sequential runs", "yes" if same else "NO", None, None)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="a checkout of an earlier commit (section 1b)")
    args = ap.parse_args()
    if args.baseline is not None and not (args.baseline / "src" / "cablescaffold").is_dir():
        ap.error(f"--baseline: {args.baseline} has no src/cablescaffold")
    main(args.baseline)
