"""Speed of the tension distribution and of whole runs with more cables, in one run:
``python benchmarks/bench_cables.py`` (``--poses N`` to change the 1e6 of figure 1).

1. Tensions of 1e6 random poses (minimum-tension method, gravity) on the paper rig extended
   to n = 5, 6, 8 cables: ``statics.tensions`` (the compiled active-set kernel,
   model/tension_lp.py), warm (compiled beforehand), against scipy's HiGHS programs
   (``statics._tensions_highs``, the path of earlier releases) on a subsample, with their
   agreement there (margin, objective, verdict). Target: n = 8 under 5 s on one core, at
   least 100x faster than HiGHS per pose.
2. ``paper-sim`` (11.77 s of motion) on rigs of 4, 5, 6 and 8 cables: the whole run, warm,
   best of several: real-time factor and the time of each stage (plan, workspace check,
   loop, metrics; the rest is load, setup, post). Target: 8 cables at >= 500x real time.
3. How the cost grows with n (4 ... 10): microseconds per pose of the kernel over random
   poses (each pose from scratch) and along paper-sim's path (warm-started from pose to
   pose), and the iterations per pose (null-space active-set iterations; on cold poses one
   for the pair scan plus one per basis of the minimum-tension dual simplex).

Nothing is asserted: the script prints each figure, its target and PASS/FAIL.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time

import numpy as np

import cablescaffold as cs
from cablescaffold import statics
from cablescaffold.control import plan
from cablescaffold.model.kinematics import structure_matrix
from cablescaffold.model.rig import load_rig, rig_from_dict, rig_to_dict
from cablescaffold.model.tension_lp import tensions_batch
from cablescaffold.sim.scenario import load_scenario

SUBSAMPLE = 300  # poses solved by HiGHS in figure 1
SIM_REPEATS = 15


def rig_with_cables(n: int):
    """The paper rig with ``n`` cables (4 to 10): the four corner cords, then mid-side and
    upper anchors with attachments on the platform's edges."""
    d = copy.deepcopy(rig_to_dict(load_rig("paper")))
    w, h = d["frame"]["width"], d["frame"]["height"]
    extra_a = [[0.0, h / 2], [w, h / 2], [w / 2, h], [w / 2, 0.0], [0.0, 0.85 * h],
               [w, 0.85 * h]]
    extra_c = [[-0.079, 0.0], [0.079, 0.0], [0.0, 0.014], [0.0, -0.014], [-0.05, 0.014],
               [0.05, 0.014]]
    d["cables"]["anchors"] = [list(v) for v in d["cables"]["anchors"]] + extra_a[:n - 4]
    d["cables"]["attachments"] = [list(v) for v in d["cables"]["attachments"]] + extra_c[:n - 4]
    d["name"] = f"paper-{n}"
    return rig_from_dict(d)


def report(label: str, value: str, target: str | None, ok: bool | None) -> None:
    verdict = "" if ok is None else ("PASS" if ok else "FAIL")
    tgt = f"target {target:<10s} " if target else " " * 18
    print(f"{label:<50s} {value:>14s}   {tgt}{verdict}".rstrip())


def random_poses(count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.12, 0.48, count), rng.uniform(0.05, 0.65, count),
                            rng.uniform(-0.5, 0.5, count)])


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def kernel(rig, poses, wrenches, full: bool, warm: bool):
    """The compiled kernel itself; returns the iterations per pose."""
    N, n = poses.shape[0], rig.n
    T = np.empty((N, n)) if full else np.empty((1, n))
    out = (np.empty(N, bool), np.empty(N, bool), np.empty(N, np.int64), np.empty(N))
    iters = np.empty(N, np.int64)
    tensions_batch(poses, wrenches, rig.anchors, rig.attachments, rig.t_min, rig.t_max, 0,
                   np.zeros((1, n)), full, warm, T, *out, iters)
    return iters


