"""A rig run overlaid on its simulation, in the paper's Fig 10/12 layout, and the RMS table
of a run in the layout of the paper's Tables 3-4."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .paper import PAPER_TABLES  # noqa: E402
from .plots import _MM, _REF, COLORS, STYLE, _time_axis  # noqa: E402

__all__ = ["figure_compare", "format_run_table"]

_SIM = dict(color="0.35", lw=1.0, label="simulation")
_RUN = dict(color="tab:red", lw=0.9, ls="--", label="rig run (measured)")


def figure_compare(run, sim):
    """(a) cord 1, (b) x, (c) y with their reference, (d)-(f) their errors, (g) motor 1
    current: the simulation and the run overlaid (the run's pose estimated from its
    encoders)."""
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(15.0, 7.2), constrained_layout=True)
        gs = fig.add_gridspec(2, 12)
        top = [fig.add_subplot(gs[0, 3 * i:3 * i + 3]) for i in range(4)]
        bot = [fig.add_subplot(gs[1, 4 * i:4 * i + 4]) for i in range(3)]
        panels = [("(a) cord 1 length", "l1 (m)", lambda r: r.lengths[:, 0],
                   lambda r: r.lengths_ref[:, 0]),
                  ("(b) platform x", "x (m)", lambda r: r.pose[:, 0],
                   lambda r: r.pose_ref[:, 0]),
                  ("(c) platform y", "y (m)", lambda r: r.pose[:, 1],
                   lambda r: r.pose_ref[:, 1])]
        for ax, (title, lab, act, ref) in zip(top[:3], panels, strict=True):
            ax.plot(sim.t, ref(sim), **_REF, label="reference")
            ax.plot(sim.t, act(sim), **_SIM)
            ax.plot(run.t, act(run), **_RUN)
            ax.set_ylabel(lab)
            ax.set_title(title)
            ax.legend(loc="best")
            _time_axis(ax, sim)
        errs = [(top[3], "(d) error of cord 1", "l1 - l1_ref (mm)",
                 lambda r: r.lengths[:, 0] - r.lengths_ref[:, 0]),
                (bot[0], "(e) error in x", "x - x_ref (mm)",
                 lambda r: r.pose[:, 0] - r.pose_ref[:, 0]),
                (bot[1], "(f) error in y", "y - y_ref (mm)",
                 lambda r: r.pose[:, 1] - r.pose_ref[:, 1])]
        for ax, title, lab, e in errs:
            for res, style in ((sim, _SIM), (run, _RUN)):
                v = e(res) * _MM
                rms = float(np.sqrt(np.nanmean(v**2))) if v.size else float("nan")
                ax.plot(res.t, v, **(style | {"label": f"{style['label']}: RMS {rms:.3f} mm"}))
            ax.axhline(0.0, color="0.5", lw=0.6)
            ax.set_ylabel(lab)
            ax.set_title(title)
            ax.legend(loc="best")
            _time_axis(ax, sim)
        ax = bot[2]
        for res, style in ((sim, _SIM), (run, _RUN)):
            i1 = res.current[:, 0]
            ax.plot(res.t, i1, **(style | {"label": f"{style['label']}: RMS "
                                                     f"{np.sqrt(np.nanmean(i1**2)):.3f} A"}))
        ax.axhline(0.0, color=COLORS.get("current", "0.5"), lw=0.6)
        ax.set_ylabel("motor 1 current i1 (A)")
        ax.set_title("(g) current of motor 1")
        ax.legend(loc="best")
        _time_axis(ax, sim)
        sc = sim.scenario
        fig.suptitle(f"Rig run beside its simulation (paper Fig 10/12 layout): scenario "
                     f"'{sc.name}', rig '{sc.rig.name}', control at {sc.rate:g} Hz; the run's "
                     "pose is estimated from its encoders", fontsize=10)
    return fig


def format_run_table(name: str, columns: dict[str, dict]) -> str:
    """The RMS rows of the paper's Tables 3-4 (|L1 - L1ref| .. |Py - Pyref|, orientation,
    I1..I4 RMS) for each named column of metrics (``{"run": metrics, ...}``), beside the
    paper's value when it gives one."""
    tab = PAPER_TABLES.get(name, {})
    title = tab.get("title", f"RMS errors of '{name}'")
    rows = [("|L1 - L1ref|", "l1"), ("|L2 - L2ref|", "l2"), ("|L3 - L3ref|", "l3"),
            ("|L4 - L4ref|", "l4"), ("|Px - Pxref|", "x"), ("|Py - Pyref|", "y"),
            ("orientation", "theta"), ("I1 (RMS)", "i1"), ("I2 (RMS)", "i2"),
            ("I3 (RMS)", "i3"), ("I4 (RMS)", "i4")]
    paper = {spec[1][-1]: spec for spec in tab.get("rows", [])}
    names = list(columns)
    lines = [title, f"  {'parameter':16s} {'unit':>4s} {'paper':>10s} "
             + " ".join(f"{c:>12s}" for c in names)]
    for label, key in rows:
        unit, factor = ("A", 1.0) if key.startswith("i") else \
            (("rad", 1.0) if key == "theta" else ("cm", 100.0))
        p = paper.get(key)
        pv = f"{p[4]:10.4g}" if p is not None else f"{'-':>10s}"
        vals = []
        for c in names:
            m = columns[c]
            v = (m.get("current", {}).get("rms", {}).get(key) if key.startswith("i")
                 else m.get("rms_error", {}).get(key))
            vals.append(f"{v * factor:12.4g}" if v is not None else f"{'-':>12s}")
        lines.append(f"  {label:16s} {unit:>4s} {pv} " + " ".join(vals))
    return "\n".join(lines) + "\n"
