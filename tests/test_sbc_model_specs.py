"""The model family's SBC specs (``validation/sbc_trace_<model>.toml``, issue 12): each loads, has
proper priors that the bounds barely cut, a prior predictive of frog-like twitches inside the
trace's window, and one replicate of one of them runs through ``run_study``. The studies
themselves are ``validation/sbc_model_family.py``; their numbers are in the README."""
from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from twitchfit.fit.calibration import (
    Replicate,
    _replicate_seeds,
    prepared_spec,
    run_study,
)
from twitchfit.fit.prior_draws import draw_from_prior

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "validation").glob("sbc_trace_*.toml"))
#: Prior mass a bound may cut from one parameter's prior (each side).
CUT = 1e-4
#: Prior draws per spec for the prior predictive.
DRAWS = 100


def _family():
    path = ROOT / "validation" / "sbc_model_family.py"
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_model_of_the_study_has_its_spec():
    family = _family()
    assert [path.stem for path in SPECS] == sorted(f"sbc_trace_{m}" for m in family.MODELS)
    assert all(family.spec_path(model).exists() for model in family.MODELS)


@pytest.mark.parametrize("path", SPECS, ids=lambda path: path.stem)
def test_the_spec_loads_with_proper_priors_the_bounds_barely_cut(path):
    spec, prepared = prepared_spec(str(path))
    assert spec.model == path.stem.removeprefix("sbc_trace_")
    (trace,) = prepared.problem.traces
    assert trace.noise == "white" and trace.noise_sd == 0.01
    for parameter in spec.parameters.values():
        if not parameter.vary:
            continue
        prior = parameter.prior
        assert prior.dist == "lognormal", parameter.name
        frozen = stats.lognorm(prior.sigma, scale=prior.median)
        assert frozen.cdf(parameter.min) < CUT and frozen.sf(parameter.max) < CUT, parameter.name


@pytest.mark.parametrize("path", SPECS, ids=lambda path: path.stem)
def test_the_prior_predictive_is_frog_like_twitches_inside_the_window(path):
    """Median contraction time 25-90 ms (frog twitches at 10 degC: 33-78 ms), 90 % of peaks
    between 5 and 1000 noise sds (0.05 and 10), and 95 % of twitches half relaxed inside the 300 ms
    window."""
    _, prepared = prepared_spec(str(path))
    problem = prepared.problem
    rng = np.random.default_rng(20261215)
    theta = np.array([draw_from_prior(problem, rng) for _ in range(DRAWS)])
    features = problem.predicted_features(problem.full_parameters(theta))
    assert 25.0 <= np.median(features["t_c"]) <= 90.0
    low, high = np.quantile(features["f_peak"], [0.05, 0.95])
    assert low >= 0.05 and high <= 10.0
    assert np.quantile(features["t_c"] + features["t_half"], 0.95) < 300.0


def test_one_replicate_runs_through_run_study(tmp_path):
    """The Fuglevand spec with a tiny sampler: the replicate's truth is the prior draw of its
    seed stream, its ranks are in range, and its summary survives the JSON round trip the study
    script keeps its chunks in."""
    source = ROOT / "validation" / "sbc_trace_fuglevand.toml"
    text = source.read_text(encoding="utf-8")
    text = re.sub(r'^path = "\.\./', f'path = "{ROOT.as_posix()}/', text, flags=re.M)
    for key, value in (("nwalkers", 8), ("max_steps", 200), ("check_every", 100),
                       ("n_starts", 1)):
        text = re.sub(rf"^{key} = \d+$", f"{key} = {value}", text, flags=re.M)
    spec = tmp_path / source.name
    spec.write_text(text, encoding="utf-8")
    (replicate,) = run_study(spec, 1, 1, progress=False)
    problem = prepared_spec(str(spec))[1].problem
    expected = draw_from_prior(problem, _replicate_seeds(1, 0)[0])
    assert list(replicate.truth) == ["contraction_time", "peak_force"]
    np.testing.assert_array_equal(list(replicate.truth.values()), expected)
    assert replicate.status in {"ok", "check", "not_converged"} and replicate.error is None
    assert replicate.n_rank_draws > 0
    assert all(0 <= rank <= replicate.n_rank_draws for rank in replicate.ranks.values())
    assert Replicate(**json.loads(json.dumps(replicate.summary()))) == replicate
