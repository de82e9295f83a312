"""HTML report: one self-contained page comparing this project with the paper.

The page (``index.html``) holds, with every image embedded as a base64 PNG data URI, so it can
be mailed or opened anywhere without its folder:

1. the paper's Tables 2-4 beside ours (the rows of :func:`cablescaffold.paper.format_tables`:
   paper, ours, ratio ours/paper), with the facts printed under each table;
2. every figure of the three paper scenarios (:func:`cablescaffold.plots.write_figures`'s set);
3. the rig's parameters with their value, unit and source (the preset's note: ``paper, ...``,
   ``assumption: ...`` or ``derived: ...``);
4. the workspace map of the rig.

Plain HTML with inline CSS; no script.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import math
from pathlib import Path

import numpy as np

from ..model.statics import SLACK_RTOL
from ..validate import atomic_write_text

__all__ = ["build_report", "write_report", "png_data_uri", "source_kind"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto;
       max-width: 1500px; padding: 1.2em 2em 3em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 2px solid #ddd; padding-bottom: 0.2em; margin-top: 2em; }
h3 { margin-top: 1.4em; }
.sub { color: #555; margin-top: 0; }
nav a { margin-right: 1.2em; }
.tables { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: flex-start; }
.tables > div { flex: 1 1 400px; }
table { border-collapse: collapse; font-size: 0.9em; }
caption { text-align: left; font-weight: 600; padding-bottom: 0.3em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
th { background: #f3f3f3; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.ok, .tag.ok { background: #e3f4e1; }
td.warn, .tag.warn { background: #fdf1d6; }
td.bad, .tag.bad { background: #f9dcdc; }
ul.notes { font-size: 0.85em; color: #444; padding-left: 1.2em; margin-top: 0.4em; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
.tag { display: inline-block; padding: 0 0.5em; border-radius: 0.6em; font-size: 0.8em; }
.tag.paper { background: #dbe9fb; }
.tag.assumption { background: #fde2c8; }
.tag.derived { background: #e1f3df; }
.tag.other { background: #eee; }
.legend span { margin-right: 1em; }
code { background: #f5f5f5; padding: 0 0.2em; }
"""

# What each figure shows, for its caption (kind -> text).
_CAPTIONS = {
    "reference": "Reference motion (paper Fig 6): (a) translational speed, (b) angular "
                 "velocity, (c) reference length of cord 1, (d) its rate.",
    "tracking": "Tracking (paper Fig 7): (a) actual and reference x, y, theta over time; "
                "(b) the path of the platform centre in the frame.",
    "errors": "Errors, actual minus reference (paper Fig 8): cord 1, x, y, theta, and the "
              "total mechanical power of the motors; dotted lines: the largest errors the "
              "paper reports.",
    "hardware": "The hardware-test layout of the paper's Figs 10 and 12: cord 1, x and y "
                "actual and reference, their errors, and the current of motor 1.",
    "tensions": "Tension of every cord; shaded intervals: the cord is slack "
                f"(tension at zero, within {SLACK_RTOL:g} of its rating).",
    "workspace": "The motion over the workspace map (tension margin where the platform can be "
                 "held statically; hatched where it cannot); the platform and its cords drawn "
                 "at a few instants (dashed cords: slack).",
}


