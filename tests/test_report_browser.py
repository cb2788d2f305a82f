"""report.html in a real browser (headless Chromium): it fits a 1400 px window and every figure loads."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from test_campaign_report import small_report_campaign

WINDOW = (1400, 900)
CHROMIUM = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
DRIVERS = ("chromedriver",)


def _which(names) -> str | None:
    for name in names:
        found = shutil.which(name) or (f"/usr/bin/{name}" if Path(f"/usr/bin/{name}").is_file() else None)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium driven by selenium, or a skip saying what is missing."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as exc:
        pytest.skip(f"selenium is not installed ({exc}); pip install -e '.[test]'")
    binary, driver = _which(CHROMIUM), _which(DRIVERS)
    if binary is None or driver is None:
        pytest.skip(f"no browser to test in: chromium {binary or 'not found'}, chromedriver {driver or 'not found'} "
                    "(apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={WINDOW[0]},{WINDOW[1]}"):
        options.add_argument(arg)
    try:
        b = webdriver.Chrome(options=options, service=Service(driver))
    except Exception as exc:  # a browser that cannot start is a machine without one
        pytest.skip(f"chromium would not start: {' '.join(str(exc).split())[:300]}")
    b.set_window_size(*WINDOW)
    yield b
    b.quit()


def test_the_report_fits_the_window_and_shows_every_figure(browser, tmp_path):
    result, _ = small_report_campaign(tmp_path, seeds=2, svg=False)  # the page needs no SVG beside it
    assert not (result.out / "svg").exists()
    browser.get(result.report.resolve().as_uri())
    state = browser.execute_script(
        "return {scroll: document.documentElement.scrollWidth, inner: window.innerWidth,"
        " images: Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]),"
        " wide: Array.from(document.querySelectorAll('body *')).filter("
        "   e => e.getBoundingClientRect().right > window.innerWidth + 1 && !e.closest('.scroll')).length,"
        " claim: (document.querySelector('table.claims tr:nth-child(2) th') || {}).offsetWidth || 0}")
    assert state["inner"] == WINDOW[0] or state["inner"] > 1000, state["inner"]
    assert state["scroll"] <= state["inner"], state
    assert state["wide"] == 0
    alts = [alt for alt, _, _ in state["images"]]
    # 3 rank maps and 3 overlays (the case, 2 sweep points), 1 sweep
    assert len(alts) == 7 and sum(a.startswith("sweep ") for a in alts) == 1
    assert all(complete and width > 0 for _, complete, width in state["images"]), state["images"]
    _the_rank_maps_open_the_page_and_fit(browser, 3)
    assert state["claim"] >= 150  # the claim column does not wrap at a few characters
    shot = tmp_path / "report.png"
    assert browser.save_screenshot(str(shot))
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_an_analysed_report_fits_the_window_and_shows_its_criterion_chart(browser, tmp_path):
    """compare --analyse adds a margins table and a criterion chart per case: the page still
    fits 1400 px, and the chart loads beside the overlays."""
    import re

    from pitchlab.campaign import compare

    text = (Path(__file__).parents[1] / "scenarios" / "thesis_12p5deg_aircraft.xml").read_text()
    text = re.sub(r'end="[0-9.]+"', 'end="8.0"', text)
    xml = tmp_path / "short_aircraft.xml"
    xml.write_text(text)
    result = compare([str(xml)], controllers=["pi", "pid"], seeds=1, workers=1, out=tmp_path / "out", analyse=True)
    browser.get(result.report.resolve().as_uri())
    state = browser.execute_script(
        "return {scroll: document.documentElement.scrollWidth, inner: window.innerWidth,"
        " images: Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]),"
        " wide: Array.from(document.querySelectorAll('body *')).filter("
        "   e => e.getBoundingClientRect().right > window.innerWidth + 1 && !e.closest('.scroll')).length}")
    assert state["scroll"] <= state["inner"], state
    assert state["wide"] == 0
    alts = [alt for alt, _, _ in state["images"]]
    assert sum(a.startswith("criterion chart") for a in alts) == 1, alts
    assert all(complete and width > 0 for _, complete, width in state["images"]), state["images"]
    _the_rank_maps_open_the_page_and_fit(browser, 1)
    assert browser.save_screenshot(str(tmp_path / "report_analysed.png"))


def _the_rank_maps_open_the_page_and_fit(browser, n: int) -> None:
    """The page's first pictures are its ``n`` rank maps, above the answers, the first one in the
    first screen; each loads, is at most 1400 px wide and inside the window, shown at its own
    width (not squeezed) and not enlarged past its pixels."""
    maps = browser.execute_script(
        "const answers = Array.from(document.querySelectorAll('h2')).find(h => h.textContent === 'Answers');"
        "return Array.from(document.images).map((i, k) => { const r = i.getBoundingClientRect();"
        " return {k: k, map: i.alt.startsWith('rank map '), complete: i.complete, natural: i.naturalWidth,"
        "  width: r.width, left: r.left, right: r.right, top: r.top + window.scrollY, attr: i.getAttribute('width'),"
        "  above: !!(answers && (i.compareDocumentPosition(answers) & Node.DOCUMENT_POSITION_FOLLOWING)),"
        "  clipped: i.parentElement.scrollWidth > i.parentElement.clientWidth + 1}; });")
    ranked = [m for m in maps if m["map"]]
    assert len(ranked) == n and [m["k"] for m in ranked] == list(range(n)), maps
    assert ranked[0]["top"] < WINDOW[1], ranked[0]
    inner = browser.execute_script("return window.innerWidth")
    for m in ranked:
        assert m["complete"] and m["natural"] > 0, m
        assert 0 < m["width"] <= 1400 and m["left"] >= 0 and m["right"] <= inner and not m["clipped"], m
        assert m["above"], m
        assert m["width"] == pytest.approx(float(m["attr"]), abs=0.5) and m["natural"] >= m["width"], m
