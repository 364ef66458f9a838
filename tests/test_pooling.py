"""Pooling across recordings: the spec's [pooling] table, the non-centred map of partial pooling,
no and complete pooling, and a short pooled fit of the shipped recordings
(data/make_synthetic_recordings.py)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from twitchfit.cli.main import main
from twitchfit.errors import SpecError
from twitchfit.fit.pipeline import build_problem
from twitchfit.fit.pooling import PooledProblem
from twitchfit.fit.problem import Problem
from twitchfit.inputs.spec import load_spec
from twitchfit.model.temperature import rate_names

ROOT = Path(__file__).resolve().parents[1]
PARTIAL = ROOT / "fits" / "frog_tibialis_pooled.toml"
NONE = ROOT / "validation" / "pooling_none.toml"
COMPLETE = ROOT / "validation" / "pooling_complete.toml"
RECORDINGS = ("twitch_1", "twitch_2", "twitch_3", "twitch_4")


def _non_centred(tmp_path) -> Path:
    """The shipped partial-pooling spec, non-centred."""
    return _variant(tmp_path, 'parameterisation = "centred"', 'parameterisation = "non_centred"')


def _declared():
    """The spec's own parameters (the same in all three specs)."""
    return tuple(load_spec(PARTIAL).parameters.values())


def _shared_problem(prepared):
    """The same traces and the spec's own parameters, without any pooling."""
    problem = prepared.problem
    return Problem(_declared(), (), problem.traces, problem.order, None, problem.model)


def _single(problem, trace):
    return Problem(_declared(), (), (trace,), problem.order, None, problem.model)


# -- the objective -------------------------------------------------------------------------------

def test_partial_pooling_is_the_non_centred_map_by_hand(tmp_path):
    """k_r = k exp(spread z_r) with math.exp, and the log-likelihood is the sum of each
    recording's own single-trace likelihood at those rates."""
    prepared = build_problem(load_spec(_non_centred(tmp_path)))
    problem = prepared.problem
    assert isinstance(problem, PooledProblem)
    names = problem.varied_names
    rates = rate_names(problem.model)
    pooled = [name for name in names[:3]]
    assert set(pooled) <= set(rates) and names[3:6] == ("amplitude", "baseline", "noise_sd")
    rng = np.random.default_rng(5)
    theta = np.array([0.16, 0.06, 0.018, 0.0166, 0.001, 0.011, 0.2, 0.1, 0.3,
                      *rng.uniform(-1.0, 1.0, 12)])
    full = problem.full_parameters(theta[None, :])
    expected = 0.0
    for r, (recording, trace) in enumerate(zip(RECORDINGS, problem.traces)):
        by_hand = [theta[j] * math.exp(theta[6 + j] * theta[9 + 4 * j + r]) for j in range(3)]
        got = problem.recording_rates(full, recording)
        for j, rate in enumerate(pooled):
            assert got[rate][0] == pytest.approx(by_hand[j], rel=1e-14)
        own = np.array([*by_hand, *theta[3:6]])
        expected += _single(problem, trace).log_likelihood(own[None, :])[0]
        derived = problem.derived(theta[None, :])
        assert derived[f"{pooled[0]}_{recording}"][0] == pytest.approx(by_hand[0], rel=1e-14)
    assert problem.log_likelihood(theta[None, :])[0] == pytest.approx(expected, rel=1e-12)
    pointwise = problem.pointwise_log_likelihood(theta[None, :])
    assert sorted(pointwise) == [f"targets[{i}]" for i in range(4)]
    assert sum(v.sum() for v in pointwise.values()) == pytest.approx(expected, rel=1e-10)


def test_partial_pooling_priors_and_order_per_recording(tmp_path):
    problem = build_problem(load_spec(_non_centred(tmp_path))).problem
    spreads = [p for p in problem.varied if p.name.startswith("spread_")]
    offsets = [p for p in problem.varied if p.name.startswith("offset_")]
    assert len(spreads) == 3 and len(offsets) == 12
    # half-normal of scale 0.3: log density ratio between sigma 0 and 0.3 is -1/2
    prior = spreads[0].prior
    assert prior.log_pdf(np.array([0.3]))[0] - prior.log_pdf(np.array([1e-9]))[0] == \
        pytest.approx(-0.5, abs=1e-9)
    assert offsets[0].prior.log_pdf(np.array([1.0]))[0] == pytest.approx(
        -0.5 - 0.5 * math.log(2 * math.pi), rel=1e-14)
    theta = np.array([0.16, 0.06, 0.018, 0.0166, 0.0, 0.011, 0.5, 0.5, 0.5, *np.zeros(12)])
    assert problem.inside(theta[None, :])[0]
    theta[9] = -5.0  # twitch_1's k1 = 0.16 e^-2.5 = 0.013 < its k2 = 0.06
    assert not problem.inside(theta[None, :])[0]
    assert problem.log_posterior(problem.to_coordinates(theta)[None, :])[0] == -np.inf


