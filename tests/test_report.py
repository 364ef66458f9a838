"""Tests of twitchfit.results.report: self-contained HTML reports and the index of a results folder.

Two real result folders are made once for the module: the frog anterior tibialis fit of
``fits/frog_tibialis_10C.toml`` (status ok, a posterior) and an infeasible fit (features target t_c
53 ± 1 ms, t_half 52 ± 1 ms, below the cascade's minimum ratio 1.078; no posterior). The HTML is
parsed with the standard library's :mod:`html.parser`, independently of how the report is written,
and every number shown with a ``data-key`` is compared exactly (``==`` on floats) with the value at
that path in ``summary.json``.
"""
from __future__ import annotations

import base64
import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

from twitchfit.errors import DataError
from twitchfit.fit.pipeline import run_fit
from twitchfit.results.folder import write_result
from twitchfit.results.report import (
    INDEX_FILE,
    REPORT_FILE,
    read_posterior_draws,
    render_index,
    render_report,
    write_index,
    write_report,
    write_reports_and_index,
)
from twitchfit.results.report.javascript import shared

ROOT = Path(__file__).parents[1]
FROG_SPEC = ROOT / "fits" / "frog_tibialis_10C.toml"
SECTIONS = ["warnings", "fitted", "least-squares", "posterior", "figures", "diagnostics",
            "provenance"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
VOID = {"img", "meta", "br", "hr", "link", "input", "wbr", "source"}

INFEASIBLE_HEADER = '''\
name = "cat_infeasible"
title = "Cat anterior tibialis, 37 °C: t_1/2 below t_c"
model = "biomimetic"
description = "A target the linear cascade cannot reach."

[condition]
muscle = "anterior tibialis"
species = "cat"
temperature_c = 37.0

[[targets]]
kind = "features"
t_c = 53.0
t_c_sd = 1.0
t_half = 52.0
t_half_sd = 1.0

'''


class Page(HTMLParser):
    """Elements of an HTML document: tags with attributes and their text, in document order."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.elements = []  # dicts: tag, attrs, text (list of str)
        self._open = []
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        element = {"tag": tag, "attrs": dict(attrs), "text": []}
        self.elements.append(element)
        if tag not in VOID:
            self._open.append(element)

    def handle_startendtag(self, tag, attrs):
        self.elements.append({"tag": tag, "attrs": dict(attrs), "text": []})

    def handle_endtag(self, tag):
        for position in range(len(self._open) - 1, -1, -1):
            if self._open[position]["tag"] == tag:
                del self._open[position:]
                break

    def handle_data(self, data):
        for element in self._open:
            element["text"].append(data)

    def find(self, tag=None, **attrs):
        return [element for element in self.elements
                if (tag is None or element["tag"] == tag)
                and all(element["attrs"].get(key.replace("_", "-")) == value
                        for key, value in attrs.items())]

    def text_of(self, element) -> str:
        return " ".join(" ".join(element["text"]).split())

    def section_text(self, identifier) -> str:
        (section,) = self.find("section", id=identifier)
        return self.text_of(section)


def resolve(summary, key):
    """The value at a dotted path of the summary (list positions as integers); KeyError if
    absent."""
    node = summary
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """The two result folders, their summaries and rendered reports."""
    results = tmp_path_factory.mktemp("results")
    frog = write_result(run_fit(FROG_SPEC, progress=False), results)
    frog_text = FROG_SPEC.read_text(encoding="utf-8")
    spec_path = tmp_path_factory.mktemp("specs") / "cat_infeasible.toml"
    spec_path.write_text(INFEASIBLE_HEADER + frog_text[frog_text.index("[parameters.k1]"):],
                         encoding="utf-8")
    infeasible = write_result(run_fit(spec_path, progress=False), results)
    out = {}
    for key, folder in (("ok", frog), ("infeasible", infeasible)):
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        text = render_report(folder)
        out[key] = {"folder": folder, "summary": summary, "html": text, "page": Page(text)}
    out["results"] = results
    return out


@pytest.fixture(params=["ok", "infeasible"])
def fit(request, fits):
    return fits[request.param]


@pytest.mark.slow
def test_sections_present_in_order_with_warnings_first(fit):
    page = fit["page"]
    sections = [element["attrs"].get("id") for element in page.find("section")]
    assert sections == SECTIONS
    (body,) = page.find("body")
    first = page.elements[page.elements.index(body) + 1]
    assert (first["tag"], first["attrs"].get("id")) == ("section", "warnings")


@pytest.mark.slow
def test_status_badge_and_every_warning(fit):
    page, summary = fit["page"], fit["summary"]
    (badge_holder,) = page.find(id="status-badge")
    assert page.text_of(badge_holder) == summary["status"]
    badges = [element for element in page.find("span")
              if "badge" in element["attrs"].get("class", "")]
    assert f"badge-{summary['status']}" in badges[0]["attrs"]["class"]
    (section,) = page.find("section", id="warnings")
    items = [page.text_of(element) for element in page.elements[page.elements.index(section):]
             if element["tag"] == "li"]
    assert summary["warnings"], "both fits have at least one warning"
    for warning in summary["warnings"]:
        assert " ".join(warning.split()) in items


@pytest.mark.slow
def test_images_are_embedded_pngs(fit):
    page = fit["page"]
    images = page.find("img")
    # fit, [corner, chains, marginals], map
    expected = 5 if fit["summary"]["posterior"] is not None else 2
    assert len(images) == expected
    for image in images:
        source = image["attrs"]["src"]
        assert source.startswith("data:image/png;base64,")
        data = base64.b64decode(source.split(",", 1)[1], validate=True)
        assert data.startswith(PNG_SIGNATURE)
    (fit_figure,) = page.find("figure", id="figure-fit")
    position = page.elements.index(fit_figure)
    source = page.elements[position + 1]["attrs"]["src"]
    assert base64.b64decode(source.split(",", 1)[1]) == (fit["folder"] / "fit.png").read_bytes()


@pytest.mark.slow
def test_no_external_resources_or_scripts(fit):
    page = fit["page"]
    assert not page.find("script") and not page.find("link") and not page.find("iframe")
    for element in page.elements:
        for name in ("src", "href", "srcset", "action"):
            value = element["attrs"].get(name)
            if value is not None:
                assert not value.lower().startswith(("http:", "https:", "//", "file:")), value
    (style,) = page.find("style")
    css = page.text_of(style)
    assert "url(" not in css and "@import" not in css
    assert "@media print" in css and "page-break-inside: avoid" in css


@pytest.mark.slow
def test_every_traced_number_equals_the_summary_exactly(fit):
    page, summary = fit["page"], fit["summary"]
    traced = page.find()
    traced = [element for element in traced if "data-key" in element["attrs"]]
    assert len(traced) > 30
    for element in traced:
        key = element["attrs"]["data-key"]
        value = resolve(summary, key)  # KeyError: the key names nothing in summary.json
        if "data-value" not in element["attrs"]:
            assert value is None, key
            continue
        assert isinstance(value, (int, float)) and not isinstance(value, bool), key
        shown = float(element["attrs"]["data-value"])
        assert shown == value, key
        text = page.text_of(element)
        expected = str(value) if isinstance(value, int) else f"{value:.4g}"
        assert text.split()[0] == expected, (key, text)


@pytest.mark.slow
def test_key_numbers_are_traced(fits):
    summary, page = fits["ok"]["summary"], fits["ok"]["page"]
    keys = {element["attrs"]["data-key"] for element in page.elements
            if "data-key" in element["attrs"]}
    required = {"least_squares.chisqr", "least_squares.aic", "least_squares.bic", "targets.0.t_c",
                "targets.0.t_half_sd", "diagnostics.chain_length_in_tau",
                "diagnostics.acceptance_fraction", "diagnostics.n_steps", "diagnostics.burn",
                "diagnostics.thin"}
    for name in summary["least_squares"]["parameters"]:
        required |= {f"least_squares.parameters.{name}.value",
                     f"least_squares.parameters.{name}.stderr"}
    for name in summary["posterior"]["parameters"]:
        required |= {f"posterior.parameters.{name}.{stat}"
                     for stat in ("mean", "sd", "median", "q05", "q95")}
        required |= {f"diagnostics.tau.{name}", f"diagnostics.ess.{name}",
                     f"parameters.{name}.prior.q05", f"parameters.{name}.prior.q95",
                     f"prior_vs_posterior.{name}.width_ratio"}
    for name in ("t_c", "t_half", "f_peak", "impulse"):
        required |= {f"posterior.derived.{name}.median", f"posterior.derived.{name}.q05",
                     f"posterior.derived.{name}.q95", f"least_squares_derived.{name}"}
    assert required <= keys, sorted(required - keys)


@pytest.mark.slow
def test_convergence_verdict_and_identifiability_words(fits):
    page, summary = fits["ok"]["page"], fits["ok"]["summary"]
    assert summary["diagnostics"]["converged"] is True
    (verdict,) = page.find(id="convergence-verdict")
    assert page.text_of(verdict).startswith("PASS")
    text = page.section_text("diagnostics")
    # k3 is fixed by the data (the posterior is 0.07 % of its wide prior); k1 follows its prior.
    assert summary["prior_vs_posterior"]["k3"]["from_prior"] is False
    assert summary["identifiability"]["parameters"]["k1"]["determined_by_data"] is False
    (table,) = page.find("table", id="identifiability")
    start = page.elements.index(table)
    rows = {}
    for element in page.elements[start:]:
        if element["tag"] == "tr" and element["text"]:
            cells = [" ".join(piece.split()) for piece in element["text"] if piece.strip()]
            rows[cells[0]] = cells
        if element["tag"] == "p":
            break
    assert rows["k3"][1] == "yes" and rows["k3"][-1] == "determined by the data"
    assert rows["k1"][1] == "no" and rows["k1"][-1] == "comes from the prior"
    # the zero singular value of 4 rates from 3 data
    assert "not determined by the data at all" in text


@pytest.mark.slow
def test_fitted_section_describes_spec_targets_and_priors(fits):
    page, summary = fits["ok"]["page"], fits["ok"]["summary"]
    text = page.section_text("fitted")
    assert "anterior tibialis" in text and "frog" in text and "10 °C" in text
    assert "contraction time t_c (stimulus to peak force) 36.2 ± 0.5 ms" in text
    assert "log-normal, median 0.158, sigma(log) 0.3" in text
    (priors,) = page.find("table", id="priors")
    rows = [element for element in page.elements[page.elements.index(priors):]
            if element["tag"] == "tr"]
    assert len(rows) >= 1 + len(summary["parameters"])
    provenance = page.section_text("provenance")
    assert summary["provenance"]["spec_sha256"] in provenance
    assert summary["provenance"]["twitchfit_version"] in provenance


@pytest.mark.slow
def test_posterior_draws_agree_with_the_summary(fits):
    summary, folder = fits["ok"]["summary"], fits["ok"]["folder"]
    names = list(summary["posterior"]["parameters"])
    draws = read_posterior_draws(folder, names + ["t_c"])
    for name in names:
        stats = summary["posterior"]["parameters"][name]
        assert draws[name].size == stats["n"]
        np.testing.assert_allclose(np.median(draws[name]), stats["median"], rtol=1e-12)
        np.testing.assert_allclose(np.quantile(draws[name], [0.05, 0.95]),
                                   [stats["q05"], stats["q95"]], rtol=1e-12)
    np.testing.assert_allclose(np.median(draws["t_c"]),
                               summary["posterior"]["derived"]["t_c"]["median"], rtol=1e-12)


@pytest.mark.slow
def test_infeasible_report_says_why_and_has_no_posterior(fits):
    page, summary = fits["infeasible"]["page"], fits["infeasible"]["summary"]
    assert summary["status"] == "infeasible" and summary["posterior"] is None
    keys = [element["attrs"]["data-key"] for element in page.elements
            if "data-key" in element["attrs"]]
    assert not [key for key in keys if key.startswith(("posterior.", "diagnostics."))]
    assert not page.find("table", id="posterior-parameters")
    assert not page.find("figure", id="figure-marginals")
    warnings_text = page.section_text("warnings")
    assert "infeasible" in warnings_text and "Why infeasible" in warnings_text
    assert " ".join(summary["feasibility"][0]["description"].split()) in warnings_text
    posterior_text = page.section_text("posterior")
    assert "No posterior was sampled because the targets are infeasible" in posterior_text
    assert "not sampled" in posterior_text
    assert "nothing to check" in page.section_text("diagnostics")
    assert "least_squares_derived.t_c" in keys


@pytest.mark.slow
def test_text_is_escaped(fits, tmp_path):
    folder = tmp_path / "escaped"
    shutil.copytree(fits["infeasible"]["folder"], folder)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    summary["title"] = "Cat <b>bold</b> & co"
    summary["warnings"].append('<script>alert("x")</script>')
    summary["condition"]["muscle"] = "m. <i>tibialis</i>"
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    text = render_report(folder)
    assert "<script" not in text and "<b>bold" not in text and "<i>tibialis" not in text
    page = Page(text)
    assert not page.find("script") and not page.find("b") and not page.find("i")
    assert "Cat <b>bold</b> & co" in page.section_text("warnings")
    assert '<script>alert("x")</script>' in page.section_text("warnings")


def test_missing_or_malformed_summary_is_a_data_error(tmp_path):
    with pytest.raises(DataError) as caught:
        render_report(tmp_path)
    assert caught.value.field == "summary.json" and caught.value.file == str(tmp_path)
    (tmp_path / "summary.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(DataError) as caught:
        render_report(tmp_path)
    assert caught.value.field == "summary.json"
    (tmp_path / "summary.json").write_text(json.dumps({"name": "x", "status": "ok"}),
                                           encoding="utf-8")
    with pytest.raises(DataError) as caught:
        render_report(tmp_path)
    assert caught.value.field == "warnings"


@pytest.mark.slow
def test_write_report_default_and_explicit_path(fits, tmp_path):
    folder = tmp_path / "cat_infeasible"
    shutil.copytree(fits["infeasible"]["folder"], folder)
    path = write_report(folder)
    assert path == folder / REPORT_FILE
    # interactive: the static report's text with the interactive section and the scripts, which
    # load plotly.js from the folder above (../assets) or beside an explicit path (assets)
    assert path.read_text(encoding="utf-8") == render_report(folder, shared(1))
    other = write_report(folder, tmp_path / "elsewhere" / "cat.html")
    assert other.read_text(encoding="utf-8") == render_report(folder, shared(0))
    assert (tmp_path / "assets" / "plotly.min.js").is_file()
    assert (tmp_path / "elsewhere" / "assets" / "plotly.min.js").is_file()
    assert write_report(folder, javascript=None).read_text(encoding="utf-8") == (
        fits["infeasible"]["html"])
    assert sorted(p.name for p in folder.iterdir() if p.name.startswith(".")) == []


@pytest.mark.slow
def test_index_draws_again_only_reports_whose_inputs_changed(fits, tmp_path):
    root = tmp_path / "results"
    folders = {}
    for key in ("ok", "infeasible"):
        folders[key] = root / fits[key]["folder"].name
        shutil.copytree(fits[key]["folder"], folders[key])
    ok, infeasible = folders["ok"] / REPORT_FILE, folders["infeasible"] / REPORT_FILE
    first = write_reports_and_index(root)
    assert sorted(first.reports) == sorted([ok, infeasible]) and first.unchanged == ()
    for key, path in (("ok", ok), ("infeasible", infeasible)):
        lines = path.read_text(encoding="utf-8").split("\n")
        assert re.fullmatch(r"<!-- twitchfit report inputs sha256:[0-9a-f]{64} -->", lines[1])
        # the digest line is the only addition to the (interactive) report
        assert "\n".join(lines[:1] + lines[2:]) == render_report(folders[key], shared(1))
    before = {path: path.read_bytes() for path in (ok, infeasible)}
    second = write_reports_and_index(root)
    assert second.reports == () and sorted(second.unchanged) == sorted([ok, infeasible])
    assert {path: path.read_bytes() for path in (ok, infeasible)} == before
    # one byte more in one figure: that report alone is drawn again, and embeds the new figure
    figure = folders["infeasible"] / "fit.png"
    figure.write_bytes(figure.read_bytes() + b"\0")
    third = write_reports_and_index(root)
    assert third.reports == (infeasible,) and third.unchanged == (ok,)
    assert infeasible.read_bytes() != before[infeasible] and ok.read_bytes() == before[ok]
    # a report without the digest (write_report, twitchfit report DIR) or a link is drawn again
    write_report(folders["ok"])
    infeasible.unlink()
    infeasible.symlink_to(ok)
    fourth = write_reports_and_index(root)
    assert sorted(fourth.reports) == sorted([ok, infeasible]) and fourth.unchanged == ()
    assert not infeasible.is_symlink() and ok.read_bytes() == before[ok]


@pytest.mark.slow
def test_index_links_rows_and_unreadable(fits, tmp_path):
    root = tmp_path / "results"
    for key in ("ok", "infeasible"):
        folder = root / fits[key]["folder"].name
        shutil.copytree(fits[key]["folder"], folder)
        (folder / REPORT_FILE).write_text(fits[key]["html"], encoding="utf-8")
    (root / "broken").mkdir()
    (root / "broken" / "summary.json").write_text("{not json", encoding="utf-8")
    (root / "empty").mkdir()
    path = write_index(root)
    assert path == root / INDEX_FILE
    page = Page(path.read_text(encoding="utf-8"))
    rows = [element for element in page.find("tr") if "data-fit" in element["attrs"]]
    assert [row["attrs"]["data-fit"] for row in rows] == ["broken", "cat_infeasible",
                                                          "frog_tibialis_10C"]
    assert "unreadable" in page.text_of(rows[0])
    for element in page.find("a"):
        href = element["attrs"]["href"]
        assert (root / unquote(href)).is_file(), href
    links = {page.text_of(element): element["attrs"]["href"] for element in page.find("a")}
    assert links["frog_tibialis_10C"] == "frog_tibialis_10C/report.html"
    assert "ok" in page.text_of(rows[2]) and "infeasible" in page.text_of(rows[1])
    frog = fits["ok"]["summary"]
    values = {element["attrs"]["data-key"]: float(element["attrs"]["data-value"])
              for element in page.elements[page.elements.index(rows[2]):
                                           page.elements.index(rows[2]) + 40]
              if "data-value" in element["attrs"]}
    assert values["posterior.derived.t_c.median"] == frog["posterior"]["derived"]["t_c"]["median"]
    assert values["targets.0.t_half"] == frog["targets"][0]["t_half"]
    images = page.find("img")
    assert len(images) == 1 and images[0]["attrs"]["src"].startswith("data:image/png;base64,")


@pytest.mark.slow
def test_write_reports_and_index(fits, tmp_path):
    root = tmp_path / "results"
    shutil.copytree(fits["infeasible"]["folder"], root / "cat_infeasible")
    (root / "broken").mkdir()
    (root / "broken" / "summary.json").write_text("[]", encoding="utf-8")
    written = write_reports_and_index(root)
    assert written.reports == (root / "cat_infeasible" / REPORT_FILE,)
    assert [folder.name for folder, _ in written.failures] == ["broken"]
    assert written.index == root / INDEX_FILE and written.index.is_file()
    assert (json.loads(json.dumps(written.summary()))["failures"][0]["folder"]
            == str(root / "broken"))
    page = Page(render_index(root))
    links = [element["attrs"]["href"] for element in page.find("a")]
    assert links == ["broken/summary.json", "cat_infeasible/report.html"]


@pytest.mark.slow
def test_not_converged_report_shows_fail(fits, tmp_path):
    folder = tmp_path / "unconverged"
    shutil.copytree(fits["ok"]["folder"], folder)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    summary["status"] = "not_converged"
    summary["diagnostics"]["converged"] = False
    summary["warnings"].insert(0, "not converged: after 6500 steps (max_steps) the chain is short")
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    page = Page(render_report(folder))
    (badge_holder,) = page.find(id="status-badge")
    assert page.text_of(badge_holder) == "not_converged"
    (verdict,) = page.find(id="convergence-verdict")
    assert page.text_of(verdict).startswith("FAIL") and "fail" in verdict["attrs"]["class"]
    assert "did not converge" in page.section_text("posterior")


def test_marginals_figure_axes_follow_the_sign_of_the_parameter():
    from twitchfit.results.report import marginals_figure

    rng = np.random.default_rng(5)
    summary = {"parameters": {
        "baseline": {"min": -1.0, "max": 1.0, "prior": {"dist": "normal", "mu": 0.0, "sigma": 0.1}},
        "k3": {"min": 1e-4, "max": 10.0,
               "prior": {"dist": "loguniform", "lower": 1e-4, "upper": 10.0}}}}
    draws = {"baseline": rng.normal(0.01, 0.02, 2000), "k3": rng.lognormal(np.log(0.02), 0.1, 2000)}
    figure = marginals_figure(summary, draws)
    visible = [ax for ax in figure.axes if ax.get_visible()]
    assert [ax.get_xscale() for ax in visible] == ["linear", "log"]
    # The log panel spans the prior's 99 % interval, clipped to the bounds [1e-4, 10] (to 1e-12
    # relative: the limits pass through exp(log(bound))).
    low, high = visible[1].get_xlim()
    assert 1e-4 * (1 - 1e-12) <= low < 2e-4 and 5.0 < high <= 10.0 * (1 + 1e-12)


@pytest.mark.slow
def test_infeasible_report_with_a_posterior_says_what_the_posterior_describes(fits, tmp_path):
    # A target within the tolerance of the reachable region: status infeasible, posterior sampled.
    folder = tmp_path / "near_boundary"
    shutil.copytree(fits["ok"]["folder"], folder)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    summary["status"] = "infeasible"
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    page = Page(render_report(folder))
    warnings_text = page.section_text("warnings")
    assert "closest twitches the model can make, not the reported values" in warnings_text
    assert "no posterior was sampled" not in warnings_text
    assert "k3" in page.section_text("posterior")


@pytest.mark.slow
def test_index_names_its_folder_once(fits):
    root = fits["results"]
    page = Page(render_index(root))
    (heading,) = page.find("h1")
    assert page.text_of(heading) == f"2 fits in {root.name}/"
    (title,) = page.find("title")
    assert page.text_of(title) == f"twitchfit: the fits in {root.name}/"
