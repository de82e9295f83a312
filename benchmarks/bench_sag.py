"""Speed of the sagging cable in every layer, in one run: ``python benchmarks/bench_sag.py``.

1. 10^6 catenary solves (model/cable.py ``catenary_solve``) of a facade rope along a path,
   each warm-started from the previous one, on one core; and the same 10^6 cold-started.
   Target: warm under 1 s.
2. Sag-aware inverse kinematics (model/equilibrium.py ``solve_inverse``: the fixed point of
   the tension distribution with the catenaries' directions) of 10^5 poses of the ``facade``
   rig: random poses over its work area, and a path. Target: under 2 s.
3. ``facade-traverse`` and ``facade-lift`` simulated with catenary cables, warm: the
   real-time factor of the whole run and of the compiled loop alone. Target: >= 100x.
4. The paper rig with ``model = "straight"``, side by side with a baseline release (``--base
   REF``, default the release before the cable became one concept): ``paper-sim`` and
   ``paper-test1`` in alternating fresh processes of each tree, best of several runs each.
   Target: ratio this tree / baseline <= 1.05 for the whole run.

Nothing is asserted: the script prints each figure, its target and PASS/FAIL.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
BASE_REF = "7ad07b4"  # the last release with the straight cable implemented in seven places


def report(label: str, value: str, target: str | None, ok: bool | None) -> None:
    verdict = "" if ok is None else ("PASS" if ok else "FAIL")
    tgt = f"target {target:<10s} " if target else " " * 18
    print(f"{label:<58s} {value:>14s}   {tgt}{verdict}".rstrip())


def bench_solves(count: int) -> None:
    from cablescaffold.model.cable import catenary_solve
    from cablescaffold.model.rig import load_rig

    rig = load_rig("facade")
    EA, w = float(rig.stiffness[0]), float(rig.cable_weight[0])

    @njit(cache=False)
    def along(count, warm):
        # the upper-left rope while the platform crosses the wall: h 2..10 m, v -3..-12 m
        Fx, Fz = -1.0, 0.0
        iters = 0
        bad = 0
        for k in range(count):
            s = k / count
            h = 2.0 + 8.0 * s
            v = -12.0 + 9.0 * s
            L0 = math.sqrt(h * h + v * v) * (1.0 - 3e-4)
            if not warm:
                Fx, Fz = -1.0, 0.0
            Fx, Fz, st, it = catenary_solve(h, v, L0, EA, w, Fx, Fz)
            iters += it
            bad += st != 0
        return iters, bad

    along(1000, True)
    along(1000, False)
    for warm in (True, False):
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            iters, bad = along(count, warm)
            best = min(best, time.perf_counter() - t0)
        label = f"1. {count:.0e} catenary solves, {'warm' if warm else 'cold'}-started"
        report(label, f"{best:.3f} s", "< 1 s" if warm else None,
               best < 1.0 if warm else None)
        print(f"   {iters / count:.2f} Newton iterations per solve, {bad} not OK, "
              f"{1e9 * best / count:.0f} ns per solve")


def bench_ik(count: int) -> None:
    from cablescaffold.model.equilibrium import solve_inverse
    from cablescaffold.model.rig import load_rig

    rig = load_rig("facade")
    rng = np.random.default_rng(7)
    random = np.column_stack([rng.uniform(2.5, 9.5, count), rng.uniform(1.0, 11.5, count),
                              rng.uniform(-0.05, 0.05, count)])
    s = np.linspace(0.0, 1.0, count)
    path = np.column_stack([2.5 + 6.0 * s, 1.5 + 9.0 * s, np.zeros(count)])
    solve_inverse(rig, random[:200])
    for name, poses in (("random poses over the work area", random), ("a path", path)):
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            eq = solve_inverse(rig, poses)
            best = min(best, time.perf_counter() - t0)
        f = eq.statics.feasible
        report(f"2. sag-aware IK of {count:.0e} facade poses, {name}", f"{best:.3f} s",
               "< 2 s", best < 2.0)
        print(f"   {eq.iterations} fixed-point iterations at most, {100 * f.mean():.1f} % "
              f"feasible, largest equilibrium residual {np.max(eq.residual[f]):.2g} N "
              f"({np.max(eq.residual[f]) / (rig.mass * 9.81):.1g} of the weight)")


def bench_facade_runs(repeats: int) -> None:
    import cablescaffold as cs

    for name in ("facade-traverse", "facade-lift"):
        cs.simulate(name)
        best, loop = math.inf, math.inf
        for _ in range(repeats):
            tm: dict = {}
            t0 = time.perf_counter()
            res = cs.simulate(name, timings=tm)
            best = min(best, time.perf_counter() - t0)
            loop = min(loop, tm["loop"])
        T = float(res.t[-1])
        report(f"3. {name} ({T:.1f} s of motion), whole run", f"{T / best:.0f}x real time",
               ">= 100x", T / best >= 100)
        print(f"   loop alone {T / loop:.0f}x real time ({loop:.3f} s); the rest is planning "
              f"with sag ({tm['plan']:.3f} s) and the workspace check ({tm['check']:.3f} s)")


_CHILD = r"""
import json, sys, time
import cablescaffold as cs
names = sys.argv[1].split(",")
repeats = int(sys.argv[2])
out = {"file": cs.__file__}
for name in names:
    cs.simulate(name)  # compile or load the caches
    best = loop = float("inf")
    for _ in range(repeats):
        tm = {}
        t0 = time.perf_counter()
        cs.simulate(name, timings=tm)
        best = min(best, time.perf_counter() - t0)
        loop = min(loop, tm["loop"])
    out[name] = {"run": best, "loop": loop}