def test_complete_pooling_equals_one_shared_fit_exactly():
    prepared = build_problem(load_spec(COMPLETE))
    problem = prepared.problem
    assert isinstance(problem, PooledProblem) and problem.ndim == 6
    theta = np.array([[0.16, 0.06, 0.018, 0.0166, 0.001, 0.011],
                      [0.2, 0.05, 0.02, 0.02, -0.002, 0.02]])
    shared = _shared_problem(prepared)
    assert np.array_equal(problem.log_likelihood(theta), shared.log_likelihood(theta))
    u = problem.to_coordinates(theta)
    assert np.array_equal(problem.log_posterior(u), shared.log_posterior(u))


def test_no_pooling_gives_each_recording_its_own_rates():
    problem = build_problem(load_spec(NONE)).problem
    names = problem.varied_names
    assert problem.ndim == 15 and names[:4] == tuple(f"{rate_names(problem.model)[0]}_{r}"
                                                     for r in RECORDINGS)
    rng = np.random.default_rng(3)
    rates = np.column_stack([rng.uniform(0.14, 0.2, 4), rng.uniform(0.05, 0.07, 4),
                             rng.uniform(0.015, 0.02, 4)])  # (recording, rate)
    theta = np.array([*rates.T.ravel(), 0.0166, 0.001, 0.011])
    expected = sum(_single(problem, trace).log_likelihood(
        np.array([[*rates[r], 0.0166, 0.001, 0.011]]))[0]
        for r, trace in enumerate(problem.traces))
    assert problem.log_likelihood(theta[None, :])[0] == pytest.approx(expected, rel=1e-12)
    full = problem.full_parameters(theta[None, :])  # the reported rate: the geometric mean
    first = rate_names(problem.model)[0]
    assert full[first][0] == pytest.approx(math.exp(np.mean(np.log(rates[:, 0]))), rel=1e-14)


# -- the spec ------------------------------------------------------------------------------------

def _variant(tmp_path, old, new, count=1):
    text = PARTIAL.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "pooled.toml"
    path.write_text(text.replace(old, new, count).replace("../data/", f"{ROOT / 'data'}/"),
                    encoding="utf-8")
    return path


@pytest.mark.parametrize("old, new, field", [
    ('mode = "partial"', 'mode = "some"', "pooling.mode"),
    ('rates = ["k1", "k2", "k3"]\nspread', 'rates = ["k1", "amplitude"]\nspread', "pooling.rates"),
    ('spread_prior_sd = 0.3', 'spread_prior_sd = -1.0', "pooling.spread_prior_sd"),
    ('spread_prior_sd = 0.3', 'spread_prior_sd = 0.3\nshrink = true', "pooling.shrink"),
    ('recording = "twitch_2"\n', '', "targets[1].recording"),
    ('recording = "twitch_2"', 'recording = "2 b"', "targets[1].recording"),
    ('[pooling]\nmode = "partial"\nparameterisation = "centred"\nrates = ["k1", "k2", "k3"]\n'
     'spread_prior_sd = 0.3\n', '',
     "targets[0].recording"),
])
def test_bad_pooling_specs_name_the_key(tmp_path, old, new, field):
    with pytest.raises(SpecError) as caught:
        load_spec(_variant(tmp_path, old, new))
    fields = [getattr(error, "field", None) for error in getattr(caught.value, "errors", [])]
    assert field in [caught.value.field, *fields], caught.value.one_line()


def test_one_recording_is_not_pooling(tmp_path):
    text = PARTIAL.read_text(encoding="utf-8")
    for n in (2, 3, 4):
        text = text.replace(f'recording = "twitch_{n}"', 'recording = "twitch_1"')
    path = tmp_path / "one.toml"
    path.write_text(text.replace("../data/", f"{ROOT / 'data'}/"), encoding="utf-8")
    with pytest.raises(SpecError, match="at least two recordings"):
        load_spec(path)