def png_data_uri(fig, dpi: int | None = None) -> str:
    """Render ``fig`` as PNG into a ``data:image/png;base64,...`` URI and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight", dpi=dpi)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def source_kind(note: str) -> str:
    """``"paper"``, ``"assumption"``, ``"derived"`` or ``"other"`` from a rig note's start."""
    head = note.strip().lower()
    for kind in ("paper", "assumption", "derived"):
        if head.startswith(kind):
            return kind
    return "other"


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _num(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    return f"{v:.4g}"


def _ratio_class(r: float) -> str:
    """Colour of a ratio ours/paper: within 2x ok, within 10x warn, else bad."""
    if not (math.isfinite(r) and r > 0):
        return "bad"
    d = abs(math.log10(r))
    return "ok" if d <= math.log10(2) else ("warn" if d <= 1 else "bad")


def _table_html(name: str, tab: dict) -> str:
    from .paper import table_notes

    rows = []
    for r in tab["rows"]:
        rows.append(
            f"<tr><td>{_e(r.label)}</td><td>{_e(r.unit)}</td>"
            f'<td class="num">{_num(r.paper)}</td><td class="num">{_num(r.ours)}</td>'
            f'<td class="num {_ratio_class(r.ratio)}">{r.ratio:.2f}</td></tr>'
        )
    notes = "".join(f"<li>{_e(n)}</li>" for n in table_notes(name, tab))
    return (
        f'<div><table id="table-{_e(name)}">'
        f"<caption>{_e(tab['title'])}<br><small>scenario <code>{_e(name)}</code>, status "
        f"{_e(tab['status'])}</small></caption>"
        "<tr><th>parameter</th><th>unit</th><th>paper</th><th>ours</th>"
        "<th>ours / paper</th></tr>" + "".join(rows) + "</table>"
        f'<ul class="notes">{notes}</ul></div>'
    )


def _fmt_value(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, tuple | list) and v and all(isinstance(x, str) for x in v):
        return v[0] + (" (each cable)" if len(v) > 1 else "") if len(set(v)) == 1 \
            else ", ".join(v)
    a = np.asarray(v)
    if a.ndim == 0:
        return f"{float(a):g}" if a.dtype.kind == "f" else str(a)
    if a.ndim == 1:
        if np.all(a == a[0]):
            return _fmt_value(a[0]) + (" (each cable)" if a.size > 1 else "")
        return ", ".join(_fmt_value(x) for x in a)
    return ", ".join("(" + ", ".join(f"{float(x):g}" for x in row) + ")" for row in a)


def _rig_html(rig) -> str:
    from ..model.rig import SCHEMA

    rows = []
    counts = {"paper": 0, "assumption": 0, "derived": 0, "other": 0}
    for sec, fields in SCHEMA.items():
        for key, f in fields.items():
            note = rig.notes.get(f"{sec}.{key}", "")
            if not note and key == "t_max" and not rig.t_max_given:
                note = "derived: motor torque limit * gear ratio / pulley radius (not in the file)"
            kind = source_kind(note) if note else "other"
            counts[kind] += 1
            unit = "" if f.unit in ("", "1") else f.unit
            rows.append(
                f"<tr><td><code>{_e(sec)}.{_e(key)}</code></td><td>{_e(f.doc)}</td>"
                f'<td class="num">{_e(_fmt_value(rig.value(sec, key)))}</td><td>{_e(unit)}</td>'
                f'<td><span class="tag {kind}">{kind}</span></td><td>{_e(note)}</td></tr>'
            )
    summary = ", ".join(f"{n} {k}" for k, n in counts.items() if n)
    return (
        f"<p>Rig <code>{_e(rig.name)}</code> from <code>{_e(rig.source)}</code>: "
        f"{_e(rig.description)}. Sources: {summary}. The source of each value is the note "
        "beside it in the rig file.</p>"
        f"<p><small>{_e(rig.notes.get('name', ''))}</small></p>"
        '<table id="rig-parameters"><tr><th>parameter</th><th>what</th><th>value</th>'
        "<th>unit</th><th>source</th><th>note</th></tr>" + "".join(rows) + "</table>"
        "<p>Derived: winch inertia (pulley + rotor N<sup>2</sup>) "
        f"{_num(float(rig.winch_inertia[0]))} kg*m^2, t_max {_num(float(rig.t_max[0]))} N, "
        f"encoder {rig.counts_per_meter[0]:.1f} counts per m of cord.</p>"
    )


def _figure_html(uri: str, caption: str, ident: str) -> str:
    return (f'<figure id="{_e(ident)}"><img src="{uri}" alt="{_e(caption)}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def build_report(tables: dict | None = None, progress=None) -> str:
    """The report page as one HTML string.

    Parameters
    ----------
    tables : dict, optional
        :func:`cablescaffold.paper.paper_tables` output (run here when not given).
    progress : callable, optional
        Called with a short text as each part is done.

    Returns
    -------
    str
    """
    from ..model.workspace import workspace_map
    from ..version import __version__
    from .paper import paper_tables
    from .plots import FIGURES, figure_kinds, plot, plot_workspace

    say = progress or (lambda text: None)
    if tables is None:
        tables = paper_tables()
        say("simulated the paper's three scenarios")
    rig = next(iter(tables.values()))["result"].rig
    parts = []
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    parts.append(
        "<h1>cablescaffold: the movable scaffold, paper vs simulation</h1>"
        f'<p class="sub">Guleç &amp; Şafak, <i>Mechatronic Design, Dynamic Modeling, and '
        f"Real-Time Control of a Movable Scaffold</i>, reproduced by cablescaffold "
        f"{_e(__version__)} on {stamp}. Regenerate with "
        "<code>cablescaffold report --out DIR</code>.</p>"
        '<nav><a href="#tables">Tables 2-4</a><a href="#figures">Figures</a>'
        '<a href="#rig">Rig parameters</a><a href="#workspace">Workspace</a>'
        '<a href="#sag">Real size: sag</a></nav>'
    )
    parts.append(
        '<h2 id="tables">The paper\'s Tables 2-4 beside ours</h2>'
        "<p>Each row: the paper's value, ours in the paper's unit, and ours / paper. "
        '<span class="legend"><span class="tag ok">within 2x</span>'
        '<span class="tag warn">within 10x</span>'
        '<span class="tag bad">beyond 10x</span></span> '
        "The paper's currents are its \"average fluctuations in currents\", which its text "
        "calls the RMS current consumption; they are compared with our RMS motor currents "
        "(our fluctuation about a 0.2 s mean is listed under each table).</p>"
        '<div class="tables">'
        + "".join(_table_html(name, tab) for name, tab in tables.items()) + "</div>"
    )
    parts.append('<h2 id="figures">Figures of the three scenarios</h2>')
    for name, tab in tables.items():
        res = tab["result"]
        sc = res.scenario
        parts.append(f'<h3 id="scenario-{_e(name)}">{_e(tab["title"])}</h3>'
                     f"<p>Scenario <code>{_e(name)}</code>: {_e(sc.description)}.</p>")
        for kind in figure_kinds(res):
            uri = png_data_uri(plot(res, kind))
            parts.append(_figure_html(uri, f"{name}: {_CAPTIONS[kind]}",
                                      f"fig-{name}-{FIGURES[kind][1][:-4]}"))
        say(f"figures of {name}")
    parts.append('<h2 id="rig">Rig parameters and their sources</h2>' + _rig_html(rig))
    wmap = workspace_map(rig, theta=0.0)
    parts.append(
        '<h2 id="workspace">Workspace</h2>'
        + _figure_html(png_data_uri(plot_workspace(wmap)),
                       f"Workspace of rig '{rig.name}' at theta = 0: where tensions within "
                       "the bounds hold the platform under gravity, the tension margin there, "
                       "and the wrench-closure boundary.", "fig-workspace")
    )
    say("rig and workspace")
    parts.append(_sag_html())
    say("sag on the facade rig")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            "<title>cablescaffold report</title>"
            f"<style>{_CSS}</style></head><body>\n" + "\n".join(parts) + "\n</body></html>\n")


def _sag_html() -> str:
    """The section on the real-size rig: how wrong the straight cable model is there."""
    from ..model.rig import load_rig
    from ..model.workspace import sag_comparison
    from .plots import figure_sag_comparison

    rig = load_rig("facade")
    cmp = sag_comparison(rig)
    s = cmp.summary()
    wall = rig.frame_width * rig.frame_height
    mu, d = float(rig.mass_per_length[0]), float(rig.diameter[0])
    text = (
        '<h2 id="sag">Real size: the straight cable model against the catenary</h2>'
        f"<p>The paper's next step is a real-size system. The built-in rig <code>facade</code> "
        f"is its layout on a {rig.frame_width:g} x {rig.frame_height:g} m wall, with a "
        f"{rig.mass:g} kg loaded platform on four {d * 1e3:g} mm steel wire ropes of "
        f"{mu:g} kg/m. A rope of weight w per length, tension T and span L hangs below its "
        "chord by a sag d of about w L^2 / (8 T), so d / L is about an eighth of "
        "<b>w L / T</b>, the ratio that says when sag matters. On the paper's prototype it is "
        "zero: its cords' weight is not even known. Here it reaches "
        f"{s['max_sag_ratio']:.3f}, and the largest sag is {s['max_sag'] * 100:.1f} cm, on a "
        "lower rope held at its tension floor.</p>"
        "<p>Where both models hold the platform, the straight model (massless ropes along "
        "their chords) commands unstrained lengths off by up to "
        f"<b>{s['max_length_error'] * 1e3:.1f} mm</b>, mainly the sag's extra arc length "
        "(8/3) d^2 / L with the stretch of a different tension. That is thousands of encoder "
        "counts and more than a tool's tolerance on a wall. Its rope tensions are off by up "
        f"to <b>{s['max_tension_error'] * 100:.1f} %</b>: it leaves out the rope's own weight, "
        "which the upper ropes carry at the drum. It also promises "
        f"<b>{s['area_lost']:.2f} m^2</b> of the {s['area_straight']:.1f} m^2 it calls "
        "feasible that the sagging ropes cannot hold with their factor of 10, and "
        f"gains {s['area_gained']:.2f} m^2. The sag-aware feasible region covers "
        f"{s['area_catenary']:.1f} m^2 of the {wall:g} m^2 wall "
        f"({100 * s['area_catenary'] / wall:.0f} %; platform centres at theta = 0). Sag "
        "grows with w L / T, so it matters most for long, slack ropes. That means the lower "
        "ropes at their floor and any rope on a taller wall; the errors scale as (w L / T)^2 "
        "for lengths and as w L / T for tensions and directions.</p>")
    return text + _figure_html(
        png_data_uri(figure_sag_comparison(cmp)),
        "The straight model against the catenary on rig 'facade' (theta = 0): (a) the "
        "largest error of the commanded unstrained length, (b) of the rope tension, (c) the "
        "workspace lost or gained, (d) the sag ratio w L0 / T.", "fig-sag")


def write_report(out: str | Path, tables: dict | None = None, progress=None) -> Path:
    """Write the report page to ``out/index.html`` (folder created).

    Returns
    -------
    Path
        The page.
    """
    d = Path(out)
    if d.exists() and not d.is_dir():
        from ..errors import InputError

        raise InputError(f"out: '{d}' exists and is not a folder", "out")
    d.mkdir(parents=True, exist_ok=True)
    page = d / "index.html"
    atomic_write_text(page, build_report(tables, progress), encoding="utf-8")
    return page
