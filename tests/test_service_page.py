"""The results page in a real browser: Debian's chromium, headless, driven by selenium through
chromium-driver (both installed by .ci/run). It uploads the paper case, submits `check`, waits
for the result and reads the constraint table off the rendered page."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as ec
from selenium.webdriver.support.ui import Select, WebDriverWait
from service_helpers import PAPER, Server, assert_nothing_left

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"


@pytest.fixture
def browser():
    missing = [p for p in (CHROMIUM, DRIVER) if not shutil.which(p)]
    assert not missing, f"{missing} missing: `apt-get install -y chromium chromium-driver` " \
        "(.ci/run does)"
    opts = Options()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
                "--window-size=1280,1800"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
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
