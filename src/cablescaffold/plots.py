"""Figures (matplotlib, file output): one consistent style for every plot of the project."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_workspace", "save_figure", "draw_frame", "STYLE"]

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
    fig.savefig(p, bbox_inches="tight")
    plt.close(fig)
    return p


def draw_frame(ax, rig) -> None:
    """Draw the frame outline and the anchors (numbered) on ``ax`` (metres)."""
    B, A = rig.frame_width, rig.frame_height
    ax.plot([0, B, B, 0, 0], [0, 0, A, A, 0], color="0.2", lw=1.5)
    ax.plot(rig.anchors[:, 0], rig.anchors[:, 1], "s", color="0.2", ms=6)
    for i, (x, y) in enumerate(rig.anchors, start=1):
        dx = 0.012 if x < B / 2 else -0.012
        dy = 0.012 if y < A / 2 else -0.012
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
