"""Debian's headless Chromium for page tests: a driver that keeps the console log, and
what a loaded page reports (console errors, the requests it made)."""

import os
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import urlsplit

import pytest

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
ARTIFACTS = Path(os.environ.get("BONDCAL_TEST_ARTIFACTS",
                                Path(__file__).resolve().parents[2] / "test-artifacts"))


def browser_or_skip() -> None:
    """Skip without Chromium and its driver, or fail where BONDCAL_REQUIRE_BROWSER is set."""
    if os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER):
        return
    message = "Debian chromium and chromium-driver are not installed"
    if os.environ.get("BONDCAL_REQUIRE_BROWSER"):
        pytest.fail(message)
    pytest.skip(message)


@contextmanager
def chromium(profile: Path, width: int = 1200, height: int = 900,
             downloads: Path | None = None):
    """A headless Chromium driver with a fresh profile, its console log kept, files it
    downloads saved in ``downloads``; quit after."""
    browser_or_skip()
    from selenium import webdriver

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", f"--window-size={width},{height}",
                 f"--user-data-dir={profile}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    if downloads is not None:
        options.add_experimental_option("prefs", {
            "download.default_directory": str(downloads),
            "download.prompt_for_download": False})
    driver = webdriver.Chrome(service=webdriver.ChromeService(executable_path=CHROMEDRIVER),
                              options=options)
    if downloads is not None:
        driver.execute_cdp_cmd("Page.setDownloadBehavior",
                               {"behavior": "allow", "downloadPath": str(downloads)})
    try:
        yield driver
    finally:
        driver.quit()


def console_errors(driver) -> list[dict]:
    """The console's errors since the last call (the log is drained by reading it)."""
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def requested_urls(driver) -> list[str]:
    """The page's own URL and every resource it loaded."""
    return driver.execute_script(
        "return [document.URL, ...performance.getEntriesByType('resource').map(e => e.name)]")


def screenshot(driver, name: str) -> Path:
    """Save the window as ``test-artifacts/<name>.png`` (BONDCAL_TEST_ARTIFACTS elsewhere)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    driver.save_screenshot(str(path))
    return path


def on_host(urls: list[str], base: str) -> list[str]:
    """The URLs that leave the server's host (data: URLs stay)."""
    host = urlsplit(base).netloc
    return [u for u in urls if not u.startswith("data:") and urlsplit(u).netloc != host]


def wait_for_figures(driver, timeout_s: float = 60) -> int:
    """Wait until plotly.js has drawn every figure of the page; their number."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, timeout_s).until(lambda d: d.execute_script(
        "return [...document.querySelectorAll('.plot')]"
        ".every(p => p.classList.contains('js-plotly-plot'))"))
    return len(driver.find_elements("css selector", ".plot"))


def overflowing_tables(driver) -> list[str]:
    """The tables wider than the block that holds them: cut off or scrolled at the window's
    width (each by its id, else its first words)."""
    return driver.execute_script(
        "return [...document.querySelectorAll('table')]"
        ".filter(t => t.offsetParent !== null"
        " && t.getBoundingClientRect().width > t.parentElement.clientWidth + 1)"
        ".map(t => t.id || t.innerText.slice(0, 60))")


def figure_data(driver, anchor: str) -> dict:
    """The Plotly figure drawn in the figure element ``#<anchor>``: its data, as the server
    sent it."""
    return driver.execute_script(
        f"return JSON.parse(document.querySelector('#{anchor} .plot').dataset.figure)")
