"""Tests of the interactive index and reports (twitchfit.results.report: javascript, interactive,
across, plotly_figures) and of the CSV files behind their figures, with the pages opened in a real
browser.

One results folder is made for the module: the paper's twitch from its times (a short, unconverged
chain: the pages, not the posterior, are under test), a copy of it under another name (a second fit
of the same data, for the comparison view) and the shipped synthetic trace. The matplotlib figures
of the result folders are replaced by blank ones (they are tested in test_report.py and take most of
a fit's time); everything the interactive pages show is computed as usual.

The numbers are checked against independent references: the twitch of predictive.csv against a
tight-tolerance scipy ODE solution of the cascade at the least-squares parameters, draws.csv against
posterior.nc read with xarray, fits.csv against summary.json. The browser tests drive the packaged
Chromium through Selenium and the packaged chromedriver from file:// URLs, with a log of every
request the page makes (none may leave file:// and data:); they are skipped, saying why, where no
browser is installed.
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

from twitchfit.cli import main

ROOT = Path(__file__).parents[1]
#: The browser and its driver, from Debian's packages chromium and chromium-driver (or None).
CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")
#: How long a page may take to draw its figures, s (a loaded 2-core machine).
DRAW_TIMEOUT = 60.0

def _short_spec(source: Path, folder: Path) -> Path:
    """``source`` with a short chain (the pages, not the posterior, are under test)."""
    text = source.read_text(encoding="utf-8")
    for old, new in (("nwalkers = 32", "nwalkers = 16"), ("n_starts = 8", "n_starts = 2"),
                     ("../data/", f"{(ROOT / 'data').as_posix()}/")):
        text = text.replace(old, new)
    lines = [("max_steps = 400" if line.startswith("max_steps") else
              "check_every = 200" if line.startswith("check_every") else line)
             for line in text.splitlines()]
    path = folder / source.name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from matplotlib.figure import Figure

    import twitchfit.plots as plots
    import twitchfit.results.report.figures as report_figures
    from twitchfit.fit.pipeline import run_fit
    from twitchfit.results.folder import write_result
    from twitchfit.results.report import write_reports_and_index

    def blank(*args, **kwargs):
        return Figure(figsize=(1, 1))

    blank_png = report_figures.figure_png(Figure(figsize=(0.2, 0.2)))

    def tiny_png(figure):
        return blank_png

    specs = tmp_path_factory.mktemp("specs")
    root = tmp_path_factory.mktemp("interactive") / "results"
    saved = {name: getattr(plots, name) for name in (
        "fit_figure", "corner_figure", "chains_figure", "residuals_figure")}
    drawn = report_figures.figure_png
    try:
        for name in saved:
            setattr(plots, name, blank)
        report_figures.figure_png = tiny_png
        for spec in ("frog_tibialis_10C.toml", "frog_tibialis_10C_trace.toml"):
            write_result(run_fit(_short_spec(ROOT / "fits" / spec, specs), progress=False), root)
        again = shutil.copytree(root / "frog_tibialis_10C", root / "frog_tibialis_10C_again")
        summary = json.loads((again / "summary.json").read_text(encoding="utf-8"))
        summary["name"] = again.name
        summary["title"] = "The same twitch times, a second fit"
        (again / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
        write_reports_and_index(root)
        # twitchfit report FIT --inline-js --out mail/frog.html: one file, in a folder of its own
        mail = root.parent / "mail"
        mail.mkdir()
        assert main(["report", str(root / "frog_tibialis_10C"), "--inline-js", "--out",
                     str(mail / "frog.html")]) == 0
    finally:
        for name, function in saved.items():
            setattr(plots, name, function)
        report_figures.figure_png = drawn
    return root


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text(encoding="utf-8"))


# -- the files beside the pages --------------------------------------------------------------------

@pytest.mark.slow
def test_plotly_js_is_written_once_beside_the_results(results):
    from importlib import resources

    from twitchfit.results.report import write_reports_and_index

    asset = results / "assets" / "plotly.min.js"
    shipped = (resources.files("plotly") / "package_data" / "plotly.min.js").read_bytes()
    assert asset.read_bytes() == shipped
    before = asset.stat()
    for folder in ("frog_tibialis_10C", "frog_tibialis_10C_trace"):
        page = (results / folder / "report.html").read_text(encoding="utf-8")
        assert '<script src="../assets/plotly.min.js"></script>' in page
        assert len(page.encode("utf-8")) < len(shipped) / 2  # no copy of plotly.js inside
    index = (results / "index.html").read_text(encoding="utf-8")
    assert '<script src="assets/plotly.min.js"></script>' in index
    write_reports_and_index(results)  # all current: the asset is neither rewritten nor copied
    after = asset.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert not [path for path in (results / "assets").iterdir() if path.name != "plotly.min.js"]


@pytest.fixture(scope="module")
def inline_page(results):
    """The page of ``twitchfit report FIT --inline-js --out mail/frog.html`` (made by
    ``results``)."""
    return results.parent / "mail" / "frog.html"


@pytest.mark.slow
def test_inline_js_makes_one_file_to_email(results, inline_page):
    text = inline_page.read_text(encoding="utf-8")
    shipped = (results / "assets" / "plotly.min.js").read_text(encoding="utf-8")
    assert "<script src=" not in text and shipped[:2000] in text and shipped[-2000:] in text
    assert sorted(path.name for path in inline_page.parent.iterdir()) == ["frog.html"]


@pytest.mark.slow
def test_draws_csv_holds_every_posterior_draw(results):
    import pandas as pd
    import xarray as xr

    folder = results / "frog_tibialis_10C"
    table = pd.read_csv(folder / "draws.csv")
    summary = _summary(folder)
    names = list(summary["posterior"]["parameters"]) + list(summary["posterior"]["derived"])
    assert list(table.columns) == ["draw"] + names
    with xr.open_dataset(folder / "posterior.nc", engine="h5netcdf", group="posterior") as data:
        for name in names:
            expected = np.asarray(data[name].values, dtype=float).ravel()
            np.testing.assert_array_equal(table[name].to_numpy(), expected)  # repr round-trips
    assert np.array_equal(table["draw"], np.arange(len(table)))
    report = (folder / "report.html").read_text(encoding="utf-8")
    assert 'href="draws.csv" download' in report and 'href="predictive.csv" download' in report


def _cascade_force(time, k1, k2, k3, amplitude, onset=0.0):
    """F(t) of P' = -k1 P, C' = P - k2 C, F' = amplitude C - k3 F (P(0) = 1) by scipy's DOP853 at
    rtol 1e-12, zero before the onset."""
    from scipy.integrate import solve_ivp

    def rates(_, state):
        p, c, f = state
        return [-k1 * p, p - k2 * c, amplitude * c - k3 * f]

    shifted = np.asarray(time, dtype=float) - onset
    after = shifted >= 0
    solution = solve_ivp(rates, (0.0, float(shifted.max())), [1.0, 0.0, 0.0], method="DOP853",
                         t_eval=shifted[after], rtol=1e-12, atol=1e-16)
    force = np.zeros_like(shifted)
    force[after] = solution.y[2]
    return force


@pytest.mark.slow
@pytest.mark.parametrize("name", ["frog_tibialis_10C", "frog_tibialis_10C_trace"])
def test_predictive_csv_least_squares_twitch_matches_an_ode_solution(results, name):
    import pandas as pd

    folder = results / name
    summary = _summary(folder)
    table = pd.read_csv(folder / "predictive.csv")
    least = {key: entry["value"] for key, entry in summary["least_squares"]["parameters"].items()}
    fixed = {key: entry["value"] for key, entry in summary["parameters"].items()}
    value = {**fixed, **least}
    expected = _cascade_force(table["time_ms"], value["k1"], value["k2"], value["k3"],
                              value["amplitude"], value.get("onset", 0.0))
    expected = expected * value.get("scale", 1.0) + value.get("baseline", 0.0)
    if name.endswith("trace"):
        assert set(table["panel"]) == {"targets[0]"}
    else:
        assert set(table["panel"]) == {"features"}
    peak = expected.max()
    np.testing.assert_allclose(table["least_squares"], expected, rtol=0, atol=1e-9 * peak)
    band = table[["q05", "median", "q95"]].to_numpy()
    assert np.all(band[:, 0] <= band[:, 1]) and np.all(band[:, 1] <= band[:, 2])
    if name.endswith("trace"):
        import xarray as xr

        with xr.open_dataset(folder / "posterior.nc", engine="h5netcdf",
                             group="observed_data") as observed:
            (variable,) = observed.data_vars
            np.testing.assert_array_equal(table["data"], observed[variable].values)
            np.testing.assert_array_equal(table["time_ms"], observed[variable]["time_ms"].values)
        np.testing.assert_array_equal(table["residual"], table["data"] - table["least_squares"])


@pytest.mark.slow
def test_fits_csv_is_the_summaries(results):
    import pandas as pd

    table = pd.read_csv(results / "fits.csv").set_index("name")
    assert sorted(table.index) == ["frog_tibialis_10C", "frog_tibialis_10C_again",
                                   "frog_tibialis_10C_trace"]
    for name in table.index:
        summary = _summary(results / name)
        row = table.loc[name]
        assert row["model"] == summary["model"] and row["status"] == summary["status"]
        assert row["temperature_c"] == summary["condition"]["temperature_c"]
        for quantity in ("t_c", "t_half"):
            stats = summary["posterior"]["derived"][quantity]
            assert row[quantity] == stats["median"]
            assert (row[f"{quantity}_q05"], row[f"{quantity}_q95"]) == (stats["q05"], stats["q95"])
        rates = [key for key, unit in summary["units"]["parameters"].items()
                 if unit == "1/ms" and summary["parameters"][key]["vary"]]
        assert rates  # the model's own names, read from the summary
        for rate in rates:
            assert row[f"{rate}_median"] == summary["posterior"]["parameters"][rate]["median"]
    assert table.loc["frog_tibialis_10C", "t_c_target"] == 36.2
    assert np.isnan(table.loc["frog_tibialis_10C_trace", "t_c_target"])
    # one data key for the two fits of the same twitch times, another for the trace
    assert table.loc["frog_tibialis_10C", "data"] == table.loc["frog_tibialis_10C_again", "data"]
    assert table.loc["frog_tibialis_10C", "data"] != table.loc["frog_tibialis_10C_trace", "data"]


@pytest.mark.slow
def test_index_figures_name_every_fit_and_link_its_report(results):
    import re

    index = (results / "index.html").read_text(encoding="utf-8")
    figures = {match[0]: json.loads(match[1].replace("<\\/", "</")) for match in re.findall(
        r'<script type="application/json" id="data-([^"]+)" class="figure-data">(.*?)</script>',
        index, flags=re.S)}
    assert {"fits-map", "temperature-t_c", "temperature-t_half"} <= set(figures)
    assert {"temperature-k1", "temperature-k2", "temperature-k3"} <= set(figures)
    comparison = [key for key in figures if key.startswith("comparison-")]
    assert len(comparison) == 1
    named = {data[0] for trace in figures["fits-map"]["data"] if trace.get("meta") == "fits"
             for data in trace["customdata"]}
    assert named == {"frog_tibialis_10C", "frog_tibialis_10C_again", "frog_tibialis_10C_trace"}
    for trace in figures["fits-map"]["data"]:
        for name, link in trace.get("customdata") or ():
            assert (results / link).is_file() and link == f"{name}/report.html"
    (plotted,) = figures[comparison[0]]["data"][:1]
    assert plotted["x"] == ["frog_tibialis_10C (biomimetic)",
                            "frog_tibialis_10C_again (biomimetic)"]


# -- in a browser ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed "
                                    "(pip install '.[test]')")
    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip("no browser: chromium and chromedriver are not on PATH "
                    "(apt-get install chromium chromium-driver)")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                     "--enable-unsafe-swiftshader", "--window-size=1280,1000",
                     "--disable-background-networking", "--no-first-run"):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(DRAW_TIMEOUT)
    yield driver
    driver.quit()


def _open(driver, path: Path) -> None:
    """Load ``path`` and wait until every figure is drawn; fail on a script error."""
    driver.get(path.as_uri())
    deadline = time.monotonic() + DRAW_TIMEOUT
    while time.monotonic() < deadline:
        state = driver.execute_script("return document.body.getAttribute('data-plots')")
        if state:
            break
        time.sleep(0.05)
    assert state == "drawn", f"{path.name}: figures not drawn ({state})"


def _problems(driver) -> tuple[list, list]:
    """Console errors and requests that left file:// and data: since the last call."""
    errors = [entry["message"] for entry in driver.get_log("browser")
              if entry["level"] == "SEVERE"]
    outside = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            url = message["params"]["request"]["url"]
            if urlparse(url).scheme not in ("file", "data", "blob"):
                outside.append(url)
    return errors, outside


