"""Tests of twitchfit.inputs.priors against scipy.stats (independent reference implementations).

Tolerances: log densities rtol 1e-12 (both sides are closed forms; the test points avoid log
densities near zero, where a relative tolerance is meaningless); quantiles and moments rtol 1e-10
(scipy uses other algorithms for the truncated normal); normalisation by quadrature rtol 1e-9.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.stats as st
from scipy.integrate import quad

from twitchfit.errors import ParameterError, SpecError
from twitchfit.inputs.priors import (
    PRIOR_TYPES,
    LogNormalPrior,
    LogUniformPrior,
    NormalPrior,
    TruncNormalPrior,
    UniformPrior,
    make_prior,
)

# (prior, scipy reference) pairs, including truncated normals deep in either tail.
CASES = [
    (UniformPrior(-1.5, 2.5), st.uniform(loc=-1.5, scale=4.0)),
    (LogUniformPrior(1e-3, 10.0), st.loguniform(1e-3, 10.0)),
    (NormalPrior(0.3, 0.7), st.norm(0.3, 0.7)),
    (LogNormalPrior(0.1578, 0.5), st.lognorm(0.5, scale=0.1578)),
    (TruncNormalPrior(0.1, 0.05, 0.0, 0.3), st.truncnorm(-2.0, 4.0, loc=0.1, scale=0.05)),
    (TruncNormalPrior(0.0, 1.0, 8.0, 9.0), st.truncnorm(8.0, 9.0)),
    (TruncNormalPrior(0.0, 1.0, -9.0, -8.0), st.truncnorm(-9.0, -8.0)),
]
IDS = ["uniform", "loguniform", "normal", "lognormal", "truncnormal", "truncnormal_right_tail",
       "truncnormal_left_tail"]


def _points(reference):
    """Fixed points inside the support, away from log density ~ 0."""
    low, high = reference.ppf([0.01, 0.99])
    points = np.linspace(low, high, 15)
    return points[np.abs(reference.logpdf(points)) > 1e-3]


@pytest.mark.parametrize(("prior", "reference"), CASES, ids=IDS)
def test_log_pdf_matches_scipy(prior, reference):
    points = _points(reference)
    np.testing.assert_allclose(prior.log_pdf(points), reference.logpdf(points), rtol=1e-12, atol=0)
    scalar = [prior.log_pdf(float(x)) for x in points]
    assert all(isinstance(value, float) for value in scalar)
    np.testing.assert_allclose(scalar, reference.logpdf(points), rtol=1e-12, atol=0)


@pytest.mark.parametrize(("prior", "reference"), CASES, ids=IDS)
def test_density_integrates_to_one(prior, reference):
    low, high = reference.support()
    if not (math.isfinite(low) and math.isfinite(high)):
        low, high = reference.ppf([1e-15, 1.0 - 1e-15])
    total, _ = quad(lambda x: math.exp(prior.log_pdf(x)), low, high, epsabs=0, epsrel=1e-12,
                    limit=200, points=[reference.median()])
    assert total == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize(("prior", "reference"), CASES, ids=IDS)
def test_outside_support_and_nan_are_minus_infinity(prior, reference):
    low, high = prior.support
    outside = [x for x in (low - 1.0, high + 1.0) if math.isfinite(x)]
    for x in [*outside, math.nan]:
        assert prior.log_pdf(x) == -math.inf
    array = prior.log_pdf(np.array([*outside, np.nan]))
    assert np.all(array == -np.inf)


def test_log_pdf_keeps_shape_and_zero_for_lognormal():
    prior = LogNormalPrior(1.0, 0.3)
    values = np.array([[0.5, 1.0, 2.0], [0.0, -1.0, 3.0]])
    result = prior.log_pdf(values)
    assert result.shape == (2, 3)
    assert np.all(result[1, :2] == -np.inf)
    assert isinstance(prior.log_pdf(np.float64(1.0)), float)
    assert isinstance(prior.log_pdf(np.array(1.0)), float)
    assert prior.log_pdf(0.0) == -math.inf
    assert not prior.contains(0.0)
    assert prior.contains(1e-6)


@pytest.mark.parametrize(("prior", "reference"), CASES, ids=IDS)
def test_ppf_interval_and_moments_match_scipy(prior, reference):
    q = np.linspace(0.01, 0.99, 25)
    np.testing.assert_allclose(prior.ppf(q), reference.ppf(q), rtol=1e-10)
    np.testing.assert_allclose(prior.interval(0.9), reference.interval(0.9), rtol=1e-10)
    np.testing.assert_allclose(prior.interval(0.5), reference.interval(0.5), rtol=1e-10)
    assert prior.mean == pytest.approx(reference.mean(), rel=1e-10)
    # Deep-tail truncated normals: variance by cancellation in both implementations (~1e-11).
    assert prior.sd == pytest.approx(reference.std(), rel=1e-9)
    low, high = prior.support
    if math.isfinite(low):
        assert prior.ppf(0.0) == pytest.approx(low, rel=1e-12, abs=1e-300)
    if math.isfinite(high):
        assert prior.ppf(1.0) == pytest.approx(high, rel=1e-12)


def test_ppf_rejects_probabilities_outside_unit_interval():
    prior = NormalPrior(0.0, 1.0)
    for q in (-0.1, 1.5, math.nan):
        with pytest.raises(ParameterError, match="probability"):
            prior.ppf(q)
    with pytest.raises(ParameterError):
        prior.interval(1.2)


@pytest.mark.parametrize(("prior", "reference"), CASES, ids=IDS)
def test_sampling_is_reproducible_and_follows_the_distribution(prior, reference):
    first = prior.sample(np.random.default_rng(7), 2000)
    second = prior.sample(7, 2000)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, prior.sample(8, 2000))
    assert first.shape == (2000,)
    low, high = prior.support
    assert np.all((first >= low) & (first <= high))
    # Fixed seed, so deterministic: the draws pass a Kolmogorov-Smirnov test against scipy's CDF.
    assert st.kstest(first, reference.cdf).pvalue > 1e-3
    assert isinstance(prior.sample(3), float)
    assert prior.sample(3, (4, 5)).shape == (4, 5)


def test_describe_and_summary():
    assert LogNormalPrior(0.1578, 0.5).describe() == "log-normal, median 0.158, sigma(log) 0.5"
    assert UniformPrior(0.001, 10.0).describe() == "uniform on [0.001, 10]"
    assert LogUniformPrior(0.001, 10.0).describe() == "log-uniform on [0.001, 10]"
    assert NormalPrior(1.0, 0.25).describe() == "normal, mean 1, sd 0.25"
    assert (TruncNormalPrior(0.1, 0.05, 0.0, 0.3).describe()
            == "normal truncated to [0, 0.3], mu 0.1, sigma 0.05")
    for prior, _ in CASES:
        summary = prior.summary()
        assert json.loads(json.dumps(summary)) == summary
        assert summary["dist"] == prior.dist
        for name in prior.arguments:
            assert summary[name] == getattr(prior, name)
        assert [summary["q05"], summary["q95"]] == list(prior.interval(0.9))


def test_make_prior_builds_each_distribution():
    tables = {
        "uniform": {"dist": "uniform", "lower": 0.0, "upper": 2},
        "loguniform": {"dist": "loguniform", "lower": 0.01, "upper": 1.0},
        "normal": {"dist": "normal", "mu": 0, "sigma": 1.5},
        "lognormal": {"dist": "lognormal", "median": 0.1578, "sigma": 0.5},
        "truncnormal": {"dist": "truncnormal", "mu": 0.1, "sigma": 0.05, "lower": 0, "upper": 0.3},
    }
    assert set(tables) == set(PRIOR_TYPES)
    for dist, table in tables.items():
        prior = make_prior(table, "parameters.k1.prior")
        assert isinstance(prior, PRIOR_TYPES[dist])
        assert prior.parameters() == {key: float(value) for key, value in table.items()
                                      if key != "dist"}


def test_make_prior_uniform_defaults_to_bounds_and_only_uniform():
    prior = make_prior({"dist": "uniform"}, "p", default_lower=0.001, default_upper=10.0)
    assert prior == UniformPrior(0.001, 10.0)
    prior = make_prior({"dist": "uniform", "upper": 5.0}, "p", default_lower=0.001,
                       default_upper=10.0)
    assert prior == UniformPrior(0.001, 5.0)
    with pytest.raises(SpecError) as caught:
        make_prior({"dist": "loguniform"}, "parameters.k1.prior", file="a.toml",
                   default_lower=0.001, default_upper=10.0)
    assert caught.value.field == "parameters.k1.prior.lower"
    with pytest.raises(SpecError) as caught:
        make_prior({"dist": "uniform"}, "parameters.k1.prior", file="a.toml")
    assert caught.value.field == "parameters.k1.prior.lower"


@pytest.mark.parametrize(
    ("table", "field", "value", "text"),
    [
        ({"median": 1.0, "sigma": 0.5}, "dist", None, "missing required key 'dist'"),
        ({"dist": "gamma"}, "dist", "gamma", "unknown prior distribution 'gamma'"),
        ({"dist": 3}, "dist", 3, "unknown prior distribution 3"),
        ({"dist": "normal", "mu": 0.0, "sigma": 1.0, "scale": 2.0}, "scale", 2.0,
         "unknown key 'scale'"),
        ({"dist": "normal", "mu": 0.0}, "sigma", None, "missing required argument 'sigma'"),
        ({"dist": "normal", "mu": 0.0, "sigma": 0.0}, "sigma", 0.0, "sigma must be > 0"),
        ({"dist": "lognormal", "median": 1.0, "sigma": -0.5}, "sigma", -0.5, "sigma must be > 0"),
        ({"dist": "lognormal", "median": 0.0, "sigma": 0.5}, "median", 0.0, "median must be > 0"),
        ({"dist": "uniform", "lower": 2.0, "upper": 1.0}, "lower", 2.0, "must be less than upper"),
        ({"dist": "uniform", "lower": 1.0, "upper": 1.0}, "lower", 1.0, "must be less than upper"),
        ({"dist": "loguniform", "lower": 0.0, "upper": 1.0}, "lower", 0.0, "lower must be > 0"),
        ({"dist": "loguniform", "lower": -1.0, "upper": 1.0}, "lower", -1.0, "lower must be > 0"),
        ({"dist": "truncnormal", "mu": 0.0, "sigma": 1.0, "lower": 3.0, "upper": -3.0}, "lower",
         3.0, "must be less than upper"),
        ({"dist": "truncnormal", "mu": 0.0, "sigma": 1.0, "lower": 100.0, "upper": 101.0},
         "lower", 100.0, "holds too little probability"),
        ({"dist": "normal", "mu": "0.1", "sigma": 1.0}, "mu", "0.1", "must be a number"),
        ({"dist": "normal", "mu": True, "sigma": 1.0}, "mu", True, "must be a number"),
        ({"dist": "normal", "mu": 0.0, "sigma": math.inf}, "sigma", math.inf, "finite"),
    ],
)
def test_make_prior_errors_name_file_key_and_value(table, field, value, text):
    with pytest.raises(SpecError) as caught:
        make_prior(table, "parameters.k1.prior", file="/specs/fit.toml")
    error = caught.value
    assert error.file == "/specs/fit.toml"
    assert error.field == f"parameters.k1.prior.{field}"
    assert error.value == value or (value is None and error.value is None)
    line = error.one_line()
    assert text in line
    assert "/specs/fit.toml" in line and f"parameters.k1.prior.{field}" in line
    if value is not None:
        assert repr(value) in line


def test_make_prior_rejects_a_non_table():
    with pytest.raises(SpecError, match="must be a table") as caught:
        make_prior("lognormal", "parameters.k1.prior", file="f.toml")
    assert caught.value.field == "parameters.k1.prior"
    assert caught.value.value == "lognormal"


def test_priors_are_frozen_and_comparable():
    prior = NormalPrior(0.0, 1.0)
    with pytest.raises(AttributeError):
        prior.mu = 1.0
    assert prior == NormalPrior(0, 1)
    assert prior != NormalPrior(0.0, 2.0)
