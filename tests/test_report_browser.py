"""The HTML report renders in a real browser: headless Chromium, offline.

Chromium takes a screenshot (it must not be blank) and dumps the DOM after layout (it must
hold the MathML and every section). Network access is disabled in the browser flags, so a
report that needed a CDN would render without it.

Without Chromium the tests skip, saying so, so that the README's test command passes on any
machine. CI installs Debian's ``chromium`` and sets ``LYAPFORCE_REQUIRE_BROWSER=1``
(:data:`REQUIRE_ENV`), under which a missing Chromium fails instead: a browser test that
silently skipped in CI would prove nothing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from lyapforce.report import SECTIONS, render_html

pytestmark = pytest.mark.browser

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium") or "") if p and Path(p).exists()), None)

#: Environment variable that makes a missing Chromium a failure (set by ``.ci/run``).
REQUIRE_ENV = "LYAPFORCE_REQUIRE_BROWSER"

#: What to do when Chromium is missing.
INSTALL_HINT = "install it with: apt-get install -y chromium fonts-lmodern"


def missing_chromium(environ: dict[str, str] | None = None) -> tuple[bool, str]:
    """What a browser test does without Chromium: ``(fail, reason)``.

    Fails when :data:`REQUIRE_ENV` is set to a true value (``1``, ``true``, ``yes``), skips
    otherwise; the reason says which and how to install Chromium.
    """
    value = (os.environ if environ is None else environ).get(REQUIRE_ENV, "")
    if value.strip().lower() in ("1", "true", "yes"):
        return True, f"chromium is not installed and {REQUIRE_ENV}={value} requires it: {INSTALL_HINT}"
    return False, f"chromium is not installed ({INSTALL_HINT}; {REQUIRE_ENV}=1 makes this a failure)"


@pytest.fixture(scope="module")
def chromium() -> str:
    """Path of the Chromium executable; skips (or, in CI, fails) the test when there is none."""
    if CHROMIUM is None:
        fail, reason = missing_chromium()
        if fail:
            pytest.fail(reason)
        pytest.skip(reason)
    return CHROMIUM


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


def _chromium(exe: str, args: list[str], profile: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [exe, *FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture(scope="module")
def report_file(chromium: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_report import HOSTILE, synthetic_job

    path = tmp_path_factory.mktemp("browser") / "report.html"
    path.write_text(render_html(synthetic_job(name=HOSTILE)), encoding="utf-8")
    return path


def test_screenshot_is_not_blank(chromium: str, report_file: Path, tmp_path: Path) -> None:
    from PIL import Image

    shot = tmp_path / "shot.png"
    with tempfile.TemporaryDirectory() as profile:
        proc = _chromium(chromium, [f"--screenshot={shot}", report_file.as_uri()], profile)
    assert shot.exists(), proc.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.shape == (1300, 900)
    background = np.median(img)
    ink = np.mean(np.abs(img - background) > 40)
    assert ink > MIN_INK_FRACTION, f"only {ink:.3%} of the screenshot differs from the background"


def test_dom_has_mathml_and_sections_and_no_script(chromium: str, report_file: Path):
    with tempfile.TemporaryDirectory() as profile:
        proc = _chromium(chromium, ["--dump-dom", report_file.as_uri()], profile)
    dom = proc.stdout
    assert "<math" in dom, proc.stderr[-2000:]
    assert dom.count("<svg") >= 3
    for sid, _ in SECTIONS:
        assert f'id="{sid}"' in dom
    # The hostile name stayed text: the browser built no script element from it.
    assert "<script" not in dom
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in dom


@pytest.mark.parametrize(
    ("value", "fails"),
    [("1", True), ("true", True), ("YES", True), ("", False), ("0", False), ("no", False)],
    ids=["1", "true", "YES", "empty", "0", "no"],
)
def test_missing_chromium_fails_only_when_required(value: str, fails: bool) -> None:
    fail, reason = missing_chromium({REQUIRE_ENV: value} if value else {})
    assert fail is fails
    assert "chromium is not installed" in reason and "apt-get install -y chromium" in reason
    assert REQUIRE_ENV in reason
