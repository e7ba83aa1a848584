"""Screenshot of a campaign report for the README: ``python docs/make_screenshot.py REPORT.html
OUT.png [HEIGHT_PX [CAPTION]]`` (needs Debian's chromium and chromium-driver). With CAPTION
the page is first scrolled to the figure whose caption starts so; the PNG is saved with a
256-colour palette."""

import sys
import tempfile
from pathlib import Path

from PIL import Image
from selenium import webdriver

SCROLL_TO = """
const figure = [...document.querySelectorAll('figcaption')]
    .find(c => c.textContent.trim().startsWith(arguments[0]));
if (figure) { figure.parentElement.scrollIntoView(); window.scrollBy(0, -40); }
return Boolean(figure);
"""


def screenshot(report: Path, out: Path, height_px: int = 2400, caption: str = "") -> None:
    """Render ``report`` in headless Chromium and save ``height_px`` pixels of it, from the
    top or from the figure captioned ``caption``."""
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
            if caption and not driver.execute_script(SCROLL_TO, caption):
                raise SystemExit(f"no figure captioned {caption!r} in {report}")
            driver.save_screenshot(str(out))
        finally:
            driver.quit()
    Image.open(out).convert("RGB").quantize(256).save(out, optimize=True)


if __name__ == "__main__":
    screenshot(Path(sys.argv[1]), Path(sys.argv[2]),
               int(sys.argv[3]) if len(sys.argv) > 3 else 2400,
               sys.argv[4] if len(sys.argv) > 4 else "")
