"""Animation of a simulation: the frame, the platform, the cords coloured by tension, the time.

:func:`animate` writes a GIF (matplotlib's ``PillowWriter``, 25 frames per second of simulated
time) and, when the optional ``video`` extra (``imageio-ffmpeg``) is installed, an MP4 beside
it (``FFMpegWriter``). :func:`animation_of` gives the same frames as a ``FuncAnimation`` for
interactive use. The static parts (frame, reference path, colour bar) are drawn once; each
frame only moves the platform, the cords, the travelled path and the clock, and only those
artists are drawn again (blitting), so the paper-sim run (11.8 s, 296 frames) renders in a
few seconds instead of about a minute.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from ..validate import atomic_path  # noqa: E402
from .plots import COLORS, STYLE, draw_frame  # noqa: E402

__all__ = ["animate", "animation_of", "AnimationResult", "FPS", "video_available"]

FPS = 25  # frames per second of simulated time
DPI = 80  # modest: a 6 x 6.4 inch figure is 480 x 512 pixels
CMAP = "plasma"


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate` wrote.

    Attributes
    ----------
    paths : list of Path
        The GIF, then the MP4 when one was written.
    frames : int
    seconds : float
        Wall-clock time of the rendering, s.
    """

    paths: list
    frames: int
    seconds: float


