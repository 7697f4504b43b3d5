"""index.html in a real headless browser: it loads without errors, sorting a column reorders
the rows, and the figures load. Needs Debian's chromium and chromium-driver (``.ci/run``
installs them) and selenium; skipped where they are missing."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from test_leaderboard import make_entry

from roadside.leaderboard.entries import write_entry
from roadside.leaderboard.build import build

webdriver = pytest.importorskip("selenium.webdriver")


def _browser():
    chromium = shutil.which("chromium")
    driver = shutil.which("chromedriver")
    if not chromium or not driver:
        pytest.skip("chromium / chromedriver not installed")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=opts)


def test_html_page_loads_sorts_and_shows_figures(tmp_path):
    import cv2

    entries = tmp_path / "entries"
    ids = []
    for attack, td in [("targeted", [5.0, 6.0]), ("targeted-eot", [2.0, 3.0]), ("untargeted", [9.0, 9.0])]:
        e = make_entry(attack, attack != "untargeted", td, [0.1, 0.2])
        write_entry(e, entries)
        ids.append(e["id"])
    fig_dir = tmp_path / "figures" / ids[0]
    fig_dir.mkdir(parents=True)
    cv2.imwrite(str(fig_dir / "straight-texture.png"), np.full((40, 40, 3), 128, np.uint8))
    build(entries, tmp_path, figures={ids[0]: [("straight texture", f"figures/{ids[0]}/straight-texture.png")]})
    browser = _browser()
    try:
        browser.get((tmp_path / "index.html").as_uri())
        severe = [m for m in browser.get_log("browser") if m["level"] == "SEVERE"]
        assert not severe, severe
        rows = lambda: [r.get_attribute("id") for r in browser.find_elements("css selector", "#board tbody tr")]  # noqa: E731
        before = rows()
        assert len(before) == 3
        td_header = [h for h in browser.find_elements("css selector", "#board th") if h.text.startswith("straight TD")][0]
        td_header.click()
        ascending = rows()
        td_header.click()
        descending = rows()
        assert ascending == list(reversed(descending)) and ascending != descending
        assert ascending[0] == ids[1]  # targeted-eot: nearest the target
        img = browser.find_element("css selector", "img")
        assert browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", img)
        browser.save_screenshot(str(tmp_path / "leaderboard.png"))
    finally:
        browser.quit()
