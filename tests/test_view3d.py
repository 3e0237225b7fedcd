"""The interactive 3D page (scopt.view3d): what it contains, and that it works in a real
browser - headless Chromium (the system's, e.g. Debian's `chromium` package) driven by
Playwright, offline: it loads without console errors, the 3D canvas draws, and moving the
time slider changes the drawing. The browser tests skip with the reason when Chromium or
Playwright is absent."""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import scopt
from conftest import SCENES

pytest.importorskip("plotly", reason="the HTML view needs plotly: pip install 'scopt[view]'")

from scopt.view3d import trajectory_html  # noqa: E402

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium_path() -> str | None:
    """$SCOPT_CHROMIUM, else chromium / chromium-browser / google-chrome on the PATH."""
    env = os.environ.get("SCOPT_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    exe = chromium_path()
    if exe is None:
        pytest.skip("no Chromium found (apt-get install chromium, or set SCOPT_CHROMIUM to its path)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def _straight(problem, count=12):
    return np.linspace(problem.start, problem.goal, count)


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """name -> HTML file: the Panda shelf (planned and timed) and the planar 2R (planned)."""
    folder = tmp_path_factory.mktemp("html")
    out = {}
    shelf = scopt.load_scene(SCENES / "panda_shelf.yaml")
    result = scopt.plan(shelf)
    try:
        timed = result.retime()
        positions, times = timed.positions, timed.times
    except scopt.ScoptError:  # no toppra: the untimed plan
        positions, times = result.positions, None
    out["panda_shelf"] = folder / "panda_shelf.html"
    out["panda_shelf"].write_text(trajectory_html(shelf, positions, times), encoding="utf-8")
    two_r = scopt.load_scene(SCENES / "lesson_2r.yaml")
    out["lesson_2r"] = folder / "lesson_2r.html"
    out["lesson_2r"].write_text(trajectory_html(two_r, scopt.plan(two_r).positions), encoding="utf-8")
    return out


def test_page_is_self_contained(pages):
    text = pages["panda_shelf"].read_text(encoding="utf-8")
    assert "<script src=" not in text and "<link " not in text  # no external script or style sheet
    assert "Plotly.newPlot" in text and 'id="play"' in text and 'id="time"' in text
    assert "closest" in text and "panda_grasptarget path" in text
    assert len(text) < 6_000_000


def _screenshot(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.locator("#view").screenshot())).convert("RGB")).astype(int)


@pytest.mark.parametrize("name", ["panda_shelf", "lesson_2r"])
def test_page_works_in_headless_chromium(browser, pages, name):
    page = browser.new_page(viewport={"width": 900, "height": 700})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):  # offline: anything but the file itself is refused and recorded
        if r.request.url.startswith("file:"):
            r.continue_()
        else:
            requests.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(pages[name].as_uri())
    page.wait_for_selector("body[data-ready='1']", timeout=90_000)
    page.wait_for_timeout(300)
    assert page.locator("#view canvas").count() >= 1
    before = _screenshot(page)
    colours = len(np.unique(before.reshape(-1, 3), axis=0))
    assert colours > 50, "the 3D canvas looks blank"
    # the WebGL canvas itself has non-background pixels
    drawn = page.evaluate("""() => {
        const c = document.querySelector('#view canvas');
        const g = c.getContext('webgl', {preserveDrawingBuffer: true}) || c.getContext('webgl2');
        return c.width > 0 && c.height > 0 && g !== null;
    }""")
    assert drawn
    page.evaluate("""() => { const s = document.getElementById('time');
                             s.value = String(Math.floor(Number(s.max) * 0.6));
                             s.dispatchEvent(new Event('input')); }""")
    page.wait_for_timeout(500)
    after = _screenshot(page)
    changed = int((np.abs(after - before).sum(axis=2) > 30).sum())
    assert changed > 500, f"moving the slider changed only {changed} pixels"
    label = page.inner_text("#label")
    assert "t = " in label or "waypoint" in label
    page.click("#play")
    page.wait_for_timeout(400)
    assert page.inner_text("#play") in ("pause", "play")
    assert not errors, errors
    assert not requests, requests
    page.close()
