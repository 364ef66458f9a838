"""Model comparison (``twitchfit compare``, :mod:`twitchfit.results.compare`).

Three fits of one noisy Fuglevand twitch (the test model of tests/test_model_interface.py,
registered here): the Fuglevand model and the biomimetic cascade with white noise of known sd, and
the cascade with AR(1) noise (innovation sd and coefficient fitted). The ranking is checked against
``arviz.compare`` run directly on the ``posterior.nc`` files, AIC and BIC against the Gaussian
log-likelihood computed here by hand with scipy, and the refusals and exit statuses of the command.
The result folders are written without figures (``summary.json`` and ``posterior.nc``: what the
comparison reads), to keep the fits quick.
"""
from __future__ import annotations

import json
import math
import shutil
import warnings

import numpy as np
import pytest
from scipy.stats import norm

from spec_writers import ORDER, RATES
from test_model_interface import SPEC, Fuglevand
from twitchfit.cli import main
from twitchfit.errors import DataError
from twitchfit.model.registry import register_model, unregister_model
from twitchfit.results.compare import (
    ComparedFit,
    ComparisonRow,
    check_same_data,
    compare_results,
    information_criteria,
)
from twitchfit.results.folder import write_result

TRUTH = {"contraction_time": 42.0, "peak_force": 1.3}
NOISE_SD = 0.01

#: The cascade: the shared small specs' rates and order, and a free amplitude.
CASCADE = RATES.format() + """
[parameters.amplitude]
value = 0.02
min = 0.0001
max = 10.0
prior = { dist = "loguniform", lower = 0.0001, upper = 10.0 }
""" + ORDER + "\n"

AR1_NOISE = '''
[parameters.noise_sd]
value = 0.01
min = 0.0001
max = 1.0
prior = { dist = "loguniform", lower = 0.0001, upper = 1.0 }

'''


def _specs() -> dict:
    """The three specs' text, keyed by fit name."""
    fuglevand = SPEC.format(max_steps=1000).replace("nwalkers = 16", "nwalkers = 12")
    head, _, rest = fuglevand.partition("[parameters.contraction_time]")
    settings = rest[rest.index("[least_squares]"):]
    cascade = (head.replace('model = "fuglevand_test"', 'model = "biomimetic"')
               .replace('name = "fuglevand_trace"', 'name = "cascade_white"') + CASCADE + settings)
    ar1 = (cascade.replace('name = "cascade_white"', 'name = "cascade_ar1"')
           .replace("noise_sd = 0.01\n", 'noise = "ar1"\n')
           .replace("[least_squares]", AR1_NOISE + "[least_squares]"))
    return {"fuglevand_trace": fuglevand, "cascade_white": cascade, "cascade_ar1": ar1}


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """The three result folders (module scope: fitted once)."""
    import twitchfit

    model = register_model(Fuglevand())
    root = tmp_path_factory.mktemp("compare")
    rng = np.random.default_rng(7)
    time = np.arange(-20.0, 300.0, 1.0)
    x = np.clip(time, 0.0, None) / TRUTH["contraction_time"]
    force = TRUTH["peak_force"] * x * np.exp(1.0 - x) + NOISE_SD * rng.standard_normal(time.size)
    stimulus = (time == 0.0).astype(int)
    rows = "\n".join(f"{t:g},{f:.9f},{s}" for t, f, s in zip(time, force, stimulus))
    (root / "trace.csv").write_text("time_ms,force,stimulus\n" + rows + "\n")
    folders = {}
    for name, text in _specs().items():
        spec = root / f"{name}.toml"
        spec.write_text(text)
        folders[name] = write_result(twitchfit.run_fit(str(spec), progress=False),
                                     root / "results", figures=False)
    yield folders
    unregister_model(model.name)


def _reference_compare(folders):
    """``arviz.compare`` of the files as ArviZ reads them (the one log-likelihood variable, the
    varied parameters at the log-likelihood's draws for the relative efficiency)."""
    import arviz as az

    data = {}
    for folder in folders:
        idata = az.from_netcdf(str(folder / "posterior.nc"))
        varied = [name for name, entry in
                  json.loads((folder / "summary.json").read_text())["parameters"].items()
                  if entry["vary"]]
        draws = idata.log_likelihood["draw"].values
        idata.posterior = idata.posterior[varied].sel(draw=draws)
        data[str(folder)] = idata
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return az.compare(data, ic="loo"), {label: az.loo(idata, pointwise=True)
                                            for label, idata in data.items()}


