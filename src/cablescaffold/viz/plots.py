"""Figures (matplotlib, file output): one consistent style for every plot of the project.

Figures of a :class:`~cablescaffold.sim.SimulationResult`, laid out as the paper's
(Guleç & Şafak, figures 6, 7, 8, 10 and 12), plus the cord tensions and the motion over the
workspace map. Each function returns a :class:`matplotlib.figure.Figure`;
:func:`write_figures` writes them all as PNGs with stable names, :func:`plot` picks one by
kind. Where the paper's text states the range of a curve (its figures carry no numbers we
could read), the axis covers that range and the paper's figure is drawn as a dotted line,
so ours and the paper's can be compared at a glance.

Units on the axes: m for positions and cord lengths, mm for errors, rad for angles, s, N, A, W.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..validate import atomic_path  # noqa: E402

__all__ = [
    "plot_workspace",
    "save_figure",
    "draw_frame",
    "STYLE",
    "COLORS",
    "FIGURES",
    "PAPER_FIGURES",
    "plot",
    "write_figures",
    "figure_reference",
    "figure_tracking",
    "figure_errors",
    "figure_hardware",
    "figure_tensions",
    "figure_workspace_path",
    "figure_kinds",
    "draw_platform",
    "figure_sag_comparison",
]

STYLE = {
    "figure.dpi": 110,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "font.size": 9,
    "legend.fontsize": 8,
    "legend.frameon": False,
}


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path

    Returns
    -------
    Path
    """
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, bbox_inches="tight")
    plt.close(fig)
    return p


