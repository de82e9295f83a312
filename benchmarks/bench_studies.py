"""Speed figures of the studies (printed; tests never time anything).

    python benchmarks/bench_studies.py            # throughput, scheduler overhead, design check
    python benchmarks/bench_studies.py --mc DIR   # also the 1000-draw Monte Carlo of the issue

Throughput: the same study (paper-test1 with tau0, EA, anchors and payload drawn, three
controllers) run in one process (:func:`cablescaffold.batch.run_batch` through the study's
in-process backend), and on a local dask cluster of 1 and 2 worker processes, side by side in
one run. The cluster's start-up (measured alone) is reported apart; the scheduler overhead per
run is the 1-worker cluster's time per run less the in-process time per run.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

SPEC = """
name = "{name}"
scenario = "paper-test1"
samples = {samples}
seed = 2024

[grid]
controller = ["pi", "pi+ff", "pi+ff+tension"]

[sample."plant.dry_friction"]
dist = "uniform"
low = 0.5
high = 1.5
mode = "scale"

[sample."plant.stiffness"]
dist = "uniform"
low = 0.5
high = 1.5
mode = "scale"

[sample."plant.anchors"]
dist = "uniform"
low = -0.002
high = 0.002
mode = "offset"
per_element = true

[sample."plant.mass"]
dist = "uniform"
low = 0.8
high = 1.2
mode = "scale"
"""


def _spec(folder: Path, name: str, samples: int):
    from cablescaffold.studies.study import load_spec

    p = folder / f"{name}.toml"
    p.write_text(SPEC.format(name=name, samples=samples))
    return load_spec(p)


def _cluster_start(workers: int) -> float:
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, host="127.0.0.1") as c, Client(c) as cl:
        cl.run(lambda: None)
    return time.perf_counter() - t


def throughput(samples: int) -> None:
    from cablescaffold.batch import run_batch
    from cablescaffold.sim.scenario import load_scenario
    from cablescaffold.studies.study import run_study

    run_batch([load_scenario("paper-test1")], workers=1)  # numba cache warm in this process
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = _spec(tmp, "bench", samples)
        n = spec.n_runs
        print(f"study throughput: {n} runs of paper-test1 ({samples} draws x 3 controllers), "
              f"{os.cpu_count()} CPUs")
        rows = []
        r = run_study(spec, tmp / "batch", backend="batch", figures=False)
        rows.append(("run_batch, 1 process", r.seconds, 0.0, r.table))
        base = r.seconds / n
        for w in (1, 2):
            start = _cluster_start(w)
            r = run_study(spec, tmp / f"dask{w}", workers=w, figures=False)
            rows.append((f"dask, {w} worker{'s' if w > 1 else ''}", r.seconds, start, r.table))
        ref = rows[0][3]
        print(f"  {'backend':22s} {'wall s':>8s} {'start s':>8s} {'runs/s':>8s} "
              f"{'runs/s excl. start':>19s} {'same table':>10s}")
        for name, sec, start, table in rows:
            same = all(np.array_equal(np.asarray(table[k]), np.asarray(ref[k]),
                                      equal_nan=np.asarray(ref[k]).dtype.kind == "f")
                       for k in ref)
            steady = n / max(1e-9, sec - start)
            print(f"  {name:22s} {sec:8.2f} {start:8.2f} {n / sec:8.1f} {steady:19.1f} "
                  f"{str(same):>10s}")
        d1 = rows[1]
        over = (d1[1] - d1[2]) / n - base
        print(f"  scheduler overhead per run (1 worker, start excluded, less in-process): "
              f"{1e3 * over:.2f} ms (in-process run: {1e3 * base:.2f} ms; "
              f"{10} runs per task)")


def design_time() -> None:
    from cablescaffold.studies.design import check_workspace

    check_workspace("paper", resolution=20)  # compiled kernels loaded
    for res, nth in ((200, 1), (200, 5)):
        t = time.perf_counter()
        c = check_workspace("paper", resolution=res, theta_range=(-0.2, 0.2) if nth > 1
                            else (0.0, 0.0), n_theta=nth)
        dt = time.perf_counter() - t
        k = res * res * nth * 17
        print(f"design check {res} x {res} grid, {nth} angle(s), 17 motions per pose: "
              f"{dt:.2f} s ({k / dt / 1e6:.2f} M pose-motions/s); ok = {c.ok}")


def monte_carlo(out: Path, samples: int, workers: int) -> None:
    from cablescaffold.studies.study import run_study

    out.mkdir(parents=True, exist_ok=True)
    spec = _spec(out, "mc-test1", samples)
    r = run_study(spec, out / "dask", workers=workers)
    print(f"Monte Carlo: {spec.n_runs} runs on {workers} workers in {r.seconds:.1f} s "
          f"({r.ran} run now, {r.resumed} resumed); failed {r.summary['failed']}")
    s = run_study(spec, out / "sequential", backend="batch", figures=False)
    same = all(np.array_equal(np.asarray(r.table[k]), np.asarray(s.table[k]),
                              equal_nan=np.asarray(s.table[k]).dtype.kind == "f")
               for k in s.table)
    print(f"  sequential (run_batch in process) {s.seconds:.1f} s; identical tables: {same}")
    for g, e in r.summary["groups"].items():
        p95 = ", ".join(f"{k.split('.')[1]} {1e3 * v:.3f}" for k, v in e["p95"].items()
                        if "theta" not in k)
        print(f"  {g:14s} runs {e['runs']:4d}  slack in {100 * e['slack_fraction']:5.1f} %  "
              f"p95 RMS error (mm): {p95}; theta {1e3 * e['p95']['rms_error.theta']:.2f} mrad")
    sens = r.summary["sensitivity"]
    print(f"  sensitivity of {sens['metric']} (Spearman): " + ", ".join(
        f"{k} {v:+.2f}" for k, v in list(sens["spearman"].items())[:6]))
    print(f"  files: {', '.join(str(p) for p in r.paths)}")
    (out / "mc_summary.json").write_text(json.dumps(r.summary, indent=2))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100, help="draws of the throughput study")
    ap.add_argument("--mc", type=Path, help="folder for the 1000-draw Monte Carlo")
    ap.add_argument("--mc-samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    throughput(a.samples)
    design_time()
    if a.mc:
        monte_carlo(a.mc, a.mc_samples, a.workers)


if __name__ == "__main__":
    main()
