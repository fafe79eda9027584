"""Debian's Chromium, headless, driven by Selenium through Debian's chromedriver.

Used by the viewer test and by ``docs/scripts/screenshots.py``. Nothing is
downloaded: the browser and the driver are the system packages
(``apt-get install -y chromium chromium-driver``), or the paths in
``VGT_CHROMIUM`` / ``VGT_CHROMEDRIVER``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

CHROMIUM = os.environ.get("VGT_CHROMIUM") or shutil.which("chromium")
CHROMEDRIVER = os.environ.get("VGT_CHROMEDRIVER") or shutil.which("chromedriver")

# headless WebGL through SwiftShader (no GPU); no network traffic of the browser's own
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--hide-scrollbars",
)


def missing() -> str | None:
    """Why the browser cannot run here, or None."""
    if not CHROMIUM or not CHROMEDRIVER:
        return "no chromium / chromedriver (apt-get install -y chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install '.[test]')"
    return None


@contextmanager
def chromium(width: int = 1200, height: int = 800) -> Iterator:
    """A Selenium Chrome driver on a fresh profile; quits the browser and deletes the profile."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="vgt-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def console_errors(driver) -> list[dict]:
    """Console errors and uncaught exceptions logged since the last call."""
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def requests(driver) -> list[tuple[str, str]]:
    """``(url, document url)`` of every request made since the last call (any tab)."""
    out = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            p = msg["params"]
            out.append((p["request"]["url"], p.get("documentURL", "")))
    return out