print(json.dumps(out))
"""


def _tree(ref: str, where: Path) -> Path:
    """A worktree of ``ref`` under ``where`` (its src/ on PYTHONPATH stands for it)."""
    tree = where / "base"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-f", "--detach", str(tree),
                    ref], check=True, capture_output=True)
    return tree


def _child(src: Path, names: list[str], repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    r = subprocess.run([sys.executable, "-c", _CHILD, ",".join(names), str(repeats)],
                       env=env, capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench_straight(ref: str, rounds: int, repeats: int) -> None:
    names = ["paper-sim", "paper-test1"]
    with tempfile.TemporaryDirectory() as tmp:
        try:
            tree = _tree(ref, Path(tmp))
        except subprocess.CalledProcessError as exc:
            print(f"4. baseline {ref}: no worktree ({exc.stderr.strip()}); skipped")
            return
        try:
            got = {"this": [], "base": []}
            for _ in range(rounds):  # alternate, so that load on the machine hits both alike
                got["base"].append(_child(tree / "src", names, repeats))
                got["this"].append(_child(ROOT / "src", names, repeats))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(tree)], capture_output=True)
    print(f"   baseline {ref} from {got['base'][0]['file']}")
    for name in names:
        for part in ("run", "loop"):
            a = min(g[name][part] for g in got["this"])
            b = min(g[name][part] for g in got["base"])
            ratio = a / b
            report(f"4. {name} with straight cables, {part}: this / {ref}",
                   f"{ratio:.3f}", "<= 1.05" if part == "run" else None,
                   ratio <= 1.05 if part == "run" else None)
            print(f"   this tree {1e3 * a:.1f} ms, baseline {1e3 * b:.1f} ms")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solves", type=int, default=10**6)
    ap.add_argument("--poses", type=int, default=10**5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3, help="alternating processes per tree")
    ap.add_argument("--base", default=BASE_REF, help="baseline git ref for figure 4")
    ap.add_argument("--skip-base", action="store_true", help="leave figure 4 out")
    a = ap.parse_args(argv)
    print(f"cablescaffold sag benchmark, {os.cpu_count()} cores, numba threads not used")
    bench_solves(a.solves)
    bench_ik(a.poses)
    bench_facade_runs(a.repeats)
    if not a.skip_base:
        bench_straight(a.base, a.rounds, a.repeats)


if __name__ == "__main__":
    main()
