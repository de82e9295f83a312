"""Figures and animation of a simulation result: every kind renders, files have stable names.

Short runs (1-2 s of the paper scenarios) keep these quick; the figures' content is checked by
looking at them (see the report), here only that each is built with labelled axes and written.
"""

from __future__ import annotations

import re
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from cablescaffold.errors import InputError
from cablescaffold.sim import simulate
from cablescaffold.sim.scenario import load_scenario
from cablescaffold.viz.plots import FIGURES, figure_kinds, plot, write_figures


@pytest.fixture(scope="module")
def short_sim():
    return simulate(load_scenario("paper-sim").with_(duration=1.5))


@pytest.fixture(scope="module")
def short_test2():
    return simulate(load_scenario("paper-test2").with_(duration=2.0), force=True)


# the units the figures may label an axis with (SI, or mm/mrad/cm on error axes)
UNITS = {"m", "mm", "cm", "rad", "mrad", "deg", "m/s", "rad/s", "N", "A", "V", "W", "s",
         "1", "N*m", "m/s^2", "%"}


@pytest.mark.parametrize("kind", list(FIGURES))
def test_every_kind_has_titles_and_labelled_axes(short_test2, kind):
    fig = plot(short_test2, kind)
    try:
        axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        assert axes
        titled = fig._suptitle is not None or any(ax.get_title() for ax in axes)
        assert titled
        for ax in axes:
            if ax.get_ylabel() == "" and ax.get_xlabel() == "":
                continue  # colour bars
            unit = re.search(r"\(([^()]+)\)\s*$", ax.get_ylabel())
            assert unit, f"no unit on {ax.get_ylabel()!r}"
            assert unit.group(1) in UNITS, f"unit {unit.group(1)!r} of {ax.get_ylabel()!r}"
    finally:
        plt.close(fig)


def test_tension_figure_draws_the_logged_tensions(short_test2):
    fig = plot(short_test2, "tensions")
    try:
        axes = [ax for ax in fig.axes if ax.lines]
        assert len(axes) == short_test2.n
        for i, ax in enumerate(axes):
            np.testing.assert_array_equal(ax.lines[0].get_xdata(), short_test2.t)
            np.testing.assert_array_equal(ax.lines[0].get_ydata(), short_test2.tensions[:, i])
    finally:
        plt.close(fig)


def test_aliases_and_bad_kind(short_sim):
    plt.close(plot(short_sim, "fig7"))
    with pytest.raises(InputError, match="kind"):
        plot(short_sim, "nonsense")


def test_write_figures_names(short_sim, short_test2, tmp_path):
    sim_paths = write_figures(short_sim, tmp_path / "sim")
    assert [p.name for p in sim_paths] == ["fig6_reference.png", "fig7_tracking.png",
                                           "fig8_errors.png", "tensions.png",
                                           "workspace_path.png"]
    hw_paths = write_figures(short_test2, tmp_path / "hw")
    assert "fig10_hardware.png" in [p.name for p in hw_paths]
    assert figure_kinds(short_test2) == list(FIGURES)
    for p in sim_paths + hw_paths:
        with Image.open(p) as im:
            assert im.format == "PNG" and im.width > 400


def test_slack_shading_matches_the_metrics(short_test2):
    """Shaded spans in the tension figure exist exactly for cords that go slack."""
    fig = plot(short_test2, "tensions")
    try:
        slack = short_test2.tensions <= 1e-6
        for i, ax in enumerate(fig.axes):
            shaded = any(c.get_label().startswith("slack") for c in ax.collections)
            assert shaded == bool(np.any(slack[:, i]))
    finally:
        plt.close(fig)


def test_animation_gif(short_sim, tmp_path):
    from cablescaffold.viz.animate import FPS, animate

    res = animate(short_sim, tmp_path / "a.gif", mp4=False)
    assert res.paths == [tmp_path / "a.gif"]
    with Image.open(res.paths[0]) as im:
        assert im.n_frames == res.frames
        assert im.info["duration"] == 1000 // FPS
    # one frame per 1/25 s of the run (t = 0, 0.04, ... 1.48 s), then the last sample (1.5 s)
    t_end = float(short_sim.t[-1])
    assert res.frames == int(np.floor(t_end * FPS + 1e-9)) + 1 + 1


def test_animation_refuses_other_suffix(short_sim, tmp_path):
    from cablescaffold.viz.animate import animate

    with pytest.raises(InputError, match=r"\.gif"):
        animate(short_sim, tmp_path / "a.png")


def test_animation_mp4_with_the_video_extra(short_sim, tmp_path):
    from cablescaffold.viz.animate import animate, video_available

    if not video_available():
        with pytest.raises(InputError, match="video"):
            animate(short_sim, tmp_path / "a.gif", mp4=True)
        pytest.fail("imageio-ffmpeg not installed: pip install -e '.[test]' installs it")
    res = animate(short_sim, tmp_path / "a.gif", mp4=True)
    mp4 = tmp_path / "a.mp4"
    assert res.paths == [tmp_path / "a.gif", mp4]
    assert mp4.stat().st_size > 1000 and mp4.read_bytes()[4:8] == b"ftyp"


def test_simulate_animate_option(tmp_path):
    sc = tmp_path / "short.toml"
    sc.write_text('name = "short"\nrig = "paper"\nduration = 1.0\n'
                  '[trajectory]\ntype = "trapezoid"\nstart = [0.1, 0.1, 0.0]\n'
                  'goal = [0.15, 0.2, 0.0]\nv_max = 0.05\na_max = 0.1\n'
                  '[controller]\npwm = false\n[sensors]\nencoder = "ideal"\n'
                  '[plant]\nstep = 1e-3\n')
    run = subprocess.run([sys.executable, "-m", "cablescaffold.cli", "simulate", str(sc),
                          "--out", str(tmp_path / "o"), "--animate"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "o" / "animation.gif").is_file()
    assert "frames rendered in" in run.stdout
