"""The HTML report in a real headless browser (Debian's Chromium): it renders offline, every image loads, it prints.

``.ci/run`` installs Chromium, so in CI these never skip.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from urbangng.faces.casestudy import example, run_case

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    if os.environ.get("CI"):
        raise RuntimeError("CI must test the report in a browser: .ci/run installs chromium")
    pytest.skip("Chromium is not installed (apt-get install -y chromium)", allow_module_level=True)

pytestmark = pytest.mark.slow

#: Chromium with no network at all: every host unresolvable, every request sent to a closed port.
OFFLINE = ["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--proxy-server=127.0.0.1:9",
           "--host-resolver-rules=MAP * ~NOTFOUND"]
#: Appended to a copy of the report: once the page has loaded, its title says what the browser laid out: the images
#: and those that loaded, those with a caption, the first section's heading, and whether the page is wider than
#: the window (a table or map that would need a sideways scroll).
PROBE = ("<script>window.addEventListener('load', () => { const images = [...document.images]; document.title = "
         "'images ' + images.length + ' loaded ' + images.filter(i => i.complete && i.naturalWidth > 0).length + "
         "' captioned ' + images.filter(i => i.closest('figure')?.querySelector('figcaption')).length + "
         "' wide ' + (document.documentElement.scrollWidth > window.innerWidth) + "
         "' first ' + document.querySelector('h2').textContent; })</script>")

def chromium(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "HOME": str(cwd)}  # a profile of its own, in the test's folder
    return subprocess.run([CHROMIUM, *OFFLINE, *args], capture_output=True, text=True, timeout=300, cwd=cwd,
                          env=env)


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("report")
    case = folder / "tenerife.toml"
    shutil.copy(example("tenerife"), case)
    return Path(run_case(case).paths[1])


def test_the_report_renders_offline_with_every_image_loaded(report):
    probed = report.with_name("probed.html")
    probed.write_text(report.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = chromium("--window-size=1024,768", "--virtual-time-budget=10000", "--dump-dom", probed.as_uri(),
                   cwd=report.parent).stdout
    title = re.search(r"<title>images (\d+) loaded (\d+) captioned (\d+) wide (\w+) first ([^<]+)</title>", dom)
    assert title, dom[:500]
    images, loaded, captioned = map(int, title.groups()[:3])
    assert images == 3 and loaded == images  # one map per analysis, all drawn with no network
    assert captioned == images  # each map says what its colours are
    assert title.group(4) == "false"  # nothing wider than a 1024-pixel window
    assert title.group(5) == "In short"  # the planner's summary comes first


def test_a_screenshot_is_taken(report):
    shot = report.with_name("report.png")
    chromium("--window-size=1280,2400", f"--screenshot={shot}", report.as_uri(), cwd=report.parent)
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000  # a page with maps, not a blank one


def pdf_pages(html: Path) -> int:
    pdf = html.with_suffix(".pdf")
    chromium("--no-pdf-header-footer", f"--print-to-pdf={pdf}", html.as_uri(), cwd=html.parent)
    data = pdf.read_bytes()
    assert data[:5] == b"%PDF-"
    return data.count(b"/Type /Page") - data.count(b"/Type /Pages")


def test_the_report_prints_to_pdf_an_analysis_a_page(report):
    text = report.read_text(encoding="utf-8")
    assert "@media print{" in text and "h2{break-before:page}" in text
    runs_on = report.with_name("no_page_breaks.html")
    runs_on.write_text(text.replace("h2{break-before:page}", ""), encoding="utf-8")
    pages = pdf_pages(report)
    # The summary, the inputs, each of the 3 analyses and the technical details each start a page: more pages than
    # the same report without that rule, which runs the sections together.
    assert pages >= 6 and pages > pdf_pages(runs_on)
