"""Calibration of the trace fit's uncertainty over many noise realisations (seeded).

A single synthetic trace can put the truth outside a 90 % interval (it should, one time in ten);
what must hold is the frequency. Here 40 realisations of the shipped synthetic trace's design (the
paper's parameters, 1 kHz, peak 1.0, noise sd 0.01) are fitted by least squares with the shipped
trace spec, and the Laplace 90 % intervals (estimate +- 1.645 standard errors in log-parameters)
must contain the truth in a fraction consistent with 90 %: at least 31 of 40 (the binomial(40, 0.9)
probability of fewer is below 1 %). The posterior's own coverage over 20 seeds is measured by
validation/trace_coverage.py.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS as P
from twitchfit.model.synthetic import synthetic_twitch

SPEC = Path(__file__).resolve().parents[1] / "fits" / "frog_tibialis_10C_trace.toml"
SEEDS = range(1000, 1040)
MINIMUM_HITS = 31


@pytest.fixture(scope="module")
def z_scores(tmp_path_factory):
    """(seed, parameter) standardised errors of the least-squares estimates in log-parameters."""
    work = tmp_path_factory.mktemp("calibration")
    scale = 1.0 / twitch_features(**P.as_dict()).f_peak
    amplitude = 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak
    truth = np.log([P.k1, P.k2, P.k3, amplitude])
    template = SPEC.read_text(encoding="utf-8")
    rows = []
    for seed in SEEDS:
        csv = work / f"trace_{seed}.csv"
        write_trace_csv(synthetic_twitch(scale=scale, noise_sd=0.01, seed=seed), csv)
        spec = work / f"spec_{seed}.toml"
        spec.write_text(re.sub(r'^path = ".*"$', f'path = "{csv.name}"', template,
                               flags=re.MULTILINE),
                        encoding="utf-8")
        problem = build_problem(load_spec(spec)).problem
        fit = fit_least_squares(problem, n_starts=2, seed=1)
        names = list(fit.names)
        index = [names.index(name) for name in ("k1", "k2", "k3", "amplitude")]
        estimate = np.log(fit.values[index])
        sd_log = fit.stderr[index] / fit.values[index]
        rows.append((estimate - truth) / sd_log)
    return np.array(rows)


@pytest.mark.slow
def test_laplace_intervals_cover_the_truth_about_90_percent(z_scores):
    hits = np.sum(np.abs(z_scores) < 1.645, axis=0)
    assert np.all(hits >= MINIMUM_HITS), hits


@pytest.mark.slow
def test_standard_errors_match_the_scatter_of_the_estimates(z_scores):
    # With 40 draws the sd of a unit-variance sample is 1 +- 0.11; 0.7-1.3 is about 3 standard
    # errors.
    spread = np.std(z_scores, axis=0, ddof=1)
    assert np.all((spread > 0.7) & (spread < 1.3)), spread
    # And no bias: the mean of 40 unit-variance z-scores is 0 +- 0.16; allow 3 standard errors.
    assert np.all(np.abs(np.mean(z_scores, axis=0)) < 0.48), np.mean(z_scores, axis=0)
