"""Tests of :mod:`twitchfit.fit.assumptions`: what a fit says it assumed when the spec is silent.

References: the expected warnings are written out by hand from the specs below (bounds 0.001 and
10 1/ms; 3! = 6 orderings of three interchangeable rates, 3!/2! = 3 when two of them are ordered).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from spec_writers import ORDER, features_spec
from twitchfit.cli.fit import warning_kind
from twitchfit.fit.assumptions import assumption_warnings
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.results.folder import read_summary_json, write_result

ROOT = Path(__file__).resolve().parents[1]

NO_PRIOR = ("k2: no prior was given, so a uniform prior over its bounds [0.001, 10] 1/ms was "
            "assumed (flat in the value, not in its logarithm); write [parameters.k2] prior = "
            "{...} to choose another")
UNORDERED = ('k1, k2, k3 are not ordered: the posterior has up to six permutation copies of every '
             'mode; add [constraints] order = ["k1", "k2", "k3"]')


def _spec(tmp_path, order=None, k2_prior=True, max_steps=2000):
    path = features_spec(tmp_path, "silent", 36.2, 0.5, 58.4, 0.5, max_steps=max_steps,
                         check_every=100, n_starts=2)
    text = path.read_text(encoding="utf-8")
    if not k2_prior:
        text = text.replace('prior = { dist = "lognormal", median = 0.0628, sigma = 0.5 }\n', "")
    if order is not None:
        text = text.replace(ORDER.format(), "" if not order else
                            f"\n[constraints]\norder = {order}\n")
    path.write_text(text, encoding="utf-8")
    return load_spec(path)


def _warnings(spec):
    return assumption_warnings(spec, build_problem(spec).problem)


def test_shipped_spec_assumes_nothing():
    """Every shipped spec gives priors and the order: no new warning, the same summary.json."""
    for path in sorted((ROOT / "fits").glob("*.toml")):
        assert _warnings(load_spec(path)) == [], path.name


def test_missing_prior_and_order_are_said(tmp_path):
    spec = _spec(tmp_path, order=[], k2_prior=False)
    assert spec.parameters["k2"].prior_defaulted  # what the reader does: uniform over the bounds
    assert _warnings(spec) == [NO_PRIOR, UNORDERED]


def test_partial_order_counts_the_remaining_copies(tmp_path):
    spec = _spec(tmp_path, order='["k1", "k2"]')
    assert _warnings(spec) == [
        'k1, k2, k3 are not all in the order constraint: the posterior has up to 3 permutation '
        'copies of every mode; add [constraints] order = ["k1", "k2", "k3"]']


def test_fixed_rate_leaves_two_interchangeable(tmp_path):
    spec = _spec(tmp_path, order=[])
    text = Path(spec.path).read_text(encoding="utf-8").replace(
        'prior = { dist = "loguniform", lower = 0.0001, upper = 10.0 }', "vary = false")
    Path(spec.path).write_text(text, encoding="utf-8")
    assert _warnings(load_spec(spec.path)) == [
        'k1, k2 are not ordered: the posterior has up to two permutation copies of every mode; '
        'add [constraints] order = ["k1", "k2"]']


def test_warnings_reach_summary_json(tmp_path):
    """Through the pipeline: the fit's warnings and its summary.json hold both lines."""
    spec = _spec(tmp_path, order=[], k2_prior=False, max_steps=200)
    result = run_fit(spec, progress=False)
    assert NO_PRIOR in result.warnings and UNORDERED in result.warnings
    summary = read_summary_json(write_result(result, tmp_path / "out"))
    assert NO_PRIOR in summary["warnings"] and UNORDERED in summary["warnings"]


@pytest.mark.parametrize("warning,kind", [(NO_PRIOR, "no prior: uniform over the bounds assumed"),
                                          (UNORDERED, "k1, k2, k3 are not ordered")])
def test_batch_line_names_the_kind(warning, kind):
    assert warning_kind(warning) == kind