@pytest.mark.slow
def test_ranking_is_arvizs_compare(fits):
    folders = list(fits.values())
    comparison = compare_results(folders)
    table, loo = _reference_compare(folders)
    assert [row.result for row in comparison.rows] == list(table.index)
    for row in comparison.rows:
        line = table.loc[row.result]
        assert row.rank == int(line["rank"]) + 1
        for ours, theirs in ((row.elpd_loo, line["elpd_loo"]), (row.p_loo, line["p_loo"]),
                             (row.elpd_loo_se, line["se"]), (row.elpd_diff, line["elpd_diff"]),
                             (row.elpd_diff_se, line["dse"]), (row.weight, line["weight"])):
            assert ours == pytest.approx(float(theirs), rel=1e-12, abs=1e-12)
        k = np.asarray(loo[row.result].pareto_k)
        assert row.n_pareto_k_high == int(np.sum(k[np.isfinite(k)] > 0.7))
        assert row.n_draws == loo[row.result].n_samples
    # the data are a Fuglevand twitch: the cascade (which nests it as k1 -> infinity, k2 = k3)
    # cannot do better by much; the one-parameter-fewer Fuglevand fit is within 2 se of the best
    fuglevand = next(row for row in comparison.rows if row.model == "fuglevand_test")
    assert fuglevand.elpd_diff <= 2.0 * fuglevand.elpd_diff_se + 1e-9


@pytest.mark.slow
def test_aic_and_bic_from_the_least_squares_log_likelihood_by_hand(fits):
    """AIC = 2k - 2 log L and BIC = k log n - 2 log L, log L the Gaussian log-likelihood of the
    fitted data at the least-squares values, computed here with scipy."""
    import xarray as xr

    folder = fits["fuglevand_trace"]
    summary = json.loads((folder / "summary.json").read_text())
    values = {name: entry["value"]
              for name, entry in summary["least_squares"]["parameters"].items()}
    with xr.open_dataset(folder / "posterior.nc", group="observed_data",
                         engine="h5netcdf") as observed:
        time, signal = observed["time_ms"].values, observed["force"].values
    x = time / values["contraction_time"]
    log_likelihood = float(np.sum(norm.logpdf(signal, values["peak_force"] * x * np.exp(1 - x),
                                              NOISE_SD)))
    assert summary["least_squares"]["log_likelihood"] == pytest.approx(log_likelihood, rel=1e-10)
    row = next(row for row in compare_results(list(fits.values())).rows
               if row.result == str(folder))
    n = signal.size
    assert (row.n_parameters, row.n_data) == (2, n)
    assert row.aic == pytest.approx(4.0 - 2.0 * log_likelihood, rel=1e-10)
    assert row.bic == pytest.approx(2.0 * math.log(n) - 2.0 * log_likelihood, rel=1e-10)
    # the AR(1) fit counts its innovation sd and coefficient
    ar1 = json.loads((fits["cascade_ar1"] / "summary.json").read_text())["least_squares"]
    assert ar1["n_varied"] == 6


def test_information_criteria_by_hand():
    assert information_criteria(-10.0, 3, 100) == pytest.approx((26.0, 3 * math.log(100) + 20.0),
                                                                rel=1e-15)
    assert information_criteria(None, 3, 100) == (None, None)


def _fake(folder, sha, observed=None, with_posterior=True):
    from twitchfit.results.summary import Summary

    summary = Summary.from_json({
        "name": folder, "title": None, "model": "biomimetic", "status": "ok", "feasible": True,
        "condition": {}, "targets": [{"kind": "trace", "data": {"source": "x.csv", "sha256": sha}}],
        "parameters": {}, "least_squares": {"parameters": {}}, "least_squares_derived": {},
        "posterior": None, "warnings": [], "units": {},
        "provenance": {"twitchfit_version": "0", "spec_path": None, "spec_sha256": "0"}})
    observed = {"force": np.arange(4.0)} if observed is None else observed
    return ComparedFit(folder, summary, np.zeros((2, 3, 4)) if with_posterior else None, {},
                       ("force",), observed)


def test_fits_of_different_data_are_refused():
    check_same_data([_fake("a", "1" * 64), _fake("b", "1" * 64)])
    with pytest.raises(DataError, match="fits other data than a .*only fits of the same data"):
        check_same_data([_fake("a", "1" * 64), _fake("b", "2" * 64)])
    # the same file, other data points (another window): refused too
    with pytest.raises(DataError, match="other data points"):
        check_same_data([_fake("a", "1" * 64),
                         _fake("b", "1" * 64, observed={"force": np.arange(1.0, 5.0)})])
    # a fit without a posterior has no data points to check
    check_same_data([_fake("a", "1" * 64), _fake("b", "1" * 64, with_posterior=False)])


