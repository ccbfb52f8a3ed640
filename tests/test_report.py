"""``fpijax report``: one self-contained HTML page per result directory, checked without a
browser (its HTML parsed: no external reference of any kind; its table, figures, config and
provenance read back) and in headless Chromium (no failed or external request, every image
decodes, one table row per parameter, a screenshot)."""

import base64
import io
import json
import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax.config._hash import config_hash

SHORT = {"name": "report_duffing", "plant": {"type": "duffing"},
         "simulation": {"t_end": 0.5, "dt": 2e-3}}
CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def ranked(tmp_path_factory):
    """A rank with --convergence saved to a directory, and its report written there."""
    result = fpijax.rank(SHORT, convergence=True)
    out = result.save(tmp_path_factory.mktemp("report") / "rank")
    path = fpijax.write_report(out)
    return result, out, path


class Page(HTMLParser):
    """The tags and attributes of a page, its table cells and its <pre> texts."""

    def __init__(self):
        super().__init__()
        self.tags, self.attrs, self.rows, self.pre = [], [], [], {}
        self._cell, self._pre = None, None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += [(tag, k, v or "") for k, v in attrs]
        classes = dict(attrs).get("class", "")
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "pre":
            self._pre = (classes, [])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self.rows:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "pre" and self._pre is not None:
            self.pre[self._pre[0]] = "".join(self._pre[1])
            self._pre = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._pre is not None:
            self._pre[1].append(data)


def parse(html: str) -> Page:
    page = Page()
    page.feed(html)
    return page


URL_ATTRS = {"src", "href", "srcset", "action", "poster", "data", "formaction", "background",
             "xlink:href", "manifest", "cite", "ping"}


def external_references(html: str) -> list[str]:
    """Everything in a page that would make a browser ask for another resource: a URL
    attribute that is not an inline data: image, a link/script/iframe/object/embed tag, a
    CSS @import or url(), and any http(s):// or //host text."""
    page = parse(html)
    found = [f"<{t}>" for t in page.tags if t in ("link", "script", "iframe", "object", "embed",
                                                  "base", "source", "track", "audio", "video")]
    for tag, key, value in page.attrs:
        if key in URL_ATTRS and not value.startswith("data:image/png;base64,"):
            found.append(f"{tag} {key}={value[:60]!r}")
        if key == "style" and "url(" in value:
            found.append(f"{tag} style url()")
    found += re.findall(r"(?i)@import[^;]*", html)
    found += re.findall(r"(?i)url\s*\([^)]*\)", html)
    found += re.findall(r"(?i)\bhttps?://[^\s\"'<>]+", html)
    found += re.findall(r"(?i)[\"'(=\s]//[a-z0-9.-]+\.[a-z]{2,}", html)
    return found


def test_the_external_reference_check_finds_planted_ones():
    for planted in ('<img src="https://cdn.example.org/a.png">', '<link rel="stylesheet" '
                    'href="x.css">', "<style>@import 'x.css';</style>",
                    '<div style="background: url(//fonts.example.com/f.woff)">',
                    "<script src='app.js'></script>", '<img src="figure.png">',
                    '<a href="//example.com/page">x</a>'):
        assert external_references(f"<html><body>{planted}</body></html>"), planted
    assert external_references('<img src="data:image/png;base64,iVBO">') == []


def test_the_report_references_nothing_outside_itself(ranked):
    _, _, path = ranked
    html = path.read_text()
    assert external_references(html) == []
    assert html.lstrip().lower().startswith("<!doctype html>")


def test_the_report_holds_the_answer_figures_config_and_provenance(ranked):
    result, out, path = ranked
    page = parse(path.read_text())
    # The answer first: one body row per rank row, its band in the last cell.
    (head, *body) = [r for r in page.rows if len(r) > 5]
    assert head[0] == "parameter" and head[-1] == "answer"
    assert [r[0] for r in body] == [r.key.removeprefix("plant.") for r in result.rows]
    assert [r[-1].replace(" (borderline)", "") for r in body] == [r.band for r in result.rows]
    assert page.pre["table"].strip() == result.table().strip()
    # Every figure of the directory, embedded, decodes to the same pixels as the file.
    import matplotlib.image as mpimg

    images = [v for t, k, v in page.attrs if t == "img" and k == "src"]
    files = sorted(out.glob("*.png"))
    assert len(images) == len(files) >= 1
    for src, file in zip(images, files):
        pixels = mpimg.imread(io.BytesIO(base64.b64decode(src.split(",", 1)[1])), format="png")
        assert pixels.shape[0] > 100 and pixels.std() > 0
        np.testing.assert_array_equal(pixels, mpimg.imread(file))
    # The config as run reads back as the same config.
    from fpijax._yaml import loads

    assert fpijax.load_config(loads(page.pre["config"])).to_dict() == result.config.to_dict()
    facts = {r[0]: r[1] for r in page.rows if len(r) == 2}
    assert facts["config_hash"] == config_hash(result.config)
    assert facts["versions.fpijax"] == fpijax.__version__
    assert {"versions.jax", "versions.python", "cpu", "wall_seconds", "compile_seconds"} <= set(
        facts)
    assert json.loads(page.pre["data"]) == json.loads(json.dumps(result.to_dict()))


def test_text_from_a_config_is_escaped_not_markup(tmp_path):
    result = fpijax.rank({**SHORT, "description": "<script>alert(1)</script> & <b>x</b>"})
    html = fpijax.render_report(result, result.save(tmp_path / "r"))
    assert "<script" not in html and "&lt;script&gt;" in html
    assert external_references(html) == []