def figure_tensions(n_poses: int) -> None:
    print(f"1. tensions of {n_poses:.0e} random poses (min method, gravity): compiled kernel "
          f"against HiGHS on {SUBSAMPLE} of them")
    poses = random_poses(n_poses)
    for n in (5, 6, 8):
        rig = rig_with_cables(n)
        statics.tensions(rig, poses[:10])  # compile or load the cached kernel
        t_ours = best_of(lambda rig=rig: statics.tensions(rig, poses), 2)
        res = statics.tensions(rig, poses)
        sub = poses[:: max(1, n_poses // SUBSAMPLE)][:SUBSAMPLE]
        W = structure_matrix(rig, sub)
        t0 = time.perf_counter()
        ref = statics._tensions_highs(W, np.broadcast_to(rig.weight, sub.shape), rig.t_min,
                                      rig.t_max, "min", None)
        t_highs = (time.perf_counter() - t0) / len(sub)
        mine = statics.tensions(rig, sub)
        dm = np.max(np.abs(mine.margin - ref.margin) / np.maximum(1.0, np.abs(ref.margin)))
        both = mine.feasible & ref.feasible
        dobj = np.max(np.abs(mine.tensions[both].sum(-1) - ref.tensions[both].sum(-1))
                      / np.maximum(1.0, ref.tensions[both].sum(-1)))
        agree = (np.array_equal(mine.feasible, ref.feasible)
                 and np.array_equal(mine.wrench_closure, ref.wrench_closure))
        per = t_ours / n_poses
        print(f"   n = {n}: feasible {100 * float(np.mean(res.feasible)):.1f} %; on the "
              f"subsample: verdicts and closure {'agree' if agree else 'DIFFER'}, "
              f"margin rel. diff {dm:.1e}, objective rel. diff {dobj:.1e}")
        target = "< 5 s" if n == 8 else None
        report(f"   n = {n} statics.tensions, {n_poses:.0e} poses", f"{t_ours:.2f} s", target,
               (t_ours * 1e6 / n_poses < 5.0) if n == 8 else None)
        report(f"   n = {n} per pose: compiled / HiGHS",
               f"{per * 1e6:.2f} / {t_highs * 1e6:.0f} us", None, None)
        report(f"   n = {n} speed-up per pose over HiGHS", f"{t_highs / per:.0f}x",
               ">= 100x", t_highs / per >= 100)


def figure_sim() -> None:
    print(f"2. paper-sim (whole run, warm, best of {SIM_REPEATS}) with more cables")
    base = load_scenario("paper-sim")
    print(f"   {'cables':>6s} {'wall ms':>8s} {'x real time':>12s} {'plan':>6s} {'check':>6s} "
          f"{'loop':>6s} {'metrics':>7s} {'rest':>6s}  (ms)")
    rtf8 = None
    for n in (4, 5, 6, 8):
        sc = base if n == 4 else base.with_(rig=rig_with_cables(n))
        res = cs.simulate(sc)  # compile or load from the cache
        best, split = float("inf"), None
        for _ in range(SIM_REPEATS):
            tm: dict = {}
            t0 = time.perf_counter()
            cs.simulate(sc, timings=tm)
            dt = time.perf_counter() - t0
            if dt < best:
                best, split = dt, tm
        rtf = float(res.t[-1]) / best
        rtf8 = rtf if n == 8 else rtf8
        rest = best - split["plan"] - split["check"] - split["loop"] - split["metrics"]
        print(f"   {n:>6d} {best * 1e3:>8.2f} {rtf:>11.0f}x {split['plan'] * 1e3:>6.2f} "
              f"{split['check'] * 1e3:>6.2f} {split['loop'] * 1e3:>6.2f} "
              f"{split['metrics'] * 1e3:>7.2f} {rest * 1e3:>6.2f}")
    report("   8 cables, real-time factor", f"{rtf8:.0f}x", ">= 500x", rtf8 >= 500)


def figure_growth() -> None:
    print("3. cost per pose against n: the kernel over 2e5 random poses (no warm start, "
          "tensions) and along paper-sim's path (warm, motion check)")
    print(f"   {'n':>3s} {'random us':>10s} {'iters':>6s} {'path us':>8s} {'iters':>6s}")
    poses = random_poses(200_000, seed=1)
    base = load_scenario("paper-sim")
    for n in range(4, 11):
        rig = rig_with_cables(n)
        w = np.ascontiguousarray(np.broadcast_to(rig.weight, poses.shape))
        kernel(rig, poses[:10], w[:10], True, False)
        t_r = best_of(lambda rig=rig, w=w: kernel(rig, poses, w, True, False), 2)
        it_r = kernel(rig, poses, w, True, False).mean()
        ref = plan(rig, base.trajectory, base.rate, duration=base.duration)
        P = np.ascontiguousarray(ref.pose)
        wp = np.ascontiguousarray(statics.platform_wrench(rig, ref.acceleration))
        t_p = best_of(lambda rig=rig, P=P, wp=wp: kernel(rig, P, wp, False, True), 5)
        it_p = kernel(rig, P, wp, False, True).mean()
        print(f"   {n:>3d} {t_r / len(poses) * 1e6:>10.2f} {it_r:>6.1f} "
              f"{t_p / len(P) * 1e6:>8.3f} {it_p:>6.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=1_000_000)
    args = ap.parse_args()
    print(f"cablescaffold cable-count benchmark (python {sys.version.split()[0]}, numpy "
          f"{np.__version__}, one core)")
    figure_tensions(args.poses)
    figure_sim()
    figure_growth()


if __name__ == "__main__":
    main()
