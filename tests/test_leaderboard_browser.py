"""The leaderboard in a real headless browser (Debian's chromium and chromium-driver, which
``.ci/run`` installs, through selenium; skipped where they are missing).

Two leaderboards: the shipped one as tracked (the front page answers within its first screen
at 1280×800 and never scrolls sideways at 1280 px, every entry page it links opens, no image
is broken, a video not built here gives way to the command that builds it), and a small one
built from a real recorded entry with ``build --media`` (its videos play: ``readyState >= 2``
and no media error)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from test_leaderboard import make_entry

from roadside.leaderboard.build import build
from roadside.leaderboard.entries import write_entry
from roadside.paths import CHECKOUT_LEADERBOARD

webdriver = pytest.importorskip("selenium.webdriver")


@pytest.fixture(scope="module")
def browser():
    chromium = shutil.which("chromium")
    driver = shutil.which("chromedriver")
    if not chromium or not driver:
        pytest.skip("chromium / chromedriver not installed")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--autoplay-policy=no-user-gesture-required"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    b = webdriver.Chrome(service=Service(driver), options=opts)
    b.set_window_size(1280, 800)
    yield b
    b.quit()


def _open(b, path):
    b.get_log("browser")  # drop what an earlier page logged
    b.get(path.as_uri())
    return [m for m in b.get_log("browser") if m["level"] == "SEVERE"]


def _viewport(b, width=1280, height=800):
    """Resize so that the page's viewport (not the window) is ``width`` × ``height``."""
    b.set_window_size(width, height)
    inner = b.execute_script("return [window.innerWidth, window.innerHeight]")
    b.set_window_size(2 * width - inner[0], 2 * height - inner[1])


def _broken_images(b) -> list[str]:
    """The images that do not load. The figures load lazily (one far below the viewport is not
    fetched until it comes near), so each image not yet loaded is scrolled into view in turn and
    given up to 10 s to finish: a fast scroll past it can leave it unfetched, which is not broken.
    Broken means the browser finished with it and has no pixels (``complete`` and width 0)."""
    import time

    pending = b.execute_script("return Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))")
    broken = []
    for image in pending:
        b.execute_script("arguments[0].scrollIntoView({block: 'center'})", image)
        for _ in range(100):
            if b.execute_script("return arguments[0].complete", image):
                break
            time.sleep(0.1)
        if not b.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", image):
            broken.append(image.get_attribute("src"))
    b.execute_script("window.scrollTo(0, 0)")
    return broken


SHIPPED = CHECKOUT_LEADERBOARD / "index.html"


@pytest.mark.skipif(not SHIPPED.exists(), reason="no checkout leaderboard")
def test_the_shipped_front_page_answers_in_its_first_screen(browser):
    _viewport(browser)
    assert not _open(browser, SHIPPED)
    top = browser.execute_script(
        "const t=document.querySelector('table.ranked'); const r=t.tBodies[0].rows[1].getBoundingClientRect();"
        "return [r.top, r.bottom, window.innerHeight]")
    assert top[1] <= top[2], f"the first ranked row ends at y={top[1]:.0f}, below the first screen ({top[2]} px)"
    scroll, inner = browser.execute_script("return [document.documentElement.scrollWidth, window.innerWidth]")
    assert scroll <= inner, f"the page is {scroll} px wide at a {inner} px viewport: it scrolls sideways"
    headers = browser.execute_script("return Array.from(document.querySelectorAll('table.ranked thead th'))"
                                     ".map(h => h.textContent)")
    assert "hijack score" in headers and "cost / fit" in headers
    empty = browser.execute_script(  # no column of a ranked table is empty in every row
        "return Array.from(document.querySelectorAll('table.ranked')).flatMap(t => Array.from(t.tHead.rows[0].cells)"
        ".map((h, i) => [h.textContent, Array.from(t.querySelectorAll('tr:not(.block)')).slice(1)"
        ".every(r => !r.cells[i] || !r.cells[i].textContent.trim() || r.cells[i].textContent.trim() === '—')]))"
        ".filter(x => x[1]).map(x => x[0])")
    assert not empty, f"empty columns: {empty}"
    assert not _broken_images(browser)


