"""The HTML report: one self-contained page with the paper's tables beside ours and every figure.

Checked on the generated file (parsed with the standard library's HTML parser), in a real
browser when Debian's chromium is installed (headless, the page's images must decode there),
and through the command line in a subprocess.
"""

from __future__ import annotations

import base64
import io
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
from PIL import Image

from cablescaffold.model.rig import SCHEMA
from cablescaffold.viz.paper import PAPER_TABLES

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Figures per scenario: paper-sim has ideal encoders (no hardware figure), the tests have 6.
EXPECTED_IMAGES = 5 + 6 + 6 + 1 + 1  # + the workspace map and the sag comparison of rig facade


class _Page(HTMLParser):
    """Collects tables (by id: rows of cell texts), image sources and tags seen."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.images: list[str] = []
        self.tags: set[str] = set()
        self._table = None
        self._row = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "table":
            self._table = a.get("id", f"table{len(self.tables)}")
            self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(a.get("src", ""))

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tables[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from cablescaffold.viz.report import write_report

    out = tmp_path_factory.mktemp("report")
    page = write_report(out)
    parser = _Page()
    parser.feed(page.read_text(encoding="utf-8"))
    return page, parser


def _decode(uri: str) -> bytes:
    head, _, data = uri.partition(",")
    assert head == "data:image/png;base64", head[:40]
    return base64.b64decode(data, validate=True)


def test_page_is_written_as_index_html(report):
    page, _ = report
    assert page.name == "index.html"
    assert page.stat().st_size > 100_000


def test_three_tables_with_paper_ours_and_ratio(report):
    _, p = report
    for name, spec in PAPER_TABLES.items():
        rows = p.tables[f"table-{name}"]
        header, body = rows[0], rows[1:]
        assert header == ["parameter", "unit", "paper", "ours", "ours / paper"]
        assert len(body) == len(spec["rows"])
        for cells, (label, _path, unit, _f, paper) in zip(body, spec["rows"], strict=True):
            assert cells[0] == label and cells[1] == unit
            assert float(cells[2]) == pytest.approx(paper, rel=1e-3)
            ours, ratio = float(cells[3]), float(cells[4])
            assert ours > 0
            assert ratio == pytest.approx(ours / paper, rel=1e-2, abs=6e-3)


def test_every_image_is_an_embedded_png(report):
    _, p = report
    assert len(p.images) == EXPECTED_IMAGES
    for uri in p.images:
        data = _decode(uri)
        assert data.startswith(PNG_SIGNATURE)
        with Image.open(io.BytesIO(data)) as im:
            im.verify()
        with Image.open(io.BytesIO(data)) as im:
            assert im.width > 300 and im.height > 200


def test_self_contained_without_script(report):
    page, p = report
    text = page.read_text(encoding="utf-8")
    assert "script" not in p.tags
    assert 'src="http' not in text and "href=\"http" not in text
    assert "<link" not in text


def test_rig_parameters_with_units_and_sources(report):
    _, p = report
    rows = p.tables["rig-parameters"]
    assert rows[0] == ["parameter", "what", "value", "unit", "source", "note"]
    by_key = {r[0]: r for r in rows[1:]}
    for sec, fields in SCHEMA.items():
        for key in fields:
            assert f"{sec}.{key}" in by_key, f"{sec}.{key} missing"
    assert by_key["frame.width"][2:5] == ["0.6", "m", "paper"]
    assert by_key["winch.gear_ratio"][4] == "assumption"
    assert by_key["motor.torque_constant"][4] == "derived"
    assert by_key["cables.stiffness"][5].startswith("assumption:")


PROBE = """<pre id="probe">pending</pre><script>
window.addEventListener("load", function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var cells = document.querySelectorAll("table td").length;
  document.getElementById("probe").textContent =
      "images " + imgs.length + " decoded " + ok + " cells " + cells;
});
</script></body>"""


def test_page_renders_in_a_browser(report, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.fail("chromium not installed: run tools/install-test-tools.sh")
    page, parsed = report
    # The report has no script; a copy with a probe reports what the browser decoded.
    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE),
                     encoding="utf-8")
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
           "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    dom = run.stdout
    n_cells = sum(len(r) for rows in parsed.tables.values() for r in rows[1:])
    assert f"images {EXPECTED_IMAGES} decoded {EXPECTED_IMAGES} cells {n_cells}" in dom, \
        dom[dom.find('id="probe"'):][:200]
    for name in PAPER_TABLES:
        assert f'id="table-{name}"' in dom
    assert "|L1 - L1ref|" in dom


def _cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cablescaffold.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_simulate_writes_the_figures(tmp_path):
    run = _cli("simulate", "paper-sim", "--out", "tmp", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    out = tmp_path / "tmp"
    names = ["fig6_reference.png", "fig7_tracking.png", "fig8_errors.png", "tensions.png",
             "workspace_path.png"]
    for name in names:
        f = out / name
        assert f.is_file(), f"{name} not written"
        assert f.read_bytes().startswith(PNG_SIGNATURE)
        assert f"wrote {Path('tmp') / name}" in run.stdout
    # paper-sim measures the cords exactly (ideal encoders): no hardware figure.
    assert not (out / "fig10_hardware.png").exists()
    assert (out / "timeseries.csv").is_file() and (out / "metrics.json").is_file()


def test_report_command(tmp_path):
    run = _cli("report", "--out", "rep", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    page = tmp_path / "rep" / "index.html"
    assert page.is_file()
    assert "report written to" in run.stdout
    assert page.read_text(encoding="utf-8").count('src="data:image/png;base64,') \
        == EXPECTED_IMAGES


def test_report_refuses_a_file_as_folder(tmp_path):
    (tmp_path / "f").write_text("x")
    run = _cli("report", "--out", "f", cwd=tmp_path)
    assert run.returncode == 2
    assert "not a folder" in run.stderr