def _column(driver, number: int) -> list[str]:
    return driver.execute_script(
        "var column = arguments[0];"
        "return Array.from(document.querySelectorAll('#fits-table tbody tr'))"
        ".filter(function (row) { return row.style.display !== 'none'; })"
        ".map(function (row) { return row.cells[column].innerText.trim(); });", number)


@pytest.mark.slow
def test_index_in_a_browser_sorts_filters_and_links_table_and_map(results, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    _open(browser, results / "index.html")
    assert _problems(browser) == ([], [])
    headers = browser.find_elements(By.CSS_SELECTOR, "#fits-table thead th")
    names = [header.text for header in headers]
    t_c_column = next(number for number, text in enumerate(names) if text.startswith("t_c"))
    headers[t_c_column].click()
    values = [float(text.split()[0]) for text in _column(browser, t_c_column)]
    assert values == sorted(values) and len(values) == 3
    headers[t_c_column].click()
    assert [float(text.split()[0]) for text in _column(browser, t_c_column)] == sorted(
        values, reverse=True)
    search = browser.find_element(By.ID, "fits-filter")
    search.send_keys("trace")
    assert [text.split()[0] for text in _column(browser, 0)] == ["frog_tibialis_10C_trace"]
    assert browser.find_element(By.ID, "fits-shown").text == "1 shown"
    search.clear()
    search.send_keys(" ")  # an input event with nothing to match: every row again
    assert len(_column(browser, 0)) == 3
    # a click on a row highlights it and its points on the map
    row = browser.find_element(By.CSS_SELECTOR, 'tr[data-fit="frog_tibialis_10C_again"] td.num')
    row.click()
    assert "highlighted" in browser.find_element(
        By.CSS_SELECTOR, 'tr[data-fit="frog_tibialis_10C_again"]').get_attribute("class")
    chosen = browser.execute_script(
        "var map = document.getElementById('plot-fits-map'); var out = [];"
        "map.data.forEach(function (trace) { if (trace.meta === 'fits') {"
        "  (trace.selectedpoints || []).forEach(function (i) {"
        "    out.push(trace.customdata[i][0]); }); } }); return out;")
    assert chosen and set(chosen) == {"frog_tibialis_10C_again"}
    # a click on a fit's point opens its report
    x, y, name = browser.execute_script(
        "var map = document.getElementById('plot-fits-map'); var layout = map._fullLayout;"
        "var trace = map.data.filter(function (t) { return t.name === 'fits: predicted'; })[0];"
        "var i = trace.customdata.map(function (d) { return d[0]; })"
        "  .indexOf('frog_tibialis_10C_trace');"
        "var box = map.querySelector('.nsewdrag').getBoundingClientRect();"
        "var mapBox = map.getBoundingClientRect();"
        "return [box.left - mapBox.left + layout.xaxis.l2p(Math.log10(trace.x[i])),"
        "        box.top - mapBox.top + layout.yaxis.l2p(Math.log10(trace.y[i])),"
        "        trace.customdata[i][0]];")
    plot = browser.find_element(By.ID, "plot-fits-map")
    browser.execute_script("arguments[0].scrollIntoView();", plot)
    size = plot.size
    ActionChains(browser).move_to_element_with_offset(
        plot, int(x - size["width"] / 2), int(y - size["height"] / 2)).pause(0.3).click().perform()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not browser.current_url.endswith("report.html"):
        time.sleep(0.05)
    assert browser.current_url == (results / name / "report.html").as_uri()


@pytest.mark.slow
def test_report_in_a_browser_draws_zooms_and_sorts(results, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    folder = results / "frog_tibialis_10C_trace"
    _open(browser, folder / "report.html")
    assert _problems(browser) == ([], [])
    plots = browser.find_elements(By.CSS_SELECTOR, "div.plot[data-figure]")
    summary = _summary(folder)
    varied = list(summary["posterior"]["parameters"])
    # the twitch, one marginal per varied parameter and the pair plot, all drawn
    assert len(plots) == 1 + len(varied) + 1
    assert {plot.get_attribute("data-drawn") for plot in plots} == {"yes"}
    names = browser.execute_script(
        "return document.getElementById('plot-twitch-0').data.map(function (t) {"
        "  return t.name; });")
    assert {"data (baseline subtracted)", "posterior predictive 5-95 %", "least squares",
            "residual (data - least squares)"} <= set(names)
    # drag across the middle of the twitch: the time axis zooms in
    twitch = browser.find_element(By.ID, "plot-twitch-0")
    browser.execute_script("arguments[0].scrollIntoView();", twitch)
    before = browser.execute_script("return document.getElementById('plot-twitch-0')"
                                    "._fullLayout.xaxis.range.slice();")
    ActionChains(browser).move_to_element_with_offset(twitch, -150, -100).click_and_hold() \
        .move_by_offset(60, 0).move_by_offset(60, 0).release().perform()
    after = browser.execute_script("return document.getElementById('plot-twitch-0')"
                                   "._fullLayout.xaxis.range.slice();")
    assert before[0] < after[0] < after[1] < before[1]
    # the posterior table sorts by its median column
    table = browser.find_element(By.CSS_SELECTOR, "#posterior table.sortable")
    header = table.find_elements(By.CSS_SELECTOR, "thead th")
    median_column = [cell.text for cell in header].index("median")
    header[median_column].click()
    medians = browser.execute_script(
        "var column = arguments[1];"
        "return Array.from(arguments[0].tBodies[0].rows).map(function (row) {"
        "  return parseFloat(row.cells[column].getAttribute('data-value')); });",
        table, median_column)
    assert medians == sorted(medians) and len(medians) == len(varied)
    # printed, the interactive figures give way to the static ones
    browser.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
    try:
        shown = browser.execute_script(
            "return [getComputedStyle(document.getElementById('interactive')).display,"
            "getComputedStyle(document.querySelector('#figure-fit img')).display];")
    finally:
        browser.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": ""})
    assert shown[0] == "none" and shown[1] != "none"
    assert _problems(browser) == ([], [])


@pytest.mark.slow
def test_inline_report_draws_without_the_assets_folder(inline_page, browser):
    _open(browser, inline_page)
    assert _problems(browser) == ([], [])
    assert browser.execute_script(
        "return document.querySelectorAll('div.plot[data-drawn=\"yes\"]').length") >= 2


def test_fibre_type_of_the_literature_rows():
    from twitchfit.inputs.literature import load_literature
    from twitchfit.results.report.across import fibre_class

    classes = {row["id"]: fibre_class(row) for row in load_literature().to_dict("records")}
    # fractions (0.81 fast; 0.5 and 0.5; 1.0 slow; only a slow share of 0.8) and unit classes
    assert classes["cat_anterior_tibialis_37c_ruch1965"] == "fast"
    assert classes["human_gastrocnemius_37c_marieb1989"] == "mixed"
    assert classes["cat_soleus_37c_hatcher1985"] == "slow"
    assert classes["human_soleus_37c_marieb1989"] == "slow"
    assert classes["cat_peroneus_longus_slow_37_38c_kernell1983"] == "slow"
    assert classes["cat_peroneus_longus_ff_37_38c_kernell1983"] == "fast"
    assert classes["frog_sartorius_0c_carlson1974"] == "unspecified"
    assert fibre_class(None) == "unspecified"