def draw_frame(ax, rig) -> None:
    """Draw the frame outline and the anchors (numbered) on ``ax`` (metres)."""
    B, A = rig.frame_width, rig.frame_height
    ax.plot([0, B, B, 0, 0], [0, 0, A, A, 0], color="0.2", lw=1.5)
    ax.plot(rig.anchors[:, 0], rig.anchors[:, 1], "s", color="0.2", ms=6)
    off = 0.012 * max(A, B) / 0.7  # label offset, scaled with the frame: 12 mm on the paper's
    for i, (x, y) in enumerate(rig.anchors, start=1):
        dx = off if x < B / 2 else -off
        dy = off if y < A / 2 else -off
        ax.annotate(str(i), (x, y), (x + dx, y + dy), ha="center", va="center", fontsize=8)
    ax.set_aspect("equal")
    pad = 0.03 * max(A, B)
    ax.set_xlim(-pad, B + pad)
    ax.set_ylim(-pad, A + pad)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_workspace(wmap, ax=None):
    """Workspace map: tension margin over the feasible region, wrench-closure boundary, frame.

    Parameters
    ----------
    wmap : cablescaffold.workspace.WorkspaceMap
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    with plt.rc_context(STYLE):
        if ax is None:
            fig, ax = plt.subplots(figsize=(5.6, 6.0))
        else:
            fig = ax.figure
        rig = wmap.rig
        X, Y = np.meshgrid(wmap.x, wmap.y)
        margin = np.where(wmap.feasible, wmap.margin, np.nan)
        mesh = ax.pcolormesh(X, Y, margin, shading="auto", cmap="viridis")
        cb = fig.colorbar(mesh, ax=ax, shrink=0.8)
        cb.set_label("tension margin (N): distance of the best tensions from their bounds")
        infeasible = np.where(wmap.feasible, np.nan, 1.0)
        ax.contourf(X, Y, infeasible, levels=[0.5, 1.5], colors="none", hatches=["////"])
        if np.any(wmap.wrench_closure) and not np.all(wmap.wrench_closure):
            ax.contour(X, Y, wmap.wrench_closure.astype(float), levels=[0.5], colors="w",
                       linewidths=1.2, linestyles="--")
        draw_frame(ax, rig)
        th = np.degrees(wmap.thetas)
        th_text = f"theta = {th[0]:g} deg" if th.size == 1 else \
            f"theta from {th[0]:g} to {th[-1]:g} deg"
        ax.set_title(
            f"Workspace of rig '{rig.name}', {th_text}\n"
            f"colour: statically feasible ({100 * wmap.feasible_fraction:.0f} %), "
            f"hatched: infeasible,\ndashed white: wrench-closure boundary "
            f"({100 * wmap.closure_fraction:.0f} % inside)",
            fontsize=9,
        )
        return fig


# --------------------------------------------------------------------------------------------
# figures of a simulation result
# --------------------------------------------------------------------------------------------

# One colour per role, in every figure.
COLORS = {
    "actual": "C0",
    "reference": "0.15",
    "error": "C3",
    "paper": "C1",
    "power": "C2",
    "current": "C4",
    "slack": "C3",
    "cables": ("C0", "C1", "C2", "C4", "C5", "C6", "C7", "C8"),
}
_REF = {"color": COLORS["reference"], "ls": "--", "lw": 1.0}
_ACT = {"color": COLORS["actual"], "lw": 1.3}
_PAPER_LINE = {"color": COLORS["paper"], "ls": ":", "lw": 1.4}

# What the paper's text states about its figures (its images carry no readable numbers):
# ranges of the curves and the largest errors, SI. Keyed by scenario name, then by curve.
PAPER_FIGURES = {
    "paper-sim": {
        "figure": "Figs 6-8",
        "l1_ref": (0.25, 0.60),    # Fig 6c: "starts at around 0.6 m and shrinks to about 0.25 m"
        "x": (0.10, 0.30),         # Fig 7b: "x starts at 0.1 m and ends at 0.3 m"
        "y": (0.10, 0.60),         # Fig 7b: "y starts at 0.1 m and ends at 0.6 m"
        "e_l1": 0.6e-3,            # Fig 8a: "maximum error in cord 1 position is about 0.6 mm"
        "e_x": 1e-3,               # Fig 8b-c: "accuracy of less than one millimeter"
        "e_y": 1e-3,
        "e_theta": 0.01,           # Fig 8d: "maximum angular position error is around 0.01 rad"
        "power": 35.0,             # Fig 8e: "a maximum power of about 35 W"
    },
    "paper-test1": {
        "figure": "Fig 10",
        "x": (0.10, 0.50),
        "y": (0.10, 0.60),
        "e_l1": 5e-3,              # Fig 10d: "maximum error for cord 1 position is 5 mm"
        "e_x": 1.6e-3,             # Fig 10e: 1.6 mm
        "e_y": 3e-3,               # Fig 10f: 3 mm
    },
    "paper-test2": {
        "figure": "Fig 12",
        "x": (0.10, 0.50),
        "y": (0.30, 0.30),
        "e_l1": 2.8e-3,            # Fig 12d: 2.8 mm
        "e_x": 20.2e-3,            # Fig 12e: 20.2 mm
        "e_y": 2e-3,               # Fig 12f: 2 mm
    },
}

# kind -> (function name, file name); write_figures writes them in this order.
FIGURES = {
    "reference": ("figure_reference", "fig6_reference.png"),
    "tracking": ("figure_tracking", "fig7_tracking.png"),
    "errors": ("figure_errors", "fig8_errors.png"),
    "hardware": ("figure_hardware", "fig10_hardware.png"),
    "tensions": ("figure_tensions", "tensions.png"),
    "workspace": ("figure_workspace_path", "workspace_path.png"),
}
_ALIASES = {"fig6": "reference", "fig7": "tracking", "fig8": "errors", "fig10": "hardware",
            "fig12": "hardware", "workspace_path": "workspace", "path": "workspace"}

_MM = 1e3  # m -> mm on error axes


def _paper(result) -> dict:
    return PAPER_FIGURES.get(result.scenario.name, {})


def _label(result) -> str:
    sc = result.scenario
    forced = " (forced past the workspace check)" if result.status == "forced" else ""
    return f"scenario '{sc.name}', rig '{sc.rig.name}', controller {sc.controller}{forced}"


def _time_axis(ax, result, xlabel: bool = True) -> None:
    ax.set_xlim(float(result.t[0]), float(result.t[-1]))
    if xlabel:
        ax.set_xlabel("time t (s)")


def _motion_end(ax, result) -> None:
    """Thin vertical line where the planned motion ends (the rest is the settle time)."""
    te = float(result.scenario.trajectory.duration)
    if te < float(result.t[-1]):
        ax.axvline(te, color="0.6", lw=0.8, ls="-.", zorder=0)


def _cover(ax, lo: float, hi: float, data, pad: float = 0.06) -> None:
    """Set the y range to cover both [lo, hi] (the paper's) and the data, with a margin."""
    d = np.asarray(data, float)
    lo, hi = min(lo, float(np.nanmin(d))), max(hi, float(np.nanmax(d)))
    span = hi - lo if hi > lo else max(abs(hi), 1e-9)
    ax.set_ylim(lo - pad * span, hi + pad * span)


def _error_panel(ax, result, err, unit_factor: float, ylabel: str, title: str,
                 paper_max: float | None, paper_fig: str = "") -> None:
    """Error series with its RMS and max in the legend and the paper's +- max dotted."""
    e = np.asarray(err, float)
    rms = float(np.sqrt(np.mean(e**2)))
    mx = float(np.max(np.abs(e)))
    unit = ylabel[ylabel.rfind("(") + 1:-1] if "(" in ylabel else ""
    ax.plot(result.t, e * unit_factor, color=COLORS["error"], lw=1.0,
            label=f"ours: RMS {rms * unit_factor:.3g}, max {mx * unit_factor:.3g} {unit}")
    ax.axhline(0.0, color="0.5", lw=0.6)
    lim = mx
    if paper_max is not None:
        pm = paper_max * unit_factor
        ax.axhline(pm, **_PAPER_LINE, label=f"paper{' ' + paper_fig if paper_fig else ''}: "
                   f"max |error| {pm:.3g} {unit}")
        ax.axhline(-pm, **_PAPER_LINE)
        lim = max(lim, paper_max)
    lim = lim * unit_factor if lim > 0 else 1.0
    ax.set_ylim(-1.2 * lim, 1.75 * lim)  # headroom for the legend above the curves
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="upper left")
    _time_axis(ax, result)