def test_a_sweep_directory_gets_its_maps_and_its_manifest(tmp_path):
    config = {**SHORT, "name": "report_sweep", "sweep": {"plant.k3": {"values": [10.0, 15.0]}}}
    out = tmp_path / "sweep"
    fpijax.sweep(config).save(out)
    html = fpijax.write_report(out).read_text()
    assert external_references(html) == []
    page = parse(html)
    images = [v for t, k, v in page.attrs if t == "img" and k == "src"]
    assert len(images) == len(list(out.glob("*.png"))) >= 1
    facts = {r[0]: r[1] for r in page.rows if len(r) == 2}
    manifest = json.loads((out / "manifest.json").read_text())
    assert facts["config_hash"] == manifest["config_hash"]
    assert facts["points"] == "2" and facts["diverged_points"] == "0"


def test_an_identifiability_directory_is_read_back_from_its_json_alone(tmp_path):
    """The page of an identifiability result: its printed table, its figure, its point."""
    result = fpijax.identifiability(SHORT)
    out = result.save(tmp_path / "ident")
    html = fpijax.write_report(out).read_text()
    assert external_references(html) == []
    page = parse(html)
    images = [v for t, k, v in page.attrs if t == "img" and k == "src"]
    assert len(images) == 1 and images[0].startswith("data:image/png;base64,")
    texts = " ".join(page.pre.values())
    for key in result.keys:  # every studied parameter's row of the table as printed
        assert key in texts
    assert "type: duffing" in texts  # the point as run


def test_the_report_joins_the_directory_listing(ranked, tmp_path):
    """A later --force of the writer removes report.html with the rest, and refuses nothing."""
    result, _, _ = ranked
    out = result.save(tmp_path / "again")
    fpijax.write_report(out)
    assert (out / "report.html").is_file()
    result.save(out, force=True)
    assert not (out / "report.html").exists() and (out / "rank.json").is_file()


def test_cli_report_writes_the_page_and_refuses_a_directory_without_a_result(ranked, tmp_path):
    _, out, _ = ranked
    proc = subprocess.run([sys.executable, "-m", "fpijax.cli", "report", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert str(out / "report.html") in proc.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    proc = subprocess.run([sys.executable, "-m", "fpijax.cli", "report", str(empty)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "holds no result fpijax can read back" in line and "rank.json" in line
    assert not (empty / "report.html").exists()


def _browser():
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (.ci/run installs Debian's chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    return sync_playwright


def test_the_report_in_headless_chromium(ranked, tmp_path):
    """Loaded from file:// with every other request aborted and recorded: none is made,
    none fails, every image decodes, the table has one row per parameter; a screenshot is
    saved ($FPIJAX_REPORT_SCREENSHOT, else the test's tmp_path) and its path printed."""
    sync_playwright = _browser()
    result, _, path = ranked
    requests, failed, errors = [], [], []
    shot = Path(os.environ.get("FPIJAX_REPORT_SCREENSHOT") or tmp_path / "report.png")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM))
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("request", lambda r: requests.append(r.url))
            page.on("requestfailed", lambda r: failed.append(r.url))
            page.on("pageerror", lambda e: errors.append(str(e)))

            def only_the_file(route):
                if route.request.url == path.as_uri():
                    route.continue_()
                else:
                    route.abort()

            page.route("**/*", only_the_file)
            page.goto(path.as_uri(), wait_until="load")
            images = page.evaluate(
                "Array.from(document.images).map(i => [i.complete, i.naturalWidth, "
                "i.naturalHeight, i.src.slice(0, 22)])")
            rows = page.evaluate("document.querySelectorAll('table.result tbody tr').length")
            first_cells = page.evaluate(
                "Array.from(document.querySelectorAll('table.result tbody tr td:first-child'))"
                ".map(td => td.textContent)")
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert [u for u in requests if u != path.as_uri()] == []
    assert failed == [] and errors == []
    assert images and all(c and w > 0 and h > 0 and s == "data:image/png;base64,"
                          for c, w, h, s in images), images
    assert rows == len(result.rows)
    assert first_cells == [r.key.removeprefix("plant.") for r in result.rows]
    assert shot.stat().st_size > 0
    print(f"report screenshot: {shot}")


def test_any_result_with_the_protocol_renders_without_code_of_its_own(tmp_path):
    """A result class the report has never seen (table() and to_dict(), no markdown, no
    figure registered): its text, statuses, provenance and the PNGs beside it are shown."""
    import matplotlib.pyplot as plt

    from fpijax._result import Result

    class Identifiability(Result):
        def table(self):
            return "p3: identifiable (condition 12)"

        def to_dict(self):
            return {"config": {"name": "toy", "plant": {"type": "bergman"}},
                    "rows": [{"parameter": "plant.p3", "status": "measured"},
                             {"parameter": "plant.w", "status": "skipped"}],
                    "provenance": {"versions": {"fpijax": "9.9"}, "commit": "abc"}}

    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [1, 0])
    fig.savefig(tmp_path / "identifiability.png")
    plt.close(fig)
    html = fpijax.render_report(Identifiability(), tmp_path)
    assert external_references(html) == []
    page = parse(html)
    assert page.pre["table"] == "p3: identifiable (condition 12)"
    facts = {r[0]: r[1] for r in page.rows if len(r) == 2}
    assert facts["statuses"] == "measured: 1, skipped: 1"
    assert (facts["versions.fpijax"], facts["commit"]) == ("9.9", "abc")
    assert facts["config_hash"] == config_hash({"name": "toy", "plant": {"type": "bergman"}})
    assert [k for t, k, _ in page.attrs if t == "img" and k == "src"] == ["src"]
    assert "<table class=\"result\">" not in html  # no markdown(): the text is the answer
