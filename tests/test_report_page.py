"""The report page in a real browser: Debian's chromium driven through chromium-driver
by Selenium (nothing downloads a browser). A tiny report is opened from ``file://``.

Without chromium the tests skip and say how to install it; under ``CI=true`` they fail.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from mi_local import cli, metrics
from mi_local.study import viewer

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
INSTALL = "sudo apt-get install chromium chromium-driver (and pip install selenium)"


def _browser_missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed"
    for path in (CHROMIUM, DRIVER):
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            return f"{path} not found"
    return None


@pytest.fixture(scope="module")
def browser():
    missing = _browser_missing()
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but {missing}: {INSTALL}")
        pytest.skip(f"{missing}; to run the browser tests: {INSTALL}")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM  # the system browser; Selenium Manager is never asked
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000", "--force-device-scale-factor=1"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()


#: the synthetic pair written over one viewer's data: known floats, A != B
def _synthetic(shape) -> tuple[np.ndarray, np.ndarray]:
    h, w = shape[:2]
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    emp = np.stack([0.0137 * x + 0.003 * y, 0.5 + 0.011 * y, 1.7 - 0.0123 * x], -1)
    ref = np.stack([0.29 - 0.001 * x, 0.021 * y, 0.0071 * (x + y)], -1)
    return emp.astype(np.float32), ref.astype(np.float32)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A tiny report of one experiment, one viewer's data replaced by known floats."""
    root = tmp_path_factory.mktemp("page")
    out = root / "out"
    log = io.StringIO()  # not a terminal, as a CI log: no progress bar
    with contextlib.redirect_stderr(log):
        rc = cli.main(["report", "--budget", "tiny", "--only", "lambert_vs_diffuse",
                       "glossy_refraction", "--out", str(out), "--cache", str(root / "cache")])
    assert rc == 0
    (root / "progress.log").write_text(log.getvalue())
    results = json.loads((out / "results.json").read_text())
    images = [im for e in results["experiments"] for g in e["groups"] for im in g["images"]]
    target = next(im for im in images if im["key"].startswith("glossy_refraction"))
    emp, ref = _synthetic(target["shape"])
    viewer.write_data(out, target["key"], {"converged": (emp, ref), "equal_time": (ref, emp)},
                      {"emp": "synthetic A", "ref": "synthetic B"})
    return out, results, target["key"], emp, ref


def _pixels(driver, el) -> str:
    return driver.execute_script("return arguments[0].toDataURL('image/png')", el)


def _viewer(driver, key):
    from selenium.webdriver.common.by import By

    el = driver.find_element(By.CSS_SELECTOR, f"[data-key='{key}']")
    driver.execute_script("arguments[0].closest('details').open = true;"
                          "arguments[0].scrollIntoView({block: 'center'});", el)
    time.sleep(0.2)
    return el, el.find_elements(By.CSS_SELECTOR, "canvas.panel-canvas")


def _open(driver, out: Path) -> None:
    driver.get((out / "report.html").resolve().as_uri())
    deadline = time.time() + 60
    while time.time() < deadline:
        left = driver.execute_script(
            "return [...document.querySelectorAll('[data-viewer]')]"
            ".filter(v => !v.dataset.ready && !v.dataset.error).length")
        if left == 0:
            return
        time.sleep(0.2)
    raise AssertionError("viewers did not finish starting within 60 s")


