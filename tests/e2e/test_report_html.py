"""report.html of a whole run: well-formed, self-contained, complete, and drawn by a real browser."""

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from recalage.cli import main

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class StrictParser(HTMLParser):
    """Fails on an end tag that does not close the innermost open element; records the tags."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.imgs, self.ids, self.refs = [], [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a)
        if "id" in a:
            self.ids.append(a["id"])
        for k in ("src", "href", "action", "poster", "data"):
            if k in a:
                self.refs.append((tag, k, a[k]))
        if tag not in VOID:
            self.stack.append((tag, self.getpos()))

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            self.errors.append(f"end tag of void element {tag} at {self.getpos()}")
        elif not self.stack or self.stack[-1][0] != tag:
            self.errors.append(f"</{tag}> at {self.getpos()} closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()


@pytest.fixture(scope="module")
def beam_report():
    d = Path(tempfile.mkdtemp(prefix="recalage-report-"))
    assert main(["demo", "beam", "--out", str(d), "--quiet"]) == 0
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _parse(page: str) -> StrictParser:
    p = StrictParser()
    p.feed(page)
    p.close()
    return p


def test_report_is_well_formed_and_refers_to_nothing_outside(beam_report):
    page = (beam_report / "report.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    p = _parse(page)
    assert p.errors == [] and p.stack == []
    assert len(p.ids) == len(set(p.ids))
    for tag, attr, v in p.refs:  # only in-page anchors and embedded images
        assert (attr == "href" and v.startswith("#") and v[1:] in p.ids) or v.startswith("data:image/png;base64,"), v
    assert not re.search(r"url\(|@import|https?://|file:|<script|<link|<iframe", page, re.I)
    assert len(p.imgs) >= 10
    for img in p.imgs:
        png = base64.b64decode(img["src"].split(",", 1)[1], validate=True)
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 2000
        assert img.get("alt")


def test_report_says_what_the_run_found(beam_report):
    page = (beam_report / "report.html").read_text(encoding="utf-8")
    res = json.loads((beam_report / "result.json").read_text())
    for title in ("Study", "Warnings", "Test-analysis correlation", "Sensors", "Localisation", "Convergence",
                  "Parameters", "Pictures of the structure", "Provenance"):
        assert f">{title}</h2>" in page, title
    assert f"{res['xi_T_final']:.3f} % final" in page
    assert "gain → corrected ×0.664" in page  # the planted channel 10, diagnosed and corrected
    for name, v in res["parameters"].items():
        assert f">{name}</td>" in page and f">{v:.6g}</td>" in page
    assert "SHA-256" in page and "paper Fig" not in page and "xi_ET^2" not in page
    # the PNG files are the embedded figures
    for f in ("sensors.png", "localization.png", "localization_initial.png", "convergence.png", "mac.png",
              "test_automac.png", "cre_map.png", "mode_shapes.png", "sensors_map.png"):
        data = (beam_report / f).read_bytes()
        assert base64.b64encode(data).decode() in page, f


def test_evaluate_and_sensors_write_a_report(tmp_path, capsys):
    assert main(["evaluate", "example:beam", "--out", str(tmp_path / "e"), "--quiet"]) == 0
    assert main(["sensors", "example:beam", "--out", str(tmp_path / "s"), "--quiet"]) == 0
    for d, must in (("e", ("Test-analysis correlation", "Pictures of the structure")), ("s", ("Sensors",))):
        page = (tmp_path / d / "report.html").read_text(encoding="utf-8")
        p = _parse(page)
        assert p.errors == [] and p.stack == [] and p.imgs
        for t in must:
            assert f">{t}</h2>" in page
    assert "gain → corrected" in (tmp_path / "s" / "report.html").read_text(encoding="utf-8")


def test_reports_on_frf_data(tmp_path, capsys, caplog):
    """sensors on the beam-FRF example writes a complete report (the sensor section on FRF cases,
    labelled by frequency line and excitation); an evaluation's report has the FRF section."""
    import logging

    from recalage.cre.forced import problem_for
    from recalage.examples.registry import load_example
    from recalage.report.html import ReportContext, write_report

    with caplog.at_level(logging.WARNING, logger="recalage.report"):
        assert main(["sensors", "example:beam-frf", "--out", str(tmp_path / "s"), "--quiet"]) == 0
        ex = load_example("beam-frf")
        res = problem_for(ex.model, ex.data).evaluate()
        (tmp_path / "e").mkdir()
        names = [f.name for f in write_report(tmp_path / "e", ReportContext(
            name=ex.name, command="evaluate", summary=res.to_dict(), model=ex.model, data=ex.data, initial=res))]
    assert not [r for r in caplog.records if "failed" in r.getMessage()], [r.getMessage() for r in caplog.records]
    page = (tmp_path / "s" / "report.html").read_text(encoding="utf-8")
    p = _parse(page)
    assert p.errors == [] and p.stack == [] and len(p.imgs) >= 2
    assert ">Sensors</h2>" in page and "gain → corrected" in page
    assert "Which frequency lines (and excitations) make each channel" in page
    assert {"report.html", "frf_overlay_F90.png", "frf_overlay_F44.png", "frf_lines.png", "sensors.png"} <= set(names)
    page = (tmp_path / "e" / "report.html").read_text(encoding="utf-8")
    assert ">FRFs: test against model</h2>" in page and ">Sensors</h2>" in page


def _chromium():
    for n in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(n):
            return shutil.which(n)
    return None


PROBE = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var res = performance.getEntriesByType('resource').map(function (e) { return e.name; })
      .filter(function (n) { return n.indexOf('data:') !== 0; });
  var out = {n: imgs.length, broken: imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
      .map(function (i) { return i.alt; }), widths: imgs.map(function (i) { return i.naturalWidth; }),
      external: res};
  var pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _run_chromium(exe, args, user_dir):
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={user_dir}", "--host-resolver-rules=MAP * ~NOTFOUND"]
    return subprocess.run([exe, *flags, *args], capture_output=True, text=True, timeout=180)


def test_report_opens_in_headless_chromium(beam_report, tmp_path):
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium is not on PATH (apt-get install -y chromium; .ci/run installs it)")
    page = (beam_report / "report.html").read_text(encoding="utf-8")
    probe = tmp_path / "probe.html"  # the report plus a probe script reading what the browser loaded
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    with tempfile.TemporaryDirectory() as ud:
        r = _run_chromium(exe, ["--virtual-time-budget=10000", "--dump-dom", probe.as_uri()], ud)
    m = re.search(r'<pre id="probe">(.*?)</pre>', r.stdout, re.S)
    assert m, r.stderr[-2000:]
    out = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert out["n"] == page.count("<img ") and out["n"] >= 10
    assert out["broken"] == [] and min(out["widths"]) > 200
    assert out["external"] == []
    shot_dir = Path(os.environ.get("RECALAGE_SCREENSHOT_DIR", tmp_path))
    shot_dir.mkdir(parents=True, exist_ok=True)
    shot = shot_dir / "report_screenshot.png"
    with tempfile.TemporaryDirectory() as ud:
        r = _run_chromium(exe, ["--window-size=1400,3000", f"--screenshot={shot}",
                                (beam_report / "report.html").as_uri()], ud)
    assert shot.is_file(), r.stderr[-2000:]
    from PIL import Image
    import numpy as np

    im = np.asarray(Image.open(shot).convert("L"), float)
    assert im.shape == (3000, 1400)
    assert (im < 128).mean() > 0.01  # text and figures drawn, not a blank page
