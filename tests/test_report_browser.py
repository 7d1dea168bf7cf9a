"""The HTML report renders in a real browser: headless Chromium, offline.

Chromium takes a screenshot (it must not be blank) and dumps the DOM after layout (it must
hold the MathML and every section). Network access is disabled in the browser flags, so a
report that needed a CDN would render without it. CI installs Debian's ``chromium``
(see ``.ci/run``).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from lyapforce.report import SECTIONS, render_html

pytestmark = pytest.mark.browser

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium") or "") if p and Path(p).exists()), None)

#: Flags of every Chromium run: headless, no sandbox (containers), nothing fetched.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=900,1300",
)

#: Share of pixels that must differ from the page background for a screenshot to count as
#: rendered (text, tables and figures cover far more than this).
MIN_INK_FRACTION = 0.02


def _chromium(args: list[str], profile: str) -> subprocess.CompletedProcess[str]:
    if CHROMIUM is None:
        # Not a skip: CI installs chromium, and a browser test that silently skips there
        # would prove nothing. Deselect locally with ``-m "not browser"``.
        pytest.fail("chromium is not installed: apt-get install -y chromium fonts-lmodern")
    return subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture(scope="module")
def report_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_report import HOSTILE, synthetic_job

    path = tmp_path_factory.mktemp("browser") / "report.html"
    path.write_text(render_html(synthetic_job(name=HOSTILE)), encoding="utf-8")
    return path


def test_screenshot_is_not_blank(report_file: Path, tmp_path: Path) -> None:
    from PIL import Image

    shot = tmp_path / "shot.png"
    with tempfile.TemporaryDirectory() as profile:
        proc = _chromium([f"--screenshot={shot}", report_file.as_uri()], profile)
    assert shot.exists(), proc.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.shape == (1300, 900)
    background = np.median(img)
    ink = np.mean(np.abs(img - background) > 40)
    assert ink > MIN_INK_FRACTION, f"only {ink:.3%} of the screenshot differs from the background"


def test_dom_has_mathml_and_sections_and_no_script(report_file: Path):
    with tempfile.TemporaryDirectory() as profile:
        proc = _chromium(["--dump-dom", report_file.as_uri()], profile)
    dom = proc.stdout
    assert "<math" in dom, proc.stderr[-2000:]
    assert dom.count("<svg") >= 3
    for sid, _ in SECTIONS:
        assert f'id="{sid}"' in dom
    # The hostile name stayed text: the browser built no script element from it.
    assert "<script" not in dom
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in dom
