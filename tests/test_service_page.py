"""The results page in a real browser: Debian's chromium, headless, driven by selenium through
chromium-driver (both installed by .ci/run; without them these tests skip with the reason).
It uploads the paper case, submits `check`, waits for the result and reads the constraint
table off the rendered page."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from service_helpers import PAPER, Server, assert_nothing_left

# Without a browser these tests skip, and say why in the summary (`-rs` in pyproject's
# addopts); .ci/run sets MOUNTOPT_REQUIRE_BROWSER=1, so there a missing browser is a failure.
INSTALL = ("Debian/Ubuntu: `apt-get install chromium chromium-driver` (.ci/run does), and "
           "selenium: `pip install '.[dev]'`")
REQUIRED = os.environ.get("MOUNTOPT_REQUIRE_BROWSER") == "1"


def _unavailable(reason: str):
    if REQUIRED:
        pytest.fail(f"{reason} (MOUNTOPT_REQUIRE_BROWSER=1): {INSTALL}")
    pytest.skip(f"{reason}: {INSTALL}")


try:
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as ec
    from selenium.webdriver.support.ui import Select, WebDriverWait
except ImportError:  # pragma: no cover - depends on the machine
    webdriver = None


def _find(*names: str) -> str | None:
    return next((path for name in names if (path := shutil.which(name))), None)


@pytest.fixture
def browser():
    if webdriver is None:
        _unavailable("selenium is not installed")
    chromium = _find("chromium", "chromium-browser", "google-chrome")
    driver_path = _find("chromedriver")
    if chromium is None or driver_path is None:
        missing = [n for n, p in (("chromium", chromium), ("chromedriver", driver_path))
                   if p is None]
        _unavailable(f"no headless browser for the results page ({', '.join(missing)} not on "
                     "PATH)")
    opts = Options()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
                "--window-size=1280,1800"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(driver_path), options=opts)
    driver.set_page_load_timeout(30)
    try:
        yield driver
    finally:
        driver.quit()


def test_page_submits_the_paper_case_and_shows_the_constraint_table(tmp_path, browser):
    server = Server(tmp_path / "data", workers=1)
    try:
        server.start()
        browser.get(server.url + "/")
        browser.find_element(By.ID, "file").send_keys(str(PAPER))  # an upload
        Select(browser.find_element(By.ID, "command")).select_by_visible_text("check")
        browser.find_element(By.ID, "submit").click()
        table = WebDriverWait(browser, 120).until(
            ec.presence_of_element_located((By.ID, "constraints")))
        assert browser.find_element(By.ID, "status").text == "succeeded"
        assert browser.find_element(By.ID, "exit-code").text == "1"
        rows = [[td.text for td in tr.find_elements(By.TAG_NAME, "td")]
                for tr in table.find_elements(By.TAG_NAME, "tr")[1:]]
        job_id = browser.current_url.rstrip("/").rsplit("/", 1)[1]
        with server.client() as http:
            payload = http.get(f"/v1/jobs/{job_id}/result").json()
        expected = payload["constraints"]
        assert len(rows) == len(expected) > 0
        for row, c in zip(rows, expected, strict=True):
            assert row[0] == c["name"]
            assert float(row[1]) == pytest.approx(c["value"], rel=1e-5)
            assert float(row[3]) == pytest.approx(c["margin"], rel=1e-5, abs=1e-9)
            assert row[5] == ("met" if c["satisfied"] else "violated")
        # the baseline misses a target: the page shows it
        assert any(r[5] == "violated" for r in rows)
        links = {a.text for a in browser.find_elements(By.CSS_SELECTOR, "#downloads a")}
        assert "result.json" in links and "check/check.json" in links
        shot = Path(os.environ.get("MOUNTOPT_PAGE_SCREENSHOT", tmp_path / "page.png"))
        browser.save_screenshot(str(shot))
        assert shot.stat().st_size > 10_000

        browser.get(server.url + "/")  # past jobs, with this one
        listed = browser.find_element(By.ID, "jobs").text
        assert job_id[:12] in listed and "succeeded" in listed
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