def test_every_viewer_starts_without_errors_or_requests(browser, page):
    out, results, *_ = page
    _open(browser, out)
    viewers = browser.execute_script(
        "return [...document.querySelectorAll('[data-viewer]')].map(v => ["
        "v.dataset.key, v.dataset.ready || '', v.dataset.error || '', v.tabIndex,"
        "v.dataset.viewer,"
        "v.querySelectorAll('canvas').length, "
        "!!v.querySelector('input[type=range][data-exposure]')])")
    expected = [im["key"] for e in results["experiments"] for g in e["groups"]
                for im in g["images"]]
    assert [v[0] for v in viewers] == expected and len(expected) >= 2
    names = [p["name"] for e in results["experiments"] for g in e["groups"] for p in g["pairs"]]
    assert [v[4] for v in viewers] == names  # data-viewer: the pair's name (the contract)
    for key, ready, error, tabindex, _, canvases, exposure in viewers:
        assert ready == "1" and not error, (key, error)
        assert tabindex >= 0 and canvases >= 3 and exposure, key
    severe = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not severe, severe
    # nothing leaves the folder: every resource the page loaded, and every request sent
    entries = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)")
    sent = [json.loads(e["message"])["message"] for e in browser.get_log("performance")]
    urls = entries + [m["params"]["request"]["url"] for m in sent
                      if m["method"] == "Network.requestWillBeSent"]
    assert any(u.endswith("viewer.js") for u in urls)
    bad = [u for u in urls if not u.startswith(("file:", "data:", "blob:"))]
    assert not bad, bad


def test_flip_exposure_zoom_and_readout(browser, page):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    out, _, key, emp, ref = page
    _open(browser, out)
    el, canvases = _viewer(browser, key)
    a, b, err = canvases

    # the readout shows the source floats (to half precision) of the pixel under the cursor
    w = a.size["width"]
    h, wi = emp.shape[:2]
    for fx, fy in ((0.3, 0.7), (-0.41, -0.2)):
        ActionChains(browser).move_to_element_with_offset(a, int(fx * w / 2),
                                                          int(fy * w / 2)).perform()
        ro = el.find_element(By.CSS_SELECTOR, ".readout")
        x, y = int(ro.get_attribute("data-x")), int(ro.get_attribute("data-y"))
        assert abs(x - (0.5 + fx / 2) * wi) <= 1.01 and abs(y - (0.5 + fy / 2) * h) <= 1.01
        shown = {r: [float(v) for v in ro.find_element(
            By.CSS_SELECTOR, f"[data-value='{r}']").text.split()] for r in ("emp", "ref")}
        for role, image in (("emp", emp), ("ref", ref)):
            np.testing.assert_allclose(shown[role], image[y, x].astype(np.float16), rtol=2e-4,
                                       atol=1e-7, err_msg=role)
        relmse = np.mean((emp[y, x] - ref[y, x]) ** 2 / (ref[y, x] + 0.01) ** 2)
        shown_err = float(ro.find_element(By.CSS_SELECTOR, "[data-value='err']").text)
        assert shown_err == pytest.approx(relmse, rel=5e-3)

    # f flips A and B while the viewer has focus
    before = [_pixels(browser, c) for c in canvases]
    browser.execute_script("arguments[0].focus()", el)
    ActionChains(browser).send_keys("f").perform()
    after = [_pixels(browser, c) for c in canvases]
    assert after[0] != before[0] and after[1] != before[1] and after[2] == before[2]
    assert (a.get_attribute("data-role"), b.get_attribute("data-role")) == ("ref", "emp")
    assert after[0] == before[1]  # the flip shows B exactly where A was
    ActionChains(browser).send_keys("f").perform()
    assert _pixels(browser, a) == before[0]
    # hovering B's button shows B in panel A until the pointer leaves it
    ActionChains(browser).move_to_element(el.find_element(
        By.CSS_SELECTOR, "[data-show='ref']")).perform()
    assert a.get_attribute("data-role") == "ref" and _pixels(browser, a) == before[1]
    ActionChains(browser).move_to_element(el.find_element(By.CSS_SELECTOR, ".vname")).perform()
    assert a.get_attribute("data-role") == "emp" and _pixels(browser, a) == before[0]

    # the exposure slider acts on the images, not on the error
    exposure = el.find_element(By.CSS_SELECTOR, "input[type=range][data-exposure]")
    exposure.send_keys(Keys.ARROW_LEFT * 15)
    assert float(exposure.get_attribute("value")) == pytest.approx(-1.5)
    exposed = [_pixels(browser, c) for c in canvases]
    assert exposed[0] != before[0] and exposed[1] != before[1] and exposed[2] == before[2]

    # the error metric recolours the error panel only; a channel view changes the images
    from selenium.webdriver.support.select import Select

    for metric in ("abs", "signed", "flip", "relmse"):
        Select(el.find_element(By.CSS_SELECTOR, "select[data-metric]")).select_by_value(metric)
        now = [_pixels(browser, c) for c in canvases]
        assert now[:2] == exposed[:2] and (now[2] != exposed[2]) == (metric != "relmse"), metric
    Select(el.find_element(By.CSS_SELECTOR, "select[data-channel]")).select_by_value("0")
    red = [_pixels(browser, c) for c in canvases]
    assert red[0] != exposed[0] and red[1] != exposed[1] and red[2] != exposed[2]
    Select(el.find_element(By.CSS_SELECTOR, "select[data-channel]")).select_by_value("-1")
    assert [_pixels(browser, c) for c in canvases] == exposed

    # zooming one panel zooms the others
    ActionChains(browser).scroll_from_origin(ScrollOrigin.from_element(a), 0, -400).perform()
    time.sleep(0.2)
    zooms = [float(c.get_attribute("data-zoom")) for c in canvases]
    assert zooms[0] > 1.5 and zooms[0] == zooms[1] == zooms[2]
    zoomed = [_pixels(browser, c) for c in canvases]
    assert zoomed[1] != exposed[1] and zoomed[2] != exposed[2]

    # the equal-time pair is the same viewer's other set
    browser.execute_script("arguments[0].focus()", el)
    ActionChains(browser).send_keys("0").send_keys("t").perform()
    assert el.find_element(By.CSS_SELECTOR, "select[data-set]").get_attribute(
        "value") == "equal_time"
    ActionChains(browser).move_to_element_with_offset(a, 0, 0).perform()
    ro = el.find_element(By.CSS_SELECTOR, ".readout")
    x, y = int(ro.get_attribute("data-x")), int(ro.get_attribute("data-y"))
    shown = [float(v) for v in ro.find_element(By.CSS_SELECTOR, "[data-value='emp']").text.split()]
    np.testing.assert_allclose(shown, ref[y, x].astype(np.float16), rtol=2e-4, atol=1e-7)

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report_page_viewer.png"
    assert browser.save_screenshot(str(shot))
    print(f"screenshot: {shot}")
    shutil.copyfile(out / "report.html", ARTIFACTS / "report_page.html")