def test_bad_pooling_spec_is_one_line_and_status_2(tmp_path, capsys):
    path = _variant(tmp_path, 'mode = "partial"', 'mode = "all"')
    assert main(["fit", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pooling.mode" in err[0] and err[0].startswith("twitchfit: error:")
    assert not (tmp_path / "out").exists()


# -- a short pooled fit: recovery, predict, write and export --------------------------------------

#: The population the shipped recordings were drawn from: the paper's rates (sd 0.15 in log units).
POPULATION = {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172}


@pytest.fixture(scope="module")
def pooled_fit(tmp_path_factory):
    """The shipped partial-pooling spec (centred) with a 10000-step chain and one least-squares
    start: shorter than the 22000 steps emcee's rule needs (README, "Pooling recordings"), long
    enough for the 90 % intervals and the outputs."""
    from twitchfit.fit.pipeline import run_fit

    folder = tmp_path_factory.mktemp("pooled")
    text = (PARTIAL.read_text(encoding="utf-8").replace("../data/", f"{ROOT / 'data'}/")
            .replace("max_steps = 40000", "max_steps = 10000").replace("n_starts = 4",
                                                                        "n_starts = 1")
            .replace("check_every = 1000", "check_every = 1000\nprogress = false"))
    path = folder / "pooled.toml"
    path.write_text(text, encoding="utf-8")
    from twitchfit.results.folder import write_result

    result = run_fit(path)
    return result, write_result(result, folder / "results", figures=False)


def _draws(posterior, name):
    """Posterior draws of a sampled parameter or of a derived quantity (centred pooling samples
    the recordings' rates, non-centred derives them)."""
    if name in posterior.names:
        return posterior.samples[..., posterior.names.index(name)].ravel()
    return posterior.derived[name].ravel()


@pytest.mark.slow
def test_short_pooled_fit_covers_the_population_and_each_recording(pooled_fit):
    import sys

    sys.path.insert(0, str(ROOT / "data"))
    from make_synthetic_recordings import recording_rates

    result, _ = pooled_fit
    posterior = result.posterior
    # The data see the four recordings' spread (sd of their log k, ddof 1: 0.163, 0.286, 0.161),
    # not the population's 0.15: with four draws that lies below k2's 90 % interval
    # (README, "Pooling recordings").
    drawn = {rate: float(np.std(np.log([rates[rate] for rates in recording_rates().values()]),
                                ddof=1)) for rate in POPULATION}
    for name, truth in (*POPULATION.items(),
                        *((f"spread_{rate}", drawn[rate]) for rate in POPULATION)):
        draws = posterior.samples[..., posterior.names.index(name)].ravel()
        low, high = np.quantile(draws, [0.05, 0.95])
        assert low <= truth <= high, (name, truth, low, high)
    for recording, rates in recording_rates().items():  # each twitch's own rates
        for rate, truth in rates.items():
            draws = _draws(posterior, f"{rate}_{recording}")
            low, high = np.quantile(draws, [0.05, 0.95])
            assert low <= truth <= high, (recording, rate, truth, low, high)


@pytest.mark.slow
def test_pooled_fit_predicts_exports_and_reports_each_recording(pooled_fit, tmp_path, capsys):
    import json

    result, folder = pooled_fit
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["provenance"]["spec"]["pooling"]["recordings"] == list(RECORDINGS)
    assert main(["predict", str(folder), "--condition", "recording=twitch_2", "--json"]) == 0
    own = json.loads(capsys.readouterr().out)
    draws = _draws(result.posterior, f"{rate_names(result.prepared.problem.model)[0]}_twitch_2")
    first = rate_names(result.prepared.problem.model)[0]
    assert own["rates"][first]["median"] == pytest.approx(float(np.median(draws)), rel=1e-12)
    assert set(own) >= {"t_c", "t_half"} and own["population"] is False
    assert main(["predict", str(folder), "--json"]) == 0  # a new recording from the population
    new = json.loads(capsys.readouterr().out)
    assert new["population"] is True and new["seed"] is not None
    assert new["t_c"]["sd"] > own["t_c"]["sd"]  # the spread between recordings, not one's noise
    for bad in (["--condition", "recording=twitch_9"], ["--condition", "animal=1"],
                ["--condition", "recording"], ["--condition", "recording=twitch_1",
                                               "--temperature", "10"]):
        assert main(["predict", str(folder), *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["export", str(folder), "--db", str(tmp_path / "params.sqlite")]) == 0
    assert main(["report", str(folder), "--out", str(tmp_path / "report.html")]) == 0
    assert (tmp_path / "report.html").stat().st_size > 0


@pytest.mark.slow
def test_the_shipped_recordings_are_what_the_generator_writes(tmp_path):
    import subprocess
    import sys

    script = ROOT / "data" / "make_synthetic_recordings.py"
    subprocess.run([sys.executable, str(script), "--output-dir", str(tmp_path)], check=True,
                   capture_output=True)
    for recording in RECORDINGS:
        name = f"synthetic_frog_tibialis_{recording}.csv"
        assert (tmp_path / name).read_bytes() == (ROOT / "data" / name).read_bytes()


@pytest.mark.slow
def test_least_squares_column_gives_two_stage_population_values(pooled_fit):
    """Least squares sees only the recordings' rates; the population values and spreads it
    reports are their geometric mean and sd of log rate (ddof 1), by hand from the same column,
    with no standard error, and the warnings say so."""
    import json

    result, folder = pooled_fit
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    least = summary["least_squares"]["parameters"]
    for rate in POPULATION:
        logs = np.log([least[f"{rate}_{recording}"]["value"] for recording in RECORDINGS])
        assert least[rate]["value"] == pytest.approx(float(np.exp(np.mean(logs))), rel=1e-12)
        assert least[f"spread_{rate}"]["value"] == pytest.approx(float(np.std(logs, ddof=1)),
                                                                  rel=1e-12)
        assert least[rate]["stderr"] is None and least[f"spread_{rate}"]["stderr"] is None
    assert any(warning.startswith("partial pooling: least squares fits each recording's rates")
               for warning in summary["warnings"])
