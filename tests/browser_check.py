#!/usr/bin/python3
"""Opens a page in headless Chromium (Debian's chromium and chromedriver, through Selenium) and
fails on what a person would see as broken: a console error, an image that did not load, a
blank page. Saves a screenshot of the whole page.

    browser_check.py PAGE.html --screenshot shot.png [--min-images N]

Exit 0 when the page is sound, 1 with one line per problem otherwise, 2 on bad usage.
"""
import argparse
import os
import shutil
import sys
import tempfile

from selenium import webdriver
from selenium.webdriver.chrome.service import Service


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page")
    ap.add_argument("--screenshot", required=True)
    ap.add_argument("--min-images", type=int, default=1)
    ap.add_argument("--width", type=int, default=1280)
    a = ap.parse_args()
    if not os.path.isfile(a.page):
        print(f"browser_check: error: {a.page!r} does not exist; write the page first", file=sys.stderr)
        return 2

    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    # As root, on a machine with no network: no sandbox, nothing fetched in the background.
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", f"--user-data-dir={profile}", f"--window-size={a.width},900"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    problems = []
    try:
        driver.get("file://" + os.path.abspath(a.page))
        driver.execute_script("return document.readyState")
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
        for src, complete, width in images:
            if not complete or not width:
                problems.append(f"image {src!r} did not load")
        if len(images) < a.min_images:
            problems.append(f"{len(images)} images, expected at least {a.min_images}")
        text = driver.execute_script("return document.body ? document.body.innerText.trim() : ''")
        if not text:
            problems.append("the page is blank (no text)")
        for entry in driver.get_log("browser"):
            if entry.get("level") == "SEVERE":
                problems.append("console: " + entry.get("message", ""))
        height = driver.execute_script("return Math.max(document.body.scrollHeight, 600)")
        driver.set_window_size(a.width, min(int(height) + 40, 16000))
        driver.save_screenshot(a.screenshot)
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
    # A page that renders as one flat colour is blank whatever its DOM says.
    from PIL import Image
    shot = Image.open(a.screenshot).convert("L")
    lo, hi = shot.getextrema()
    if hi - lo < 32:
        problems.append(f"the screenshot is one flat colour ({lo}..{hi})")
    for p in problems:
        print(f"browser_check: {a.page}: {p}", file=sys.stderr)
    print(f"browser_check: {a.page}: {len(images)} images, {len(text)} characters of text, "
          f"screenshot {a.screenshot} ({shot.width} x {shot.height})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