@pytest.mark.slow
def test_json_rows_best_first_and_exit_statuses(fits, tmp_path, capsys):
    folders = [str(folder) for folder in fits.values()]
    out = tmp_path / "comparison.json"
    plot = tmp_path / "comparison.png"
    assert main(["compare", *folders, "--json", "--out", str(out), "--plot", str(plot)]) == 0
    printed = capsys.readouterr().out
    rows = json.loads(printed[:printed.rindex("]") + 1])
    assert rows == json.loads(out.read_text())
    assert [row["rank"] for row in rows] == [1, 2, 3]
    assert sorted(row["result"] for row in rows) == sorted(folders)
    assert all(set(row) == set(ComparisonRow.__dataclass_fields__) for row in rows)
    assert {row["model"] for row in rows} == {"biomimetic", "fuglevand_test"}
    assert [row["noise"] for row in rows if row["name"] == "cascade_ar1"] == [["ar1"]]
    elpd = [row["elpd_loo"] for row in rows]
    assert elpd == sorted(elpd, reverse=True) and rows[0]["elpd_diff"] == 0.0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # the folder holding them is the same comparison; the text table names every fit
    assert main(["compare", str(fits["cascade_white"].parent)]) == 0
    text = capsys.readouterr().out
    assert "ranked by PSIS-LOO" in text and all(name in text for name in fits)


@pytest.mark.slow
def test_refusals_are_one_line_and_exit_2(fits, tmp_path, capsys):
    fuglevand, cascade = fits["fuglevand_trace"], fits["cascade_white"]
    other = tmp_path / "other"
    shutil.copytree(cascade, other)
    summary = json.loads((other / "summary.json").read_text())
    summary["targets"][0]["data"]["sha256"] = "0" * 64
    (other / "summary.json").write_text(json.dumps(summary))
    empty = tmp_path / "empty"
    empty.mkdir()
    cases = [
        ([str(fuglevand), str(other)], "fits other data than"),
        ([str(fuglevand)], "at least two result folders"),
        ([str(fuglevand), str(fuglevand)], "is given twice"),
        ([str(fuglevand), str(empty)], "neither a result folder"),
        ([str(fuglevand), str(tmp_path / "missing")], "no such result folder"),
        ([str(fuglevand), str(cascade), "--out", str(cascade / "summary.json")],
         "is an input of this command"),
    ]
    for arguments, message in cases:
        assert main(["compare", *arguments]) == 2, arguments
        error = capsys.readouterr().err.strip().splitlines()
        assert len(error) == 1 and error[0].startswith("twitchfit: error: "), error
        assert message in error[0], error


@pytest.mark.slow
def test_a_fit_without_posterior_ranks_last_by_aic(fits, tmp_path):
    copy = tmp_path / "least_squares_only"
    shutil.copytree(fits["cascade_white"], copy)
    (copy / "posterior.nc").unlink()
    comparison = compare_results([fits["fuglevand_trace"], copy, fits["cascade_white"]])
    last = comparison.rows[-1]
    assert last.result == str(copy) and last.rank == 3 and last.elpd_loo is None
    assert last.aic is not None and last.n_data == comparison.rows[0].n_data


@pytest.mark.slow
def test_reports_and_index_show_the_comparison(fits, tmp_path):
    """Each report ranks the fits of its data in its results folder, the index one table per
    data set; a report's digest covers the other fits it compares with."""
    import re

    from twitchfit.results.report import render_index, render_report
    from twitchfit.results.report.comparison import same_data_folders
    from twitchfit.results.report.document import report_digest

    root = fits["cascade_white"].parent
    comparison = compare_results(list(fits.values()))
    html = render_report(fits["fuglevand_trace"])
    (section,) = re.findall(r'<section id="comparison">.*?</section>', html, flags=re.S)
    order = re.findall(r'<tr data-fit="([^"]+)"', section)
    assert order == [row.name for row in comparison.rows]
    assert f"{comparison.rows[0].elpd_loo:.1f}" in section and "(this fit)" in section
    index = render_index(root)
    (table,) = re.findall(r'<section id="comparisons">.*?</section>', index, flags=re.S)
    assert re.findall(r'<tr data-fit="([^"]+)"', table) == order

    digest = report_digest(fits["fuglevand_trace"])
    summary = fits["cascade_ar1"] / "summary.json"
    original = summary.read_bytes()
    summary.write_bytes(original + b"\n")  # another fit of the same data changed
    try:
        assert report_digest(fits["fuglevand_trace"]) != digest
    finally:
        summary.write_bytes(original)
    assert report_digest(fits["fuglevand_trace"]) == digest

    alone = tmp_path / "alone"
    shutil.copytree(fits["fuglevand_trace"], alone / "fit")
    assert same_data_folders(alone / "fit") == []  # no section, the report as before
    shutil.copytree(fits["cascade_white"], alone / "other")
    assert same_data_folders(alone / "fit") == [alone / "fit", alone / "other"]