def figure_reference(result):
    """The reference motion (paper Fig 6): |v_ref|, omega_ref, l1_ref and dl1_ref/dt.

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..model.kinematics import length_rates

    rig = result.rig
    t = result.t
    v = result.velocity_ref
    speed = np.hypot(v[:, 0], v[:, 1])
    l1 = result.lengths_ref[:, 0]
    l1_rate = length_rates(rig, result.pose_ref, v)[:, 0]
    pf = _paper(result)
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(2, 2, figsize=(9.0, 6.0), constrained_layout=True)
        ax = axs[0, 0]
        ax.plot(t, speed, **_ACT, label="|v_ref|")
        ax.set_ylabel("|v_ref| (m/s)")
        ax.set_title("(a) platform translational speed reference")
        ax.set_ylim(0.0, max(float(np.max(speed)), 1e-6) * 1.15)
        ax = axs[0, 1]
        ax.plot(t, v[:, 2], **_ACT, label="omega_ref")
        ax.set_ylabel("omega_ref (rad/s)")
        ax.set_title("(b) platform angular velocity reference")
        om = float(np.max(np.abs(v[:, 2])))
        if om < 1e-9:
            ax.set_ylim(-0.01, 0.01)
            ax.text(0.5, 0.6, "no rotation commanded: omega_ref = 0", transform=ax.transAxes,
                    ha="center", fontsize=8, color="0.3")
        ax = axs[1, 0]
        ax.plot(t, l1, **_ACT, label="l1_ref")
        if "l1_ref" in pf:
            lo, hi = pf["l1_ref"]
            ax.axhline(hi, **_PAPER_LINE, label=f"paper Fig 6c: from about {hi:g} m")
            ax.axhline(lo, **{**_PAPER_LINE, "color": "C5"},
                       label=f"paper Fig 6c: to about {lo:g} m")
            _cover(ax, lo, hi, l1)
        ax.set_ylabel("l1_ref (m)")
        ax.set_title("(c) reference length of cord 1")
        ax = axs[1, 1]
        ax.plot(t, l1_rate, **_ACT, label="dl1_ref/dt")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel("dl1_ref/dt (m/s)")
        ax.set_title("(d) reference rate of cord 1 (negative: winding in)")
        for ax in axs.flat:
            _time_axis(ax, result)
            _motion_end(ax, result)
            ax.legend(loc="best")
        fig.suptitle(f"Reference trajectory (paper Fig 6 layout): {_label(result)}\n"
                     "dash-dot line: end of the planned motion", fontsize=10)
        return fig


def _path_panel(ax, result) -> None:
    """Reference and actual path of the platform centre in the frame (start/goal marked)."""
    rig = result.rig
    draw_frame(ax, rig)
    pr, pa = result.pose_ref, result.pose
    ax.plot(pr[:, 0], pr[:, 1], **_REF, label="reference", zorder=3)
    ax.plot(pa[:, 0], pa[:, 1], **_ACT, label="actual", zorder=2)
    ax.plot(*pr[0, :2], "o", color="0.15", ms=5, label="start")
    ax.plot(*pr[-1, :2], "*", color="0.15", ms=9, label="goal")
    from ..model.kinematics import platform_corners

    for k in (0, len(result.t) - 1):
        c = platform_corners(rig, pa[k])
        ax.fill(c[:, 0], c[:, 1], facecolor="none", edgecolor=COLORS["actual"], lw=1.0)


def figure_tracking(result):
    """Actual vs reference x, y, theta over time, and the path in the frame (paper Fig 7).

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = result.t
    pf = _paper(result)
    names = (("x", "x (m)"), ("y", "y (m)"), ("theta", "theta (rad)"))
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(11.0, 6.4), constrained_layout=True)
        gs = fig.add_gridspec(3, 2, width_ratios=[1.35, 1.0])
        for j, (key, lab) in enumerate(names):
            ax = fig.add_subplot(gs[j, 0])
            ax.plot(t, result.pose_ref[:, j], **_REF, label=f"{key}_ref")
            ax.plot(t, result.pose[:, j], **_ACT, label=key)
            if key in pf:
                lo, hi = pf[key]
                _cover(ax, lo, hi, np.concatenate([result.pose[:, j], result.pose_ref[:, j]]))
            elif key == "theta":
                th = np.concatenate([result.pose[:, j], result.pose_ref[:, j]])
                _cover(ax, -0.01, 0.01, th)
            ax.set_ylabel(lab)
            _time_axis(ax, result, xlabel=(j == 2))
            _motion_end(ax, result)
            ax.legend(loc="best")
            if j == 0:
                ax.set_title("(a) platform pose: actual (solid) and reference (dashed)")
        ax = fig.add_subplot(gs[:, 1])
        _path_panel(ax, result)
        e = np.hypot(*(result.pose[:, :2] - result.pose_ref[:, :2]).T)
        ax.set_title(f"(b) path of the platform centre in the frame\n"
                     f"largest distance actual-reference {e.max() * _MM:.2f} mm "
                     "(see the errors figure)")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncols=4)
        fig.suptitle(f"Tracking (paper Fig 7 layout): {_label(result)}; "
                     "dash-dot: end of the planned motion", fontsize=10)
        return fig


