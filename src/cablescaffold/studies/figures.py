"""Figures of the studies (the project's style, :data:`cablescaffold.viz.plots.STYLE`): the
design check's maps and ratios along a scenario, and a parameter study's distributions and
sensitivity ranking. Each function returns a :class:`matplotlib.figure.Figure`; write it with
:func:`cablescaffold.viz.plots.save_figure`.

Units on the axes: m for positions, kg for payloads, mm for errors, 1 for ratios.
"""

from __future__ import annotations

import numpy as np

from ..viz.plots import STYLE, draw_frame, plt

__all__ = ["figure_design_map", "figure_design_scenario", "figure_study_distributions",
           "figure_study_sensitivity"]

# One colour per limit of the design check (tab10 order), in every design figure.
_LIMIT_COLORS = ["0.45", "C0", "C1", "C2", "C3", "C4", "C5", "C6"]


def figure_design_map(check):
    """Two maps of a :class:`~cablescaffold.studies.design.DesignCheck`: the limiting factor
    per pose, and the largest payload per pose (kg), over the frame."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from .design import LIMITS

    names = list(LIMITS)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(11.5, 6.0))
        X, Y = np.meshgrid(check.x, check.y)
        cmap = ListedColormap(_LIMIT_COLORS[:len(names)])
        norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
        lim = np.where(check.workspace, check.limiting, np.nan).astype(float)
        ax = axes[0]
        ax.pcolormesh(X, Y, lim, cmap=cmap, norm=norm, shading="auto")
        over = np.where(check.workspace & ~(check.worst <= 1.0), 1.0, np.nan)
        if np.any(over == 1.0):
            ax.contourf(X, Y, over, levels=[0.5, 1.5], colors="none", hatches=["xx"])
        present = sorted(set(int(v) for v in check.limiting[check.workspace]))
        handles = [plt.Rectangle((0, 0), 1, 1, color=_LIMIT_COLORS[i]) for i in present]
        ax.legend(handles, [names[i] for i in present], loc="upper center", ncol=3,
                  bbox_to_anchor=(0.5, -0.08))
        draw_frame(ax, check.rig)
        inp = check.inputs
        ax.set_title(f"Limiting factor (hatched: over its rating)\npayload {inp['payload']:g} "
                     f"kg, {inp['speed']:g} m/s, {inp['accel']:g} m/s^2, "
                     f"safety factor {inp['safety_factor']:g}", fontsize=9)
        ax = axes[1]
        mesh = ax.pcolormesh(X, Y, check.max_payload, shading="auto", cmap="viridis")
        cb = fig.colorbar(mesh, ax=ax, shrink=0.8)
        cb.set_label("largest payload (kg)")
        draw_frame(ax, check.rig)
        ax.set_title("Largest payload within every rating (kg)", fontsize=9)
        for ax in axes:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_aspect("equal")
        fig.tight_layout()
        return fig


def figure_design_scenario(sc_check):
    """Demand / capacity of each limit over time along a scenario (1 = the rating)."""
    from .design import LIMITS

    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(8.0, 4.2))
        for i, k in enumerate(LIMITS):
            r = np.asarray(sc_check.ratios[k], float)
            if k == "statics" or not np.any(np.isfinite(r) & (r > 0)):
                continue
            ax.plot(sc_check.t, r, color=_LIMIT_COLORS[i], label=k, lw=1.2)
        ax.axhline(1.0, color="k", lw=1.0, ls="--", label="rating")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("demand / capacity (1)")
        ax.set_yscale("log")
        ax.set_title(f"Design check along '{sc_check.name}' "
                     f"(payload {sc_check.inputs['payload']:g} kg)", fontsize=9)
        ax.legend(ncol=4)
        fig.tight_layout()
        return fig


def figure_study_distributions(table, metrics: list, group: str | None = None):
    """Histograms of ``metrics`` (columns of a study's run table, dict of name -> array) over
    the finished runs, one colour per value of the ``group`` column (e.g. the controller);
    RMS errors in mm."""
    ok = np.asarray(table["status"]) == "ok"
    groups = [None] if group is None else sorted(set(np.asarray(table[group])[ok].tolist()))
    cols = min(3, max(1, len(metrics)))
    rows = int(np.ceil(len(metrics) / cols))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.0 * rows), squeeze=False)
        for ax, m in zip(axes.ravel(), metrics, strict=False):
            v = np.asarray(table[m], float)
            scale, unit = (1e3, "mm") if m.startswith(("rms_", "max_")) and "theta" not in m \
                else (1.0, "")
            for j, g in enumerate(groups):
                sel = ok & (True if g is None else np.asarray(table[group]) == g)
                x = v[sel] * scale
                x = x[np.isfinite(x)]
                if x.size:
                    ax.hist(x, bins=30, alpha=0.55, color=f"C{j}",
                            label=None if g is None else str(g))
                    ax.axvline(np.percentile(x, 95), color=f"C{j}", ls="--", lw=1)
            ax.set_xlabel(f"{m} ({unit})" if unit else m)
            ax.set_ylabel("runs")
            if group is not None:
                ax.legend()
        for ax in axes.ravel()[len(metrics):]:
            ax.set_visible(False)
        fig.suptitle("Distributions over the study (dashed: 95th percentile)", fontsize=10)
        fig.tight_layout()
        return fig


def figure_study_sensitivity(ranking: dict, metric: str):
    """Bar chart of a sensitivity ranking: |Spearman rank correlation| of each sampled
    parameter with ``metric``, largest first."""
    names = list(ranking)
    vals = [ranking[k] for k in names]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(6.5, 0.4 * max(3, len(names)) + 1.2))
        y = np.arange(len(names))[::-1]
        ax.barh(y, np.abs(vals), color=["C3" if v < 0 else "C0" for v in vals])
        ax.set_yticks(y, names)
        ax.set_xlabel(f"|Spearman rank correlation| with {metric} (1); red: negative")
        ax.set_xlim(0, 1)
        ax.set_title(f"Sensitivity ranking of {metric}", fontsize=9)
        fig.tight_layout()
        return fig
