"""Debian's chromium driven through chromium-driver by Selenium, for the page tests
(nothing downloads a browser). Without chromium the tests skip and say how to install
it; under ``CI=true`` they fail."""

from __future__ import annotations

import os
import time

import pytest

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
INSTALL = "sudo apt-get install chromium chromium-driver (and pip install selenium)"


def missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed"
    for path in (CHROMIUM, DRIVER):
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            return f"{path} not found"
    return None


def chrome(size: str = "1400,1000"):
    """A headless chromium, or a skip (a failure under CI=true) where there is none."""
    why = missing()
    if why:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but {why}: {INSTALL}")
        pytest.skip(f"{why}; to run the browser tests: {INSTALL}")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM  # the system browser; Selenium Manager is never asked
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={size}", "--force-device-scale-factor=1"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def pixels(driver, el) -> str:
    return driver.execute_script("return arguments[0].toDataURL('image/png')", el)


def show(driver, el, timeout: float = 30) -> None:
    """Open the viewer's <details>, scroll it into view and wait until it has started
    (a viewer decodes when it is first shown)."""
    driver.execute_script("const d = arguments[0].closest('details'); if (d) d.open = true;"
                          "arguments[0].scrollIntoView({block: 'center'});", el)
    deadline = time.time() + timeout
    while time.time() < deadline:
        state = driver.execute_script("return [arguments[0].dataset.ready || '',"
                                      "arguments[0].dataset.error || '']", el)
        if state[0] or state[1]:
            assert state == ["1", ""], state
            time.sleep(0.1)
            return
        time.sleep(0.05)
    raise AssertionError(f"viewer {el.get_attribute('data-key')} did not start in {timeout} s")


def flips_and_exposes(driver, el) -> None:
    """The contract's core, on any viewer: f flips A and B (the error stays), the
    exposure slider changes both images and not the error."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    show(driver, el)
    canvases = el.find_elements(By.CSS_SELECTOR, "canvas.panel-canvas")
    before = [pixels(driver, c) for c in canvases]
    driver.execute_script("arguments[0].focus()", el)
    ActionChains(driver).send_keys("f").perform()
    after = [pixels(driver, c) for c in canvases]
    assert after[0] == before[1] and after[1] == before[0] and after[2] == before[2]
    ActionChains(driver).send_keys("f").perform()
    assert pixels(driver, canvases[0]) == before[0]
    exposure = el.find_element(By.CSS_SELECTOR, "input[type=range][data-exposure]")
    exposure.send_keys(Keys.ARROW_LEFT * 10)
    exposed = [pixels(driver, c) for c in canvases]
    assert exposed[0] != before[0] and exposed[1] != before[1] and exposed[2] == before[2]