def figure_errors(result):
    """Errors of cord 1, x, y and theta, and the total mechanical power (paper Fig 8).

    Errors are actual minus reference. The power is the sum over the motors of the shaft
    power at the pulley, ``N Kt i dq/dt`` (positive: the motors do work).

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = result.t
    pf = _paper(result)
    fig_name = pf.get("figure", "").replace("Figs 6-8", "Fig 8")
    e_l = result.lengths[:, 0] - result.lengths_ref[:, 0]
    e_p = result.pose - result.pose_ref
    ptot = np.sum(result.power_mech, -1)
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(12.0, 6.8), constrained_layout=True)
        gs = fig.add_gridspec(2, 6)
        axs = [fig.add_subplot(gs[0, 0:2]), fig.add_subplot(gs[0, 2:4]),
               fig.add_subplot(gs[0, 4:6]), fig.add_subplot(gs[1, 1:3]),
               fig.add_subplot(gs[1, 3:5])]
        _error_panel(axs[0], result, e_l, _MM, "l1 - l1_ref (mm)", "(a) error of cord 1 length",
                     pf.get("e_l1"), fig_name)
        _error_panel(axs[1], result, e_p[:, 0], _MM, "x - x_ref (mm)", "(b) error in x",
                     pf.get("e_x"), fig_name)
        _error_panel(axs[2], result, e_p[:, 1], _MM, "y - y_ref (mm)", "(c) error in y",
                     pf.get("e_y"), fig_name)
        _error_panel(axs[3], result, e_p[:, 2], 1.0, "theta - theta_ref (rad)",
                     "(d) error in the platform angle", pf.get("e_theta"), fig_name)
        ax = axs[4]
        ax.plot(t, ptot, color=COLORS["power"], lw=1.0,
                label=f"ours: peak {np.max(np.abs(ptot)):.3g} W")
        ax.axhline(0.0, color="0.5", lw=0.6)
        peak = max(float(np.max(np.abs(ptot))), 1e-12)
        if "power" in pf:
            # The paper's peak goes in the legend, not as a line: at 35 W against our ~1 W a
            # line would flatten our curve to nothing.
            ax.plot([], [], ls="none", label=f"paper {fig_name}e: peak about {pf['power']:g} W "
                    f"({pf['power'] / peak:.0f} x ours, off this scale)")
        ax.set_ylim(min(0.0, float(np.min(ptot)) * 1.2), 1.45 * peak)
        ax.set_ylabel("total mechanical power P (W)")
        ax.set_title("(e) total mechanical power, sum over the motors of N Kt i dq/dt")
        ax.legend(loc="upper left")
        _time_axis(ax, result)
        for ax in axs:
            _motion_end(ax, result)
        fig.suptitle(f"Errors, actual minus reference (paper Fig 8 layout): {_label(result)}\n"
                     "dotted: the largest error the paper reports for this run; "
                     "dash-dot: end of the planned motion", fontsize=10)
        return fig


def figure_hardware(result):
    """The paper's Fig 10 / Fig 12 layout for a run with the hardware in the loop.

    (a) cord 1 actual and reference, (b) x, (c) y, (d)-(f) their errors, (g) motor 1 current.

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = result.t
    pf = _paper(result)
    fig_name = pf.get("figure", "Fig 10/12")
    e_l = result.lengths[:, 0] - result.lengths_ref[:, 0]
    e_p = result.pose - result.pose_ref
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(15.0, 7.2), constrained_layout=True)
        gs = fig.add_gridspec(2, 12)
        top = [fig.add_subplot(gs[0, 3 * i:3 * i + 3]) for i in range(4)]
        bot = [fig.add_subplot(gs[1, 4 * i:4 * i + 4]) for i in range(3)]
        series = [("(a) cord 1 length", "l1 (m)", result.lengths[:, 0],
                   result.lengths_ref[:, 0], None),
                  ("(b) platform x", "x (m)", result.pose[:, 0], result.pose_ref[:, 0],
                   pf.get("x")),
                  ("(c) platform y", "y (m)", result.pose[:, 1], result.pose_ref[:, 1],
                   pf.get("y"))]
        for ax, (title, lab, act, ref, rng) in zip(top[:3], series, strict=True):
            ax.plot(t, ref, **_REF, label="reference")
            ax.plot(t, act, **_ACT, label="actual")
            if rng is not None:
                _cover(ax, rng[0], rng[1], np.concatenate([act, ref]))
            ax.set_ylabel(lab)
            ax.set_title(title + ": actual and reference")
            ax.legend(loc="best")
            _time_axis(ax, result)
        _error_panel(top[3], result, e_l, _MM, "l1 - l1_ref (mm)", "(d) error of cord 1",
                     pf.get("e_l1"), fig_name)
        _error_panel(bot[0], result, e_p[:, 0], _MM, "x - x_ref (mm)", "(e) error in x",
                     pf.get("e_x"), fig_name)
        _error_panel(bot[1], result, e_p[:, 1], _MM, "y - y_ref (mm)", "(f) error in y",
                     pf.get("e_y"), fig_name)
        ax = bot[2]
        i1 = result.current[:, 0]
        ax.plot(t, i1, color=COLORS["current"], lw=0.8,
                label=f"ours: RMS {np.sqrt(np.mean(i1**2)):.3f} A")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel("motor 1 current i1 (A)")
        ax.set_title("(g) current of motor 1 (positive: winding in)")
        ax.legend(loc="best")
        _time_axis(ax, result)
        for ax in top + bot:
            _motion_end(ax, result)
        sc = result.scenario
        fig.suptitle(f"Hardware-in-the-loop run (paper {fig_name} layout): {_label(result)}\n"
                     f"encoders {sc.encoder}, PWM {'on' if sc.pwm else 'off'}, "
                     f"control at {sc.rate:g} Hz; dotted: the largest error the paper reports; "
                     "dash-dot: end of the planned motion",
                     fontsize=10)
        return fig