# ---------------------------------------------------------------- without a browser


def test_progress_off_a_terminal_is_one_line_per_experiment(page):
    log = (page[0].parent / "progress.log").read_text()
    assert "\r" not in log
    lines = [line for line in log.splitlines() if line.startswith("[")]
    assert [line.split(":")[0] for line in lines] == ["[1/2] lambert_vs_diffuse",
                                                      "[2/2] glossy_refraction"]


def test_page_shows_no_literal_markup_and_every_table_as_csv(page):
    import csv
    from html.parser import HTMLParser

    out, results, *_ = page
    text = (out / "report.html").read_text()
    assert "``" not in text and "<code>" in text
    assert all(e["description"] for e in results["experiments"])
    tables, links = [], []

    class Tables(HTMLParser):
        in_th = False

        def handle_starttag(self, tag, attrs):
            if tag == "table":
                tables.append([])
            elif tag == "th":
                tables[-1].append("")
                self.in_th = True
            elif tag == "a" and dict(attrs).get("href", "").startswith("tables/"):
                links.append(dict(attrs)["href"])

        def handle_endtag(self, tag):
            self.in_th = self.in_th and tag != "th"

        def handle_data(self, data):
            if self.in_th:
                tables[-1][-1] += data

    Tables().feed(text)
    assert len(tables) == len(links) >= 4
    for head, link in zip(tables, links, strict=True):
        with open(out / link, newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0] == head and len(rows) >= 2, link


