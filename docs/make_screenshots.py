"""Screenshots of the interactive index and a report for the README, taken in headless Chromium.

Usage (from the repository root, after ``twitchfit fit fits/*.toml --out results``)::

    twitchfit report --index results
    python docs/make_screenshots.py results   # docs/interactive_{index,map,temperature,report}.png
    python docs/make_screenshots.py results --report frog_tibialis_10C_trace

Needs Debian's ``chromium`` and ``chromium-driver`` (``apt-get install chromium chromium-driver``)
and Selenium (``pip install ".[test]"``). The pages are opened from ``file://`` URLs, as a reader
would; nothing is fetched from the network.
"""
from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _driver(width: int, height: int):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = shutil.which("chromium")
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                     "--enable-unsafe-swiftshader", "--hide-scrollbars",
                     f"--window-size={width},{height}", "--force-device-scale-factor=1"):
        options.add_argument(argument)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)


def _open(driver, path: Path, timeout: float = 120.0) -> None:
    driver.get(path.resolve().as_uri())
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if driver.execute_script("return document.body.getAttribute('data-plots')"):
            return
        time.sleep(0.1)
    raise SystemExit(f"{path}: the figures were not drawn within {timeout:.0f} s")


def _shot(driver, selector: str, out: Path) -> None:
    from selenium.webdriver.common.by import By

    element = driver.find_element(By.CSS_SELECTOR, selector)
    driver.execute_script("arguments[0].scrollIntoView();", element)
    time.sleep(0.5)
    element.screenshot(str(out))
    print(f"wrote {out}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a results folder with index.html")
    parser.add_argument("--report", default="frog_tibialis_10C_trace",
                        help="the fit whose report is shown (default %(default)s)")
    args = parser.parse_args(argv)
    driver = _driver(1200, 1000)
    try:
        _open(driver, args.results / "index.html")
        # the table filtered to the frogs, a row clicked: its points are highlighted on the map
        from selenium.webdriver.common.by import By

        driver.find_element(By.ID, "fits-filter").send_keys("frog")
        driver.find_element(By.CSS_SELECTOR, "#fits-table tbody tr:not([style*='none']) td.num"
                            ).click()
        _shot(driver, "#fits", HERE / "interactive_index.png")
        _shot(driver, "#figure-fits-map", HERE / "interactive_map.png")
        _shot(driver, "#across-temperature", HERE / "interactive_temperature.png")
        _open(driver, args.results / args.report / "report.html")
        _shot(driver, "#interactive", HERE / "interactive_report.png")
    finally:
        driver.quit()


if __name__ == "__main__":
    main()