def figure_tensions(result):
    """Tension of every cord over time, slack intervals shaded
    (:func:`cablescaffold.model.statics.slack`).

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..model.statics import SLACK_RTOL, slack

    t = result.t
    n = result.n
    T = result.tensions
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(n, 1, figsize=(9.0, 1.55 * n + 1.2), sharex=True,
                                constrained_layout=True, squeeze=False)
        axs = axs[:, 0]
        top = float(np.max(T)) * 1.1 if np.max(T) > 0 else 1.0
        for i, ax in enumerate(axs):
            slack_i = slack(result.rig, T)[:, i]
            col = COLORS["cables"][i % len(COLORS["cables"])]
            ax.plot(t, T[:, i], color=col, lw=1.0, label=f"cord {i + 1}")
            if np.any(slack_i):
                ax.fill_between(t, 0, 1, where=slack_i, transform=ax.get_xaxis_transform(),
                                color=COLORS["slack"], alpha=0.18, lw=0,
                                label=f"slack ({_slack_text(result, i)})")
            ax.set_ylim(-0.03 * top, top)
            ax.set_ylabel(f"T{i + 1} (N)")
            ax.legend(loc="upper right")
            _time_axis(ax, result, xlabel=(i == n - 1))
            _motion_end(ax, result)
        fig.suptitle(f"Cord tensions, {_label(result)}\nshaded: slack "
                     f"(tension within {SLACK_RTOL:g} of t_max of zero); dash-dot: end of the "
                     "planned motion", fontsize=10)
        return fig


def _slack_text(result, i: int) -> str:
    s = result.metrics.get("slack", {}).get(f"cable{i + 1}")
    if not s:
        from ..model.statics import SLACK_RTOL

        return f"tension within {SLACK_RTOL:g} of t_max of zero"
    return f"{s['events']} time{'s' if s['events'] != 1 else ''}, {s['time']:.2f} s in all"


def _instants(result, count: int) -> np.ndarray:
    """Sample indices of ``count`` instants spread over the planned motion."""
    te = min(float(result.scenario.trajectory.duration), float(result.t[-1]))
    times = np.linspace(0.0, te, count)
    return np.unique(np.clip(np.searchsorted(result.t, times), 0, len(result.t) - 1))


def draw_platform(ax, rig, pose, tensions=None, color="C3", label=None, cord_label=None,
                  shapes=None):
    """Draw the platform outline at ``pose`` and its cords from anchors to attachments.

    A cord whose tension is at or below the slack threshold is drawn dashed; ``shapes``
    (n, k, 2), m, draws each cord through its points (a sagging cable's catenary,
    :meth:`~cablescaffold.sim.result.SimulationResult.cable_shapes`) instead of its chord.
    """
    from ..model.kinematics import attachment_points, platform_corners
    from ..model.statics import slack as slack_mask

    c = platform_corners(rig, pose)
    ax.fill(c[:, 0], c[:, 1], facecolor="white", edgecolor=color, lw=1.2, alpha=0.9,
            zorder=5, label=label)
    att = attachment_points(rig, pose)
    loose = None if tensions is None else slack_mask(rig, tensions)
    for i, (a, p) in enumerate(zip(rig.anchors, att, strict=True)):
        slack = loose is not None and bool(loose[i])
        xs, ys = ([a[0], p[0]], [a[1], p[1]]) if shapes is None else (shapes[i][:, 0],
                                                                       shapes[i][:, 1])
        ax.plot(xs, ys, color="0.1", lw=0.7, alpha=0.7,
                ls=(0, (3, 2)) if slack else "-", zorder=4,
                label=cord_label if i == 0 else None)


def figure_workspace_path(result, instants: int = 5, resolution: int = 120):
    """The motion over the workspace map: path, platform and cords at a few instants.

    The map is evaluated at the start orientation and, when the platform turns, at the end
    orientation as well (one panel each).

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult
    instants : int
        Number of instants (evenly over the planned motion) at which the platform is drawn.
    resolution : int
        Grid points per axis of the workspace map.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..model.workspace import workspace_map

    rig = result.rig
    th0, th1 = float(result.pose_ref[0, 2]), float(result.pose_ref[-1, 2])
    thetas = [th0] if abs(th1 - th0) < 1e-9 else [th0, th1]
    idx = _instants(result, instants)
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(1, len(thetas), figsize=(6.2 * len(thetas), 7.0),
                                constrained_layout=True, squeeze=False)
        for p, (ax, th) in enumerate(zip(axs[0], thetas, strict=True)):
            wmap = workspace_map(rig, theta=th, resolution=resolution)
            plot_workspace(wmap, ax=ax)
            pr, pa = result.pose_ref, result.pose
            ax.plot(pr[:, 0], pr[:, 1], color="k", ls="--", lw=1.0, label="reference path",
                    zorder=7)
            ax.plot(pa[:, 0], pa[:, 1], color="C3", lw=1.4, label="actual path", zorder=6)
            for j, k in enumerate(idx):
                draw_platform(ax, rig, pa[k], result.tensions[k], color="C3",
                              label="platform at the times shown" if j == 0 else None,
                              cord_label="cords (dashed: slack)" if j == 0 else None,
                              shapes=None if result.cables is None
                              else result.cable_shapes(k))
                # labels alternate above and below the platform so close instants stay legible
                dy = 0.035 if j % 2 == 0 else -0.035
                ax.annotate(f"t = {result.t[k]:.1f} s", pa[k, :2], (pa[k, 0], pa[k, 1] + dy),
                            fontsize=7, color="w", ha="center", va="center", zorder=8,
                            bbox={"boxstyle": "round,pad=0.15", "fc": "0.1", "alpha": 0.6,
                                  "lw": 0})
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncols=2,
                      frameon=False)
            head = (f"Motion over the workspace map: {_label(result)}" if p == 0 else
                    "The same motion over the map at the end orientation")
            ax.set_title(head + "\n" + ax.get_title(), fontsize=9)
        return fig


