"""Screenshot of a campaign report for the README: ``python docs/make_screenshot.py REPORT.html
OUT.png [HEIGHT_PX]`` (needs Debian's chromium and chromium-driver)."""

import sys
import tempfile
from pathlib import Path

from selenium import webdriver


def screenshot(report: Path, out: Path, height_px: int = 2400) -> None:
    """Render ``report`` in headless Chromium and save the top ``height_px`` pixels."""
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    with tempfile.TemporaryDirectory() as profile:
        for flag in ("--headless", "--no-sandbox", "--disable-gpu",
                     "--disable-background-networking", "--disable-component-update",
                     "--disable-sync", "--no-first-run", f"--window-size=1150,{height_px}",
                     f"--user-data-dir={profile}"):
            options.add_argument(flag)
        driver = webdriver.Chrome(
            service=webdriver.ChromeService(executable_path="/usr/bin/chromedriver"),
            options=options)
        try:
            driver.get(report.resolve().as_uri())
            driver.save_screenshot(str(out))
        finally:
            driver.quit()


if __name__ == "__main__":
    screenshot(Path(sys.argv[1]), Path(sys.argv[2]),
               int(sys.argv[3]) if len(sys.argv) > 3 else 2400)