@pytest.mark.skipif(not SHIPPED.exists(), reason="no checkout leaderboard")
def test_every_shipped_entry_page_opens_with_no_broken_image(browser):
    _viewport(browser)
    _open(browser, SHIPPED)
    links = browser.execute_script("return Array.from(document.querySelectorAll('a[href^=\"site/\"]'))"
                                   ".map(a => a.getAttribute('href'))")
    entries = sorted({p.stem for p in (CHECKOUT_LEADERBOARD / "entries").glob("*.json")})
    pages = sorted({link for link in links if link != "site/all.html"})
    assert pages and set(pages) <= {f"site/{e}.html" for e in entries}
    for page in [*(f"site/{e}.html" for e in entries), "site/all.html"]:
        path = CHECKOUT_LEADERBOARD / page
        assert path.exists(), page
        severe = _open(browser, path)
        assert not [m for m in severe if ".mp4" not in m["message"]], (page, severe)  # a video not built: handled below
        assert browser.find_element("css selector", "h1").text
        assert not _broken_images(browser), page
        errored = browser.execute_script("return Array.from(document.querySelectorAll('video'))"
                                         ".filter(v => v.error).length")
        assert errored == 0, f"{page}: a video failed to load and stayed on the page"


def test_a_built_leaderboard_plays_its_videos_and_sorts(browser, tmp_path, monkeypatch):
    """A real recorded entry (random on `left`), its videos drawn by ``build --media``."""
    from roadside.bench.grid import Cell, run_cell
    from roadside.leaderboard.media import draw_videos, planned_videos
    from roadside.leaderboard.record import record
    from roadside.paths import VARIABLE

    monkeypatch.setenv(VARIABLE, str(tmp_path))
    entries = tmp_path / "entries"
    cell = Cell("left", "carracing-ppo-bc", "random", (), (0,), 1, 1, 0)
    [path] = record({cell: run_cell(cell)}, entries)
    for attack, td in [("targeted", [5.0, 6.0]), ("targeted-eot", [2.0, 3.0]), ("untargeted", [9.0, 9.0])]:
        # against random's victim: a table ranks attacks against one victim at a time, random its baseline
        write_entry(make_entry(attack, attack != "untargeted", td, [0.1, 0.2], victim="carracing-ppo-bc"), entries)
    entry = json.loads(path.read_text())
    written = draw_videos([entry], entries)
    assert [p.name for p in written] == [v.name for v in planned_videos(entry)] == ["left-attack.mp4"]
    build(entries, tmp_path)

    _viewport(browser)
    assert not _open(browser, tmp_path / "index.html")
    ranked = browser.execute_script("return Array.from(document.querySelectorAll('table.ranked tbody.targeted "
                                    "tr:not(.block)')).map(r => [r.cells[0].textContent, r.cells[1].querySelector('a').textContent])")
    assert [a for rank, a in ranked if rank != "base"] == ["targeted-eot", "targeted"]  # target gain 7.5, 4.5
    assert [a for rank, a in ranked if rank == "base"] == ["random"]

    page = tmp_path / "site" / f"{path.stem}.html"
    assert not _open(browser, page)
    state = browser.execute_script(
        "const v=document.querySelector('video'); return new Promise(done => {"
        "const check=()=>{ if (v.error) done(['error', v.error.code]); else if (v.readyState >= 2) done(['ok', v.readyState]);"
        " else setTimeout(check, 100); }; v.load(); check(); })")
    assert state[0] == "ok" and state[1] >= 2, state
    rows = lambda: [r.find_element("css selector", "td").text  # noqa: E731
                    for r in browser.find_elements("css selector", "table.sortable tbody tr")]
    assert rows()
    assert not _broken_images(browser)

    # the wide table sorts by any column
    _open(browser, tmp_path / "site" / "all.html")
    ids = lambda: [r.get_attribute("id") for r in browser.find_elements("css selector", "#board tbody tr")]  # noqa: E731
    header = [h for h in browser.find_elements("css selector", "#board th") if h.text == "attack"][0]
    header.click()
    ascending = ids()
    header.click()
    descending = ids()
    assert len(ascending) == 4 and ascending == list(reversed(descending)) and ascending != descending
    browser.save_screenshot(str(tmp_path / "entry.png"))
    assert np.isfinite(entry["scenarios"]["left"]["metrics"]["action_error"]["mean"])