def plot(result, kind: str = "tracking", **kwargs):
    """One figure of ``result`` by kind.

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult
    kind : str
        ``"reference"`` (Fig 6), ``"tracking"`` (Fig 7), ``"errors"`` (Fig 8),
        ``"hardware"`` (Fig 10/12), ``"tensions"``, ``"workspace"``; or ``"fig6"``, ``"fig7"``,
        ``"fig8"``, ``"fig10"``, ``"fig12"``.
    **kwargs
        Passed to the figure function (e.g. ``instants`` for ``"workspace"``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..errors import InputError

    k = _ALIASES.get(kind, kind)
    if k not in FIGURES:
        raise InputError(f"kind: must be one of {', '.join(FIGURES)}, got {kind!r}", "kind")
    return globals()[FIGURES[k][0]](result, **kwargs)


def figure_kinds(result) -> list[str]:
    """The kinds of figure that apply to ``result`` (hardware only with quantized encoders)."""
    return [k for k in FIGURES if k != "hardware" or result.scenario.encoder == "quantized"]


def write_figures(result, out_dir, kinds=None) -> list[Path]:
    """Write the figures of ``result`` as PNGs into ``out_dir`` (created).

    File names are stable: ``fig6_reference.png``, ``fig7_tracking.png``, ``fig8_errors.png``,
    ``fig10_hardware.png`` (only for scenarios with quantized encoders, i.e. the hardware
    tests), ``tensions.png``, ``workspace_path.png``.

    Returns
    -------
    list of Path
    """
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in kinds or figure_kinds(result):
        paths.append(save_figure(plot(result, k), d / FIGURES[k][1]))
    return paths


def figure_sag_comparison(cmp):
    """How wrong the straight cable model is on a rig with sagging cables: four maps.

    (a) the largest error of the commanded unstrained length over the cables, mm; (b) the
    largest error of the rope tension, % of the catenary's largest tension along the rope;
    (c) where the straight model holds the platform and the catenary does not (lost), or
    the other way (gained); (d) the largest ``w L0 / T`` over the cables, the ratio that
    says when sag matters.

    Parameters
    ----------
    cmp : cablescaffold.model.workspace.SagComparison

    Returns
    -------
    matplotlib.figure.Figure
    """
    import warnings

    from matplotlib.colors import ListedColormap

    rig = cmp.rig
    X, Y = np.meshgrid(cmp.x, cmp.y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN cells: outside both models
        dl = np.nanmax(np.abs(cmp.length_error), -1) * 1e3
        dt = np.nanmax(np.abs(cmp.tension_error), -1) * 100
        ratio = np.nanmax(cmp.sag_ratio, -1)
    status = np.full(X.shape, np.nan)
    status[cmp.feasible_catenary & cmp.feasible_straight] = 0
    status[cmp.feasible_straight & ~cmp.feasible_catenary] = 1
    status[cmp.feasible_catenary & ~cmp.feasible_straight] = 2
    s = cmp.summary()
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(2, 2, figsize=(10.5, 11.0), constrained_layout=True)
        panels = [
            (axs[0, 0], dl, "viridis", "largest length error, mm",
             "(a) unstrained length, straight - catenary"
             + (f" (up to {s['max_length_error'] * 1e3:.1f} mm)"
                if s["max_length_error"] is not None else "")),
            (axs[0, 1], dt, "magma", "largest tension error, %",
             "(b) rope tension, straight vs catenary"
             + (f" (up to {s['max_tension_error'] * 100:.1f} %)"
                if s["max_tension_error"] is not None else "")),
        ]
        for ax, data, cmap, label, title in panels:
            mesh = ax.pcolormesh(X, Y, data, shading="auto", cmap=cmap)
            fig.colorbar(mesh, ax=ax, shrink=0.8).set_label(label)
            ax.set_title(title, fontsize=9)
        ax = axs[1, 0]
        cm = ListedColormap(["#cfe3c5", "#d9534f", "#3a7bd5"])
        ax.pcolormesh(X, Y, status, shading="auto", cmap=cm, vmin=-0.5, vmax=2.5)
        ax.set_title(f"(c) workspace: green both models, red lost to sag "
                     f"({s['area_lost']:.2f} m^2),\nblue gained ({s['area_gained']:.2f} m^2); "
                     f"catenary {s['area_catenary']:.1f} m^2, straight "
                     f"{s['area_straight']:.1f} m^2", fontsize=9)
        ax = axs[1, 1]
        mesh = ax.pcolormesh(X, Y, ratio, shading="auto", cmap="cividis")
        fig.colorbar(mesh, ax=ax, shrink=0.8).set_label("largest w L0 / T over the cables")
        if np.any(np.isfinite(ratio)):
            cs_ = ax.contour(X, Y, ratio, levels=[0.01, 0.02, 0.05, 0.1], colors="w",
                             linewidths=0.8)
            ax.clabel(cs_, fontsize=7, fmt="%g")
        ax.set_title("(d) w L0 / T: sag / chord is about an eighth of it", fontsize=9)
        for a in axs.ravel():
            draw_frame(a, rig)
            a.set_xlabel("x (m)")
            a.set_ylabel("y (m)")
        fig.suptitle(f"Rig '{rig.name}' at theta = {np.degrees(cmp.theta):g} deg: the straight "
                     "cable model against the elastic catenary", fontsize=10)
        return fig
