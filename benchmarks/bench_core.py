"""Speed figures of the core, measured in one run: ``python benchmarks/bench_core.py``.

1. cable lengths of 1e6 poses: ``kinematics.cable_lengths`` against a plain vectorised numpy
   expression of the same formula written here (target: ratio <= 1.5);
2. tension distribution of 1e6 poses, n = 4, ``statics.tensions`` warm (target < 0.5 s);
3. a 400 x 400 workspace map, ``workspace.workspace_map`` (target < 0.5 s);
4. ``cablescaffold ik 0.1 0.1 0`` from process start to output (target < 0.5 s), with
   ``python -c pass`` as the interpreter's own start-up.

Each figure is the best of several repeats (``time.perf_counter``). Nothing is asserted: the
script prints each figure, its target and PASS/FAIL.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cablescaffold import kinematics, statics, workspace
from cablescaffold.model.rig import load_rig

N_POSES = 1_000_000


def best_of(fn, repeats: int) -> float:
    """Smallest wall-clock time of ``repeats`` calls of ``fn``, s."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def plain_lengths(anchors: np.ndarray, attachments: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """l_i = |a_i - p - R(theta) c_i| written directly in numpy, shape (N, n)."""
    x, y, th = poses[:, 0:1], poses[:, 1:2], poses[:, 2:3]
    c, s = np.cos(th), np.sin(th)
    cx, cy = attachments[:, 0], attachments[:, 1]
    dx = anchors[:, 0] - x - (c * cx - s * cy)
    dy = anchors[:, 1] - y - (s * cx + c * cy)
    return np.sqrt(dx * dx + dy * dy)


def report(label: str, value: str, target: str | None, ok: bool | None) -> None:
    """One figure line; ``ok=None`` for a reference figure without a target."""
    verdict = "" if ok is None else ("PASS" if ok else "FAIL")
    tgt = f"target {target:<10s} " if target else " " * 18
    print(f"{label:<44s} {value:>14s}   {tgt}{verdict}".rstrip())


def cli_command() -> list[str]:
    """The installed console script next to this interpreter (no shell shims), else PATH."""
    here = Path(sys.executable).parent / "cablescaffold"
    if here.is_file():
        return [str(here)]
    found = shutil.which("cablescaffold")
    return [found] if found else [sys.executable, "-m", "cablescaffold.cli"]


def main() -> None:
    rig = load_rig("paper")
    rng = np.random.default_rng(0)
    poses = np.column_stack([
        rng.uniform(0.12, 0.48, N_POSES),
        rng.uniform(0.05, 0.65, N_POSES),
        rng.uniform(-0.5, 0.5, N_POSES),
    ])
    print(f"cablescaffold core benchmark (python {sys.version.split()[0]}, numpy "
          f"{np.__version__}, best of several repeats)")

    # 1. cable lengths against plain numpy
    ref = plain_lengths(rig.anchors, rig.attachments, poses)
    got = kinematics.cable_lengths(rig, poses)
    assert np.allclose(got, ref, rtol=0, atol=1e-14), "cable_lengths disagrees with numpy"
    t_lib = best_of(lambda: kinematics.cable_lengths(rig, poses), 7)
    t_np = best_of(lambda: plain_lengths(rig.anchors, rig.attachments, poses), 7)
    ratio = t_lib / t_np
    print(f"1. cable lengths, {N_POSES:.0e} poses: kinematics.cable_lengths {t_lib * 1e3:.1f} ms,"
          f" plain numpy {t_np * 1e3:.1f} ms")
    report("   ratio cable_lengths / plain numpy", f"{ratio:.2f}", "<= 1.5", ratio <= 1.5)

    # 2. tension distribution, warm
    statics.tensions(rig, poses[:10])  # compile (or load the cached kernel)
    res = statics.tensions(rig, poses)
    t_ten = best_of(lambda: statics.tensions(rig, poses), 5)
    print(f"2. tensions, {N_POSES:.0e} poses (n = 4, min): feasible "
          f"{100 * float(np.mean(res.feasible)):.1f} %")
    report("   statics.tensions", f"{t_ten:.3f} s", "< 0.5 s", t_ten < 0.5)

    # 3. workspace map
    workspace.workspace_map(rig, resolution=20)  # warm
    t_map = best_of(lambda: workspace.workspace_map(rig, resolution=400), 5)
    wmap = workspace.workspace_map(rig, resolution=400)
    print(f"3. workspace map 400 x 400 (theta = 0): feasible {100 * wmap.feasible_fraction:.1f} %"
          f" of the frame")
    report("   workspace.workspace_map", f"{t_map:.3f} s", "< 0.5 s", t_map < 0.5)

    # 4. command-line start-up
    cmd = [*cli_command(), "ik", "0.1", "0.1", "0"]

    def run_cli():
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        assert "l1 = 0.586376 m" in out, out

    def run_pass():
        subprocess.run([sys.executable, "-c", "pass"], check=True)

    run_cli()  # warm the file cache
    t_cli = best_of(run_cli, 5)
    t_pass = best_of(run_pass, 5)
    print(f"4. '{' '.join(['cablescaffold', *cmd[-4:]])}' from process start to output "
          f"({cmd[0]})")
    report("   python -c pass (interpreter baseline)", f"{t_pass:.3f} s", None, None)
    report("   cablescaffold ik 0.1 0.1 0", f"{t_cli:.3f} s", "< 0.5 s", t_cli < 0.5)


if __name__ == "__main__":
    main()