def video_available() -> bool:
    """True when the optional ``video`` extra (imageio-ffmpeg) is importable."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def _canvas_frame(fig) -> tuple[tuple[int, int], bytes]:
    canvas = fig.canvas
    return canvas.get_width_height(physical=True), bytes(canvas.buffer_rgba())


class _BlitPillowWriter(animation.PillowWriter):
    """PillowWriter that grabs the canvas as drawn instead of redrawing the whole figure.

    The stock writer calls ``savefig`` per frame, a full redraw (about 0.2 s a frame here:
    58 s for the paper-sim run); with blitting the moving artists are already drawn over the
    saved background, so the canvas buffer is the frame.
    """

    def grab_frame(self, **savefig_kwargs):
        from PIL import Image

        size, data = _canvas_frame(self.fig)
        im = Image.frombuffer("RGBA", size, data, "raw", "RGBA", 0, 1).convert("RGB")
        if not self._frames:
            # One palette for every frame, from the first frame plus a strip of the tension
            # colour map: frames then differ only where something moved, and the GIF stores
            # only that (a quarter of the size of per-frame palettes).
            strip = (plt.get_cmap(CMAP)(np.linspace(0, 1, 256))[None, :, :3] * 255)
            strip = Image.fromarray(np.repeat(strip.astype(np.uint8), 8, 0))
            both = Image.new("RGB", (max(im.width, 256), im.height + 8), "white")
            both.paste(im, (0, 0))
            both.paste(strip, (0, im.height))
            self._palette = both.quantize(colors=160, method=2)
        self._frames.append(im.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def finish(self):
        self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                             duration=int(round(1000 / self.fps)), loop=0, optimize=False)


class _BlitFFMpegWriter(animation.FFMpegWriter):
    """FFMpegWriter fed the canvas buffer (RGBA) as drawn, without a redraw per frame."""

    def grab_frame(self, **savefig_kwargs):
        _, data = _canvas_frame(self.fig)
        self._proc.stdin.write(data)


def _frames(result, fps: float) -> np.ndarray:
    """Sample indices of the frames: one per 1/fps of simulated time, the last sample last."""
    t = result.t
    times = np.arange(0.0, float(t[-1]) + 1e-9, 1.0 / fps)
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    return idx


def _scene(result, fps: float, dpi: int):
    """Build the figure and its frame function.

    Returns
    -------
    fig : matplotlib.figure.Figure
    update : callable
        ``update(j)`` moves the artists to frame ``j`` and returns them.
    n : int
        Number of frames.
    """
    from ..model.kinematics import attachment_points, platform_corners
    from ..model.statics import slack

    rig = result.rig
    idx = _frames(result, fps)
    pose = result.pose[idx]
    T = result.tensions[idx]
    t = result.t[idx]
    corners = platform_corners(rig, pose)
    att = attachment_points(rig, pose)
    tmax = float(np.max(result.tensions)) if np.max(result.tensions) > 0 else 1.0
    norm = Normalize(0.0, tmax)
    with plt.rc_context({**STYLE, "figure.dpi": dpi}):
        # Fixed geometry (no automatic layout): the clock, which changes every frame, has its
        # own place above the frame and never moves the axes.
        fig = plt.figure(figsize=(6.0, 6.6))
        ax = fig.add_axes((0.10, 0.10, 0.72, 0.76))
        cax = fig.add_axes((0.86, 0.22, 0.03, 0.52))
        draw_frame(ax, rig)
        ax.plot(result.pose_ref[:, 0], result.pose_ref[:, 1], color=COLORS["reference"],
                ls="--", lw=0.8, label="reference path")
        cords = LineCollection([], cmap=CMAP, norm=norm, linewidths=2.0, zorder=4)
        ax.add_collection(cords)
        cb = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=CMAP), cax=cax)
        cb.set_label("cord tension (N); grey dashed: slack")
        slack_lines = LineCollection([], colors="0.6", linewidths=1.0, linestyles="--",
                                     zorder=4)
        ax.add_collection(slack_lines)
        trail, = ax.plot([], [], color=COLORS["actual"], lw=1.3, label="actual path",
                         zorder=3)
        plat = Polygon(corners[0], closed=True, facecolor="0.85", edgecolor="0.1", lw=1.2,
                       zorder=5)
        ax.add_patch(plat)
        clock = fig.text(0.10, 0.945, "", ha="left", va="top", fontsize=8.5,
                         family="monospace")
        fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncols=2,
                   bbox_to_anchor=(0.46, 0.0))
        sc = result.scenario
        fig.suptitle(f"scenario '{sc.name}', rig '{rig.name}', controller {sc.controller}",
                     fontsize=9, y=0.985)
    artists = (cords, slack_lines, trail, plat, clock)
    for a in artists:
        a.set_animated(True)

    def update(j):
        # the chords, or a sagging rig's catenaries through their points
        segs = (np.stack([rig.anchors, att[j]], 1) if result.cables is None
                else result.cable_shapes(idx[j], 16))
        taut = ~slack(rig, T[j])
        cords.set_segments(segs[taut])
        cords.set_array(T[j][taut])
        slack_lines.set_segments(segs[~taut])
        k = idx[j]
        trail.set_data(result.pose[:k + 1, 0], result.pose[:k + 1, 1])
        plat.set_xy(corners[j])
        x, y, th = pose[j]
        clock.set_text(f"t = {t[j]:5.2f} s  x = {x:.3f} m  y = {y:.3f} m  "
                       f"theta = {np.degrees(th):5.1f} deg\n"
                       + "  ".join(f"T{i + 1} = {v:4.1f} N" for i, v in enumerate(T[j])))
        return artists

    return fig, update, len(idx)


def animation_of(result, fps: float = FPS, dpi: int = DPI):
    """A :class:`matplotlib.animation.FuncAnimation` of ``result`` (blitting), e.g. to show
    in a notebook. :func:`animate` writes files from the same frames.
    """
    fig, update, n = _scene(result, fps, dpi)
    return animation.FuncAnimation(fig, update, frames=n, blit=True, interval=1000 / fps,
                                   repeat=False)


def animate(result, out: str | Path, fps: float = FPS, dpi: int = DPI,
            mp4: bool | None = None) -> AnimationResult:
    """Write an animation of ``result`` to ``out`` (a ``.gif`` path).

    Parameters
    ----------
    result : cablescaffold.sim.SimulationResult
    out : str or Path
        GIF file to write; an MP4 goes beside it (same stem) when written.
    fps : float
        Frames per second of simulated time (the GIF plays in real time).
    dpi : int
    mp4 : bool, optional
        Write an MP4 too (default: when the ``video`` extra is installed). ``True`` without
        it raises ``InputError``.

    Returns
    -------
    AnimationResult
    """
    from ..errors import InputError

    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise InputError(f"out: expected a .gif file name, got '{out}'", "out")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps: must be positive, got {fps}", "fps")
    if mp4 is None:
        mp4 = video_available()
    elif mp4 and not video_available():
        raise InputError("mp4: needs the optional 'video' extra: pip install -e '.[video]'",
                         "mp4")
    start = time.perf_counter()
    fig, update, n = _scene(result, fps, dpi)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        paths = [out]
        with atomic_path(out) as tmp:
            _save_blitted(fig, update, n, _BlitPillowWriter(fps=fps), tmp, dpi)
        if mp4:
            import imageio_ffmpeg

            mp4_path = out.with_suffix(".mp4")
            with plt.rc_context({"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}):
                writer = _BlitFFMpegWriter(fps=fps, codec="libx264",
                                           extra_args=["-pix_fmt", "yuv420p"])
                with atomic_path(mp4_path) as tmp:
                    _save_blitted(fig, update, n, writer, tmp, dpi)
            paths.append(mp4_path)
    finally:
        plt.close(fig)
    return AnimationResult(paths=paths, frames=n, seconds=time.perf_counter() - start)


def _save_blitted(fig, update, n: int, writer, out: Path, dpi: int) -> None:
    """Feed frames ``0 .. n-1`` into ``writer`` with blitting: the background is drawn once.

    ``FuncAnimation.save`` redraws the whole figure per frame (58 s instead of 4 s for the
    paper-sim run). Here the background (frame, reference path, colour bar, labels) is
    rendered once and restored before each frame; only the moving artists are drawn on it,
    then the writer grabs the canvas.
    """
    canvas = fig.canvas
    with writer.saving(fig, out, dpi):
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for j in range(n):
            canvas.restore_region(background)
            for a in update(j):
                fig.draw_artist(a)
            writer.grab_frame()