@pytest.mark.slow
def test_ar1_pointwise_terms_are_the_conditional_decomposition(fits):
    """The AR(1) fit's pointwise terms (what LOO sums) add up, draw by draw, to the exact joint
    AR(1) log-likelihood of the trace (the O(n) fast path, not the pointwise code), and each is the
    chain-rule term computed here with scipy: the first sample's stationary density, then each
    sample's given the one before."""
    import xarray as xr

    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    folder = fits["cascade_ar1"]
    problem = build_problem(load_spec(folder.parent.parent / "cascade_ar1.toml")).problem
    path = folder / "posterior.nc"
    with xr.open_dataset(path, group="log_likelihood", engine="h5netcdf") as pointwise, \
            xr.open_dataset(path, group="posterior", engine="h5netcdf") as posterior:
        terms = pointwise["force"].values.reshape(-1, pointwise.sizes["time_ms"])
        draws = posterior.sel(draw=pointwise["draw"].values)
        theta = np.stack([draws[name].values.ravel() for name in problem.varied_names], axis=1)
    assert "noise_ar1" in problem.varied_names
    assert np.allclose(terms.sum(axis=1), problem.log_likelihood(theta), rtol=1e-10, atol=0)
    # and each term by hand: e the residuals, sigma the innovation sd, phi the coefficient
    residuals = problem.trace_residuals(theta, whitened=False)[problem.traces[0].label]
    sigma = theta[:, problem.varied_names.index("noise_sd")][:, None]
    phi = theta[:, problem.varied_names.index("noise_ar1")][:, None]
    first = norm.logpdf(residuals[:, :1], 0.0, sigma / np.sqrt(1.0 - phi ** 2))
    rest = norm.logpdf(residuals[:, 1:] - phi * residuals[:, :-1], 0.0, sigma)
    assert np.allclose(terms, np.concatenate([first, rest], axis=1), rtol=1e-9, atol=1e-12)


def test_times_only_figure_has_a_panel_per_feature():
    """A times-only comparison draws t_c, t_half and f_peak in panels of their own, each with the
    target and every fit's 90 % predictive interval."""
    from twitchfit.results.compare.figure import comparison_figure
    from twitchfit.results.compare.ranking import ModelComparison

    observed = {"features": np.array([36.2, 58.4, 1.0])}
    fits, rows = [], []
    for rank, shift in ((1, 0.0), (2, 0.5)):
        fake = _fake(f"fit{rank}", "1" * 64, observed=observed)
        predicted = observed["features"] + shift
        fits.append(ComparedFit(fake.folder, fake.summary, fake.log_likelihood, {},
                                ("features",), observed,
                                {"features": np.array(["t_c", "t_half", "f_peak"])},
                                {"features": predicted},
                                {"features": (predicted - 1.0, predicted + 1.0)}))
        rows.append(ComparisonRow(rank, f"fit{rank}", f"fit{rank}", "biomimetic", (), "ok", 3, 4,
                                  -1.0, 1.0, 2.0, 0.0, 0.0, 0.5, 0.1, 0, 100, -1.0, 10.0, 9.0))
    figure = comparison_figure(ModelComparison(tuple(rows), None, 3), fits[::-1])
    titles = [ax.get_title() for ax in figure.axes]
    assert titles == ["t_c (ms)", "t_half (ms)", "f_peak (signal units)"]
    # the target and two fits in each panel, the first fit's interval as given
    first = figure.axes[0]
    assert len(first.containers) == 3
    segment = first.containers[1].lines[2][0].get_segments()[0]
    assert segment[:, 1] == pytest.approx([35.2, 37.2], rel=1e-12)
