"""The web pages of a case and of a sweep, opened in a real headless browser (Chromium through
Selenium): every image is decoded by the browser (naturalWidth > 0), the animation has many frames,
and every link resolves to a file. Skips, saying why, where no browser or driver is installed."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

pytestmark = pytest.mark.figures  # the pages' images are under test

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
#: a coarse mesh: the pages, not the figures, are under test
COARSE = ["--set", "mesh.convergence.enabled=false", "--set", "mesh.intervals=10"]  # ~3 s a case: the pages are under test


def _browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium is not installed (pip install -e '.[test]')")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    driver = shutil.which("chromedriver")
    if not chromium or not driver:
        pytest.skip("no headless browser: install Debian's chromium and chromium-driver (.ci/run does)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--allow-file-access-from-files"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(driver), options=opts)


def _check_page(browser, page: Path) -> dict:
    """Open ``page``; assert every image rendered and every link points to an existing file."""
    browser.get(page.as_uri())
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]);")
    assert images, f"{page}: no image"
    broken = [src for src, complete, width in images if not complete or width == 0]
    assert not broken, f"{page}: images the browser could not show: {broken}"
    links = browser.execute_script("return Array.from(document.links).map(a => a.href);")
    assert links, f"{page}: no link"
    missing = [h for h in links if urlparse(h).scheme != "file" or not Path(unquote(urlparse(h).path)).exists()]
    assert not missing, f"{page}: links that do not resolve: {missing}"
    return {"images": [s for s, _, _ in images], "links": links, "text": browser.find_element("tag name", "body").text}


def _solve(args: list[str], cwd: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "colloc_balance.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]  # 1: a verdict rejected, the files are written


@pytest.mark.slow(seconds=50)
def test_case_and_sweep_pages_in_a_browser(tmp_path):
    browser = _browser()
    try:
        _solve(["solve", str(PROBLEMS / "set1_com.yaml"), "--out", str(tmp_path / "case"), *COARSE], tmp_path)
        case = tmp_path / "case" / "set1_com"
        shown = _check_page(browser, case / "index.html")
        assert "motion.gif" in shown["images"] and "trajectories.png" in shown["images"]
        for word in ("Collocation", "Forward re-check", "Peaks", "CoM (cm)"):
            assert word in shown["text"]
        files = {Path(unquote(urlparse(h).path)).name for h in shown["links"]}
        assert {"summary.json", "trajectories.csv", "states.sto", "joint_angles.mot", "motion.gif"} <= files
        from PIL import Image

        with Image.open(case / "motion.gif") as gif:  # the whole 1.5 s at 25 frames per second
            assert gif.n_frames >= 30
        assert json.loads((case / "summary.json").read_text())["animation"]["written"] is True

        sweep = tmp_path / "two.yaml"
        sweep.write_text("format: colloc_balance.sweep/1\ncases:\n"
                         f"  - {{problem: {PROBLEMS / 'set1_trunk.yaml'}}}\n"
                         f"  - {{problem: {PROBLEMS / 'set2_cond4.yaml'}, warm_start: set1_trunk}}\n")
        _solve(["sweep", str(sweep), "--out", str(tmp_path / "sweep"), "--starts", "cold", *COARSE], tmp_path)
        _solve(["report", str(tmp_path / "sweep")], tmp_path)
        shown = _check_page(browser, tmp_path / "sweep" / "index.html")
        assert sum("/index.html" in h for h in shown["links"]) >= 2  # both case pages linked
        shown = _check_page(browser, tmp_path / "sweep" / "report" / "index.html")
        assert "set2_cond4" in shown["text"] and "set1_trunk" in shown["text"]
        for case_link in [h for h in shown["links"] if h.endswith("/index.html")]:
            _check_page(browser, Path(unquote(urlparse(case_link).path)))
    finally:
        browser.quit()