def test_answers_come_first(page):
    out, results, *_ = page
    text = (out / "report.html").read_text()
    first = text.index("class='answers'")
    assert first < text.index("<h2 id='lambert_vs_diffuse'>")
    assert first < text.index("data-viewer") and first < text.index("<table")
    # a section's own question and answer (the findings module's) replace the fallbacks
    from mi_local.study import page as page_module
    from mi_local.study.findings import finding

    sec = {**results["experiments"][0], "question": "Q: same pixels?", "answer": "A: yes, 0."}
    html = page_module.Page(finding).section(sec)
    assert html.index("Q: same pixels?") < html.index("A: yes, 0.") < html.index("<details")
    # the card at the top carries the answer's first sentence, the section all of it
    sec["answer"] = "No: 0.5 [0.4, 0.6]. The classic lobe differs at 3 of 3 (p = 10)."
    cards = page_module.Page(finding).answer(sec, short=True)[1]
    assert cards == "No: 0.5 [0.4, 0.6]."
    assert "differs at 3 of 3" in page_module.Page(finding).section(sec)


def test_relayout_redraws_every_plot_from_results_json(page, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(page[0], out)
    results = json.loads((out / "results.json").read_text())
    plots = [f["path"] for e in results["experiments"]
             for part in (e["groups"], e["brdf"]) for x in part for f in x["figures"]]
    plots += [f["path"] for e in results["experiments"] if "mapping" in e
              for f in e["mapping"]["figures"]]
    assert len(plots) >= 5
    for path in plots:
        (out / path).unlink()
    assert cli.main(["report", "--relayout", "--out", str(out), "--figure-format",
                     "png,svg,pdf"]) == 0
    again = json.loads((out / "results.json").read_text())
    for e in again["experiments"]:
        for part in (e["groups"], e["brdf"], [e.get("mapping", {"figures": []})]):
            for fig in (f for x in part for f in x["figures"]):
                assert (out / fig["path"]).read_bytes()[:4] == b"\x89PNG"
                assert set(fig["formats"]) == {"svg", "pdf"}
                assert (out / fig["formats"]["svg"]).read_text().lstrip().startswith("<?xml")
                assert (out / fig["formats"]["pdf"]).read_bytes()[:5] == b"%PDF-"
    assert cli.main(["report", "--relayout", "--out", str(out), "--figure-format", "gif"]) == 2


def test_a_constant_albedo_is_drawn_as_a_constant():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mi_local.study.figures import plot_albedo

    theta = list(range(0, 90, 5))
    value = float(np.float32(0.38333334))
    wobble = [value + (1e-10 if i % 2 else 0.0) for i in range(len(theta))]  # float rounding
    fig, ax = plt.subplots()
    plot_albedo(ax, {"label": "lambert", "theta": theta, "empirical": wobble,
                     "empirical_se": [0.0] * len(theta), "reference": [0.5 - 0.002 * t
                                                                     for t in theta],
                     "reference_se": [0.001] * len(theta)})
    fig.canvas.draw()
    assert ax.yaxis.get_offset_text().get_text() == ""  # no "1e-10+3.83e-1"
    lo, hi = ax.get_ylim()
    assert lo == 0 and hi > 0.5
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["empirical (constant 0.3833)", "physical"]
    plt.close(fig)


def test_viewer_data_round_trips_to_half_precision(tmp_path):
    rng = np.random.default_rng(1)
    image = (rng.random((5, 7, 3)) * 3).astype(np.float32)
    image[0, 0] = [np.nan, np.inf, 1e6]  # non-finite kept, too large clipped to the half max
    entry = viewer.encode(image)
    back = viewer.decode(entry)
    want = np.where(np.isfinite(image), np.clip(image, -65504, 65504), image)
    np.testing.assert_array_equal(back, want.astype(np.float16).astype(np.float32))
    finite = image[1:]
    rel = viewer.write_data(tmp_path, "k", {"converged": (finite, finite * 0.5)},
                            {"emp": "a", "ref": "b"})
    data = viewer.read_data(tmp_path / rel)
    assert set(data["sets"]["converged"]) == {"emp", "ref", "flip"}
    np.testing.assert_array_equal(viewer.decode(data["sets"]["converged"]["ref"]),
                                  (finite * 0.5).astype(np.float16).astype(np.float32))
    _, fmap = metrics.flip(finite, finite * 0.5)
    np.testing.assert_array_equal(viewer.decode(data["sets"]["converged"]["flip"]),
                                  fmap.astype(np.float16).astype(np.float32))
