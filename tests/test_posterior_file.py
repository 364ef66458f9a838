"""posterior.nc as ArviZ users work with it: groups, units, LOO, model comparison, posterior
predictive plots.

The shipped frog specs (features and trace) are fitted with fewer steps (``max_steps`` cut, two
least-squares starts) so the module stays quick; the file's layout does not depend on convergence.
"""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.results.folder import POSTERIOR_FILE, write_result
from twitchfit.results.posterior import MAX_POINTWISE_DRAWS, PRIOR_DRAWS

ROOT = Path(__file__).resolve().parents[1]
FEATURES_SPEC = ROOT / "fits" / "frog_tibialis_10C.toml"
TRACE_SPEC = ROOT / "fits" / "frog_tibialis_10C_trace.toml"
#: Steps of the shortened specs.
MAX_STEPS = 1000

with warnings.catch_warnings():
    warnings.simplefilter("ignore", FutureWarning)
    import arviz as az


def _short_copy(spec: Path, folder: Path, name=None, edits=()) -> Path:
    """A copy of a shipped spec with ``MAX_STEPS`` steps, two starts and absolute data paths."""
    text = spec.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^max_steps = \d+", f"max_steps = {MAX_STEPS}", text)
    text = re.sub(r"(?m)^n_starts = \d+", "n_starts = 2", text)
    text = text.replace('path = "../data/', f'path = "{ROOT / "data"}/')
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    if name is not None:
        text = re.sub(r'(?m)^name = ".*"', f'name = "{name}"', text)
    path = folder / f"{name or spec.stem}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _fit_and_write(spec: Path, out: Path) -> Path:
    result = run_fit(load_spec(spec), progress=False)
    assert result.posterior is not None
    return write_result(result, out) / POSTERIOR_FILE


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("posterior_file")


@pytest.fixture(scope="module")
def features_file(folder):
    return _fit_and_write(_short_copy(FEATURES_SPEC, folder), folder / "out")


@pytest.fixture(scope="module")
def trace_file(folder):
    return _fit_and_write(_short_copy(TRACE_SPEC, folder), folder / "out")


@pytest.fixture(scope="module")
def trace_file_fixed_baseline(folder):
    """The same trace, another model: the baseline fixed at 0 instead of fitted."""
    spec = _short_copy(TRACE_SPEC, folder, name="frog_trace_fixed_baseline", edits=[(
        'prior = { dist = "normal", mu = 0.0, sigma = 0.02 }', "vary = false")])
    return _fit_and_write(spec, folder / "out")


@pytest.mark.parametrize("spec", [FEATURES_SPEC, TRACE_SPEC], ids=["features", "trace"])
def test_pointwise_log_likelihood_sums_to_the_log_likelihood(spec, folder):
    problem = build_problem(load_spec(_short_copy(spec, folder))).problem
    rng = np.random.default_rng(5)
    centre = problem.initial_coordinates()
    theta = problem.to_natural(centre + 0.05 * rng.standard_normal((7, problem.ndim)))
    pointwise = problem.pointwise_log_likelihood(theta)
    assert [values.shape[0] for values in pointwise.values()] == [7] * len(pointwise)
    total = sum(values.sum(axis=1) for values in pointwise.values())
    np.testing.assert_allclose(total, problem.log_likelihood(theta), rtol=1e-10, atol=0)
    assert sum(values.shape[1] for values in pointwise.values()) == problem.n_data()


def test_features_file_groups_variables_and_units(features_file):
    idata = az.from_netcdf(features_file)
    assert set(idata.groups()) == {"posterior", "prior", "observed_data", "log_likelihood",
                                   "posterior_predictive", "sample_stats"}
    posterior = idata.posterior
    for name, unit in (("k1", "1/ms"), ("k2", "1/ms"), ("k3", "1/ms"), ("t_c", "ms"),
                       ("t_half", "ms")):
        assert posterior[name].attrs["units"] == unit
        assert idata.prior[name].attrs["units"] == unit
    assert idata.prior.sizes["chain"] == 1 and idata.prior.sizes["draw"] == PRIOR_DRAWS
    k = idata.prior
    assert bool(np.all((k.k1 >= k.k2) & (k.k2 >= k.k3)))  # the order constraint holds in the prior
    observed = idata.observed_data["features"]
    assert list(observed.coords["feature"].values) == ["t_c", "t_half", "f_peak"]
    np.testing.assert_array_equal(observed.values, [36.2, 58.4, 1.0])
    assert observed.attrs["units"].startswith("t_c: ms, t_half: ms, f_peak:")
    assert list(idata.log_likelihood.data_vars) == list(idata.posterior_predictive.data_vars) == [
        "features"]
    predictive = idata.posterior_predictive["features"]
    assert predictive.dims == ("chain", "draw", "feature")
    assert predictive.sizes["chain"] * predictive.sizes["draw"] <= MAX_POINTWISE_DRAWS
    assert idata.log_likelihood["features"].shape == predictive.shape
    assert idata.log_likelihood.attrs["thin_in_draws"] >= 1
    assert set(idata.sample_stats.data_vars) == {"lp", "acceptance_fraction"}


def test_trace_file_has_every_sample_with_its_time(trace_file):
    idata = az.from_netcdf(trace_file)
    observed = idata.observed_data["force"]
    assert observed.dims == ("time_ms",) and observed.coords["time_ms"].attrs["units"] == "ms"
    assert observed.size > 300 and "units" in observed.attrs
    assert idata.posterior["noise_sd"].attrs["units"]
    assert idata.posterior_predictive["force"].dims == ("chain", "draw", "time_ms")
    assert idata.log_likelihood["force"].shape == idata.posterior_predictive["force"].shape
    # The predictive draws scatter around the data by about the fitted noise level.
    residual = idata.posterior_predictive["force"] - observed
    noise = float(idata.posterior["noise_sd"].median())
    assert 0.8 * noise < float(residual.std()) < 2.0 * noise


def test_loo_compare_and_ppc_run_on_the_files(features_file, trace_file, trace_file_fixed_baseline):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pareto-k warnings on short chains
        for path in (features_file, trace_file):
            loo = az.loo(az.from_netcdf(path))
            assert np.isfinite(loo.elpd_loo)
        comparison = az.compare({"a": az.from_netcdf(trace_file),
                                 "b": az.from_netcdf(trace_file_fixed_baseline)})
        assert sorted(comparison.index) == ["a", "b"]
        for path in (features_file, trace_file):
            axes = az.plot_ppc(az.from_netcdf(path), num_pp_samples=50)
            assert np.size(axes) >= 1
            plt.close("all")
