"""Tests of the fitting pipeline: spec -> least squares -> posterior -> result folder.

Expensive fits run once per module (module-scoped fixtures). The paper's frog spec is fitted as
shipped; the other fits use small specs written to temporary folders (16 walkers, at most 4000
steps, 3-4 varied parameters). Numbers are compared with independent references: the paper's values,
the truth a synthetic trace was made from, closed forms (the reachable-region boundary t_half =
r_min t_c with r_min from the three-equal-rates twitch, prior quantiles from scipy.stats) and the
literature CSV read with :mod:`csv`. Seeds are fixed and were chosen before the tests were run.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import brentq

import twitchfit
from spec_writers import STAGES, features_spec
from twitchfit import PAPER_PARAMETERS
from twitchfit.fit.pipeline import (
    FEASIBILITY_TOLERANCE_SD,
    FROM_PRIOR_WIDTH_RATIO,
    _check_feasibility,
    build_problem,
    run_fit,
)
from twitchfit.inputs.spec import FeaturesTarget, TraceTarget, load_spec
from twitchfit.inputs.traces import write_ddf, write_trace_csv
from twitchfit.model.closed_form import force as model_force
from twitchfit.model.synthetic import synthetic_twitch
from twitchfit.results.folder import read_summary_json as read_summary
from twitchfit.results.folder import write_result

ROOT = Path(__file__).resolve().parents[1]
FITS = ROOT / "fits"
FROG_SPEC = FITS / "frog_tibialis_10C.toml"
LITERATURE_CSV = ROOT / "data" / "literature_table1.csv"
PAPER = PAPER_PARAMETERS.as_dict()
#: The paper's twitch times read off its Fig. 5 (ms) and its k3 (1/ms).
PAPER_T_C, PAPER_T_HALF, PAPER_K3 = 36.2, 58.4, 0.0172
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Seeds of the synthetic traces (chosen in advance, not tuned).
CSV_NOISE_SEED = 20041001
DDF_NOISE_SEED = 20041002


def _minimum_ratio() -> float:
    """t_half/t_c of the three-equal-rates twitch F ~ x^2 exp(-x), x = k t: peak at x = 2, half at
    the root x > 2 of x^2 exp(-x) = 2 exp(-2); ratio (x - 2) / 2 (independent of twitchfit)."""
    x = brentq(lambda x: 2.0 * math.log(x) - x - (math.log(2.0) - 2.0), 2.0, 20.0, xtol=1e-15)
    return (x - 2.0) / 2.0


MINIMUM_RATIO = _minimum_ratio()  # 1.07796...


def _reject_constant(name):
    raise ValueError(f"not plain JSON: {name}")


def _plain_json(text: str):
    return json.loads(text, parse_constant=_reject_constant)


def _without_timings(value):
    """Drop timing fields (keys naming seconds or timings), recursively."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items()
                if not any(word in k.lower() for word in ("timing", "seconds", "elapsed"))}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _summary_text(result) -> str:
    """The summary as canonical JSON text (NaN spelled out, so that equal NaNs compare equal)."""
    return json.dumps(_without_timings(result.summary()), sort_keys=True, default=_plain_value)


def _plain_value(value):
    """NumPy scalars and arrays as Python values, for ``json.dumps(default=...)``."""
    return value.tolist() if hasattr(value, "tolist") else repr(value)


# -- small specs -----------------------------------------------------------------------------------

_RATES_WIDE = """
[parameters.k1]
value = 0.2
min = 0.001
max = 10.0
prior = { dist = "loguniform", lower = 0.001, upper = 10.0 }

[parameters.k2]
value = 0.05
min = 0.001
max = 10.0
prior = { dist = "loguniform", lower = 0.001, upper = 10.0 }

[parameters.k3]
value = 0.02
min = 0.001
max = 10.0
prior = { dist = "loguniform", lower = 0.001, upper = 10.0 }

[constraints]
order = ["k1", "k2", "k3"]
"""


def trace_spec(folder: Path, name: str, target: str, amplitude: float, max_steps: int) -> Path:
    """A trace spec varying k1, k2, k3 and amplitude with wide log-uniform priors; noise_sd
    known."""
    text = f'''name = "{name}"
title = "{name}"
model = "biomimetic"

[[targets]]
kind = "trace"
{target}
''' + _RATES_WIDE + f'''
[parameters.amplitude]
value = {amplitude}
min = 0.0001
max = 10.0
prior = {{ dist = "loguniform", lower = 0.0001, upper = 10.0 }}
''' + STAGES.format(n_starts=4, max_steps=max_steps, check_every=500)
    path = folder / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


# -- module fixtures: each expensive fit once ------------------------------------------------------

@pytest.fixture(scope="module")
def frog_result():
    return run_fit(FROG_SPEC, progress=False)


@pytest.fixture(scope="module")
def frog_folder(frog_result, tmp_path_factory):
    return write_result(frog_result, tmp_path_factory.mktemp("frog_out"))


@pytest.fixture(scope="module")
def small_specs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small_specs")
    return {
        "far": features_spec(folder, "infeasible_far", 53, 1, 52, 1),
        "near": features_spec(folder, "infeasible_near", 53, 5, 52, 5),
        "short": features_spec(folder, "short_chain", PAPER_T_C, 0.5, PAPER_T_HALF, 0.5,
                               max_steps=600, check_every=200),
    }


@pytest.fixture(scope="module")
def far_result(small_specs):
    return run_fit(small_specs["far"], progress=False)


@pytest.fixture(scope="module")
def near_result(small_specs):
    return run_fit(small_specs["near"], progress=False)


@pytest.fixture(scope="module")
def short_result(small_specs):
    return run_fit(small_specs["short"], progress=False)


@pytest.fixture(scope="module")
def csv_case(tmp_path_factory):
    """The paper's twitch at 1 kHz, 20 ms before the stimulus, noise sd 0.01 (seed
    CSV_NOISE_SEED)."""
    folder = tmp_path_factory.mktemp("csv_case")
    noise_sd = 0.01
    frame = synthetic_twitch(PAPER_PARAMETERS, sample_rate_hz=1000.0, duration_ms=300.0,
                             pre_stimulus_ms=20.0, noise_sd=noise_sd, seed=CSV_NOISE_SEED)
    data = write_trace_csv(frame, folder / "trace.csv")
    target = '''path = "trace.csv"
format = "csv"
time_column = "time_ms"
signal_column = "force"
stimulus_column = "stimulus"
time_unit = "ms"
signal = "force"
window = [0.0, 300.0]
noise_sd = 0.01'''
    spec = trace_spec(folder, "synthetic_csv", target, amplitude=0.02, max_steps=4000)
    truth = {"k1": PAPER["k1"], "k2": PAPER["k2"], "k3": PAPER["k3"],
             "amplitude": PAPER["p0"] * PAPER["k1_star"] * PAPER["k2_star"]}
    return {"result": run_fit(spec, progress=False), "truth": truth, "data": data, "spec": spec,
            "noise_sd": noise_sd, "scale": 1.0}


@pytest.fixture(scope="module")
def ddf_case(tmp_path_factory):
    """A 5 mN twitch on a 0.3 mN passive force, noise 0.05 mN, written as a DMC .ddf with
    calibration 2.5 mN/V and offset 0.1 V, 25 ms before the stimulus (seed DDF_NOISE_SEED)."""
    folder = tmp_path_factory.mktemp("ddf_case")
    scale, baseline, noise_sd = 5.0, 0.3, 0.05
    frame = synthetic_twitch(PAPER_PARAMETERS, sample_rate_hz=1000.0, duration_ms=300.0,
                             pre_stimulus_ms=25.0, noise_sd=noise_sd, scale=scale,
                             baseline=baseline, seed=DDF_NOISE_SEED)
    data = write_ddf(folder / "trace.ddf", frame["force"], frame["stimulus"], sample_rate_hz=1000.0,
                     units="mN", scale=2.5, offset=0.1)
    target = '''path = "trace.ddf"
format = "ddf"
signal = "force"
window = [0.0, 300.0]
noise_sd = 0.05'''
    spec = trace_spec(folder, "synthetic_ddf", target, amplitude=0.1, max_steps=2000)
    truth = {"k1": PAPER["k1"], "k2": PAPER["k2"], "k3": PAPER["k3"],
             "amplitude": scale * PAPER["p0"] * PAPER["k1_star"] * PAPER["k2_star"]}
    return {"result": run_fit(spec, progress=False), "truth": truth, "data": data, "spec": spec,
            "baseline": baseline, "noise_sd": noise_sd, "pre_stimulus_ms": 25.0}


# -- the paper's frog spec -------------------------------------------------------------------------

@pytest.mark.slow
def test_frog_status_and_convergence(frog_result):
    assert frog_result.status == "ok"
    assert frog_result.feasible is True
    assert frog_result.posterior is not None and frog_result.posterior.converged
    summary = frog_result.summary()
    assert summary["diagnostics"]["converged"] is True
    assert 0.1 <= summary["diagnostics"]["acceptance_fraction"] <= 0.9


@pytest.mark.slow
def test_frog_posterior_recovers_paper_k3(frog_result):
    """The paper's k3 = 0.0172 lies inside the 90 % interval and the median is within 10 % of it."""
    k3 = frog_result.summary()["posterior"]["parameters"]["k3"]
    assert k3["q05"] < PAPER_K3 < k3["q95"]
    assert abs(k3["median"] / PAPER_K3 - 1.0) < 0.10


@pytest.mark.slow
def test_frog_posterior_times_match_targets(frog_result):
    """Posterior medians of t_c and t_half within 0.3 ms of the targets 36.2 and 58.4 ms."""
    derived = frog_result.summary()["posterior"]["derived"]
    assert abs(derived["t_c"]["median"] - PAPER_T_C) < 0.3
    assert abs(derived["t_half"]["median"] - PAPER_T_HALF) < 0.3


@pytest.mark.slow
def test_frog_prior_versus_posterior(frog_result):
    """k3 comes from the data (width ratio small); k1 and k2 largely from their priors (ratio >
    0.5)."""
    summary = frog_result.summary()
    widths = summary["prior_vs_posterior"]
    assert widths["k3"]["width_ratio"] < 0.05 and widths["k3"]["from_prior"] is False
    for name in ("k1", "k2"):
        assert widths[name]["width_ratio"] > FROM_PRIOR_WIDTH_RATIO == 0.5
        assert widths[name]["from_prior"] is True
    # The prior quantiles are those of the spec's priors (scipy.stats as the reference) and the
    # ratio is the posterior's 90 % width over the prior's.
    for name, median in (("k1", 0.1578), ("k2", 0.0628)):
        prior = stats.lognorm(s=0.3, scale=median)
        assert widths[name]["prior_q05"] == pytest.approx(prior.ppf(0.05), rel=1e-6)
        assert widths[name]["prior_q95"] == pytest.approx(prior.ppf(0.95), rel=1e-6)
    prior_k3 = stats.loguniform(1e-4, 10.0)
    assert widths["k3"]["prior_q05"] == pytest.approx(prior_k3.ppf(0.05), rel=1e-6)
    assert widths["k3"]["prior_q95"] == pytest.approx(prior_k3.ppf(0.95), rel=1e-6)
    post = frog_result.posterior
    for j, name in enumerate(post.names):
        q05, q95 = np.quantile(post.samples[..., j].ravel(), [0.05, 0.95])
        ratio = (q95 - q05) / (widths[name]["prior_q95"] - widths[name]["prior_q05"])
        assert widths[name]["width_ratio"] == pytest.approx(ratio, rel=1e-9)


@pytest.mark.slow
def test_frog_identifiability_flags_undetermined_direction(frog_result):
    """Three observations (t_c, t_half, f_peak), four varied parameters: rank <= 3, a null
    direction."""
    summary = frog_result.summary()
    identifiability = summary["identifiability"]
    assert identifiability["n_data"] == 3
    assert identifiability["rank"] <= 3
    assert len(identifiability["undetermined"]) >= 1
    weights = identifiability["undetermined"][0]["weights"]
    assert set(weights) == {"k1", "k2", "k3", "amplitude"}
    assert any("comes from the prior" in warning for warning in summary["warnings"])


@pytest.mark.slow
def test_determinism_same_spec_same_numbers(frog_result):
    """The same spec and seeds twice give identical summaries and identical posterior draws."""
    again = run_fit(FROG_SPEC, progress=False)
    assert _summary_text(again) == _summary_text(frog_result)
    np.testing.assert_array_equal(again.posterior.samples, frog_result.posterior.samples)
    np.testing.assert_array_equal(again.least_squares.values, frog_result.least_squares.values)


# -- the result folder -----------------------------------------------------------------------------

@pytest.mark.slow
def test_summary_json_is_plain_and_complete(frog_folder, frog_result):
    text = (frog_folder / "summary.json").read_text(encoding="utf-8")
    summary = _plain_json(text)
    assert summary == read_summary(frog_folder)
    assert summary["name"] == "frog_tibialis_10C"
    assert summary["status"] == "ok"
    assert summary["feasible"] is True
    varied = ("k1", "k2", "k3", "amplitude")
    least = summary["least_squares"]
    for name in varied:
        assert set(least["parameters"][name]) >= {"value", "stderr"}
        assert isinstance(least["parameters"][name]["value"], float)
    for key in ("chisqr", "redchi", "aic", "bic"):
        assert key in least
    statistics = {"mean", "sd", "median", "q05", "q95"}
    for name in varied:
        entry = summary["posterior"]["parameters"][name]
        assert set(entry) >= statistics
        assert entry["q05"] <= entry["median"] <= entry["q95"]
    for name in ("t_c", "t_half", "f_peak", "impulse"):
        assert set(summary["posterior"]["derived"][name]) >= statistics
    diagnostics = summary["diagnostics"]
    for key in ("acceptance_fraction", "tau", "n_steps", "burn", "thin", "ess", "converged"):
        assert key in diagnostics
    assert set(diagnostics["tau"]) == set(varied) and set(diagnostics["ess"]) == set(varied)
    assert isinstance(summary["identifiability"], dict)
    assert isinstance(summary["warnings"], list)
    provenance = summary["provenance"]
    assert provenance["twitchfit_version"] == twitchfit.__version__
    assert provenance["mcmc_seed"] == 1234
    assert provenance["spec_sha256"] == hashlib.sha256(FROG_SPEC.read_bytes()).hexdigest()
    assert provenance["data_files"] == []  # a features spec reads no data file
    assert provenance["preprocessing"] == []
    assert summary["files"]["posterior"] == "posterior.nc"


@pytest.mark.slow
def test_posterior_netcdf_opens_with_arviz(frog_folder, frog_result):
    az = pytest.importorskip("arviz")
    data = az.from_netcdf(str(frog_folder / "posterior.nc"))
    post = frog_result.posterior
    n_draws, nwalkers, _ = post.samples.shape
    assert nwalkers == 32
    for j, name in enumerate(post.names):
        values = data.posterior[name].values
        assert values.shape == (nwalkers, n_draws)
        np.testing.assert_array_equal(values, post.samples[..., j].T)
    assert data.posterior["t_c"].values.shape == (nwalkers, n_draws)
    assert data.sample_stats["lp"].values.shape == (nwalkers, n_draws)
    assert data.attrs["spec_sha256"] == frog_result.spec.sha256
    assert int(data.attrs["seed"]) == 1234


@pytest.mark.slow
def test_figures_are_png(frog_folder):
    for name in ("fit.png", "corner.png", "chains.png"):
        path = frog_folder / name
        assert path.is_file() and path.stat().st_size > 1000
        assert path.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.slow
def test_rewriting_replaces_the_folder_whole(frog_result, far_result, tmp_path):
    """A second write replaces the folder: no stale files, no posterior left from the earlier
    result, no partial or old folders beside it."""
    folder = write_result(frog_result, tmp_path)
    (folder / "stale.txt").write_text("left over", encoding="utf-8")
    renamed = dataclasses.replace(far_result, spec=dataclasses.replace(far_result.spec,
                                                                       name=frog_result.spec.name))
    again = write_result(renamed, tmp_path)
    assert again == folder
    assert sorted(p.name for p in tmp_path.iterdir()) == [frog_result.spec.name]
    assert sorted(p.name for p in folder.iterdir()) == ["fit.png", "predictive.csv",
                                                        "summary.json"]
    summary = read_summary(folder)
    assert summary["status"] == "infeasible"
    assert summary["files"]["posterior"] is None


@pytest.mark.slow
def test_failed_write_leaves_the_old_folder_intact(frog_result, monkeypatch, tmp_path):
    """If writing fails half-way, the existing folder is untouched and no partial folder remains."""
    import twitchfit.plots

    folder = write_result(frog_result, tmp_path)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def broken(figure, path, **options):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(twitchfit.plots, "save_figure", broken)
    with pytest.raises(OSError):
        write_result(frog_result, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [frog_result.spec.name]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


# -- recovery from synthetic traces ----------------------------------------------------------------

@pytest.mark.slow
def test_recovery_from_synthetic_csv_trace(csv_case):
    """Posterior medians within 3 posterior sd of the truth; order constraint respected by every
    draw."""
    result, truth = csv_case["result"], csv_case["truth"]
    assert result.status in ("ok", "not_converged")
    posterior = result.summary()["posterior"]["parameters"]
    for name, true_value in truth.items():
        entry = posterior[name]
        assert abs(entry["median"] - true_value) < 3.0 * entry["sd"], (name, entry, true_value)
    samples = result.posterior.samples
    names = list(result.posterior.names)
    k1, k2, k3 = (samples[..., names.index(n)] for n in ("k1", "k2", "k3"))
    assert np.all(k1 >= k2) and np.all(k2 >= k3)


@pytest.mark.slow
def test_least_squares_chisqr_consistent_with_truth(csv_case):
    """chi2(truth) - chi2(optimum) in [0, 20) for 4 fitted parameters; chi2 at the optimum near n.

    chi2(truth) is computed here from the prepared data and the model force, independently of the
    objective; the prepared data are the CSV's samples after the stimulus, minus the pre-stimulus
    mean.
    """
    result = csv_case["result"]
    least = result.least_squares
    prepared = result.prepared.prepared_traces[0]
    time, signal = prepared.time_ms, prepared.signal
    truth_model = model_force(time, **PAPER) * csv_case["scale"]
    chi2_truth = float(np.sum(((truth_model - signal) / csv_case["noise_sd"]) ** 2))
    delta = chi2_truth - least.chisqr
    assert -1e-6 * chi2_truth <= delta < 20.0
    n = signal.size
    assert n == 301
    assert abs(least.chisqr - (n - 4)) < 4.0 * math.sqrt(2.0 * n)


@pytest.mark.slow
def test_csv_trace_provenance(csv_case):
    summary = csv_case["result"].summary()
    files = summary["provenance"]["data_files"]
    assert files == [{"path": str(csv_case["data"].resolve()),
                      "sha256": hashlib.sha256(csv_case["data"].read_bytes()).hexdigest()}]
    assert summary["provenance"]["spec_sha256"] == hashlib.sha256(
        csv_case["spec"].read_bytes()).hexdigest()


@pytest.mark.slow
def test_ddf_trace_fits_and_records_preprocessing(ddf_case):
    """A .ddf trace (calibration 2.5 mN/V, offset 0.1 V) fits, and provenance records stimulus (from
    the Stim column), baseline and window; the baseline in mN shows the calibration was applied."""
    result, truth = ddf_case["result"], ddf_case["truth"]
    assert result.status in ("ok", "not_converged")
    summary = result.summary()
    posterior = summary["posterior"]["parameters"]
    for name in ("k3", "amplitude"):
        assert abs(posterior[name]["median"] - truth[name]) < 3.0 * posterior[name]["sd"], name
    provenance = summary["provenance"]
    assert provenance["data_files"] == [
        {"path": str(ddf_case["data"].resolve()),
         "sha256": hashlib.sha256(ddf_case["data"].read_bytes()).hexdigest()}]
    (entry,) = provenance["preprocessing"]
    steps = entry["steps"]
    assert [step["step"] for step in steps] == ["stimulus", "baseline", "window"]
    stimulus, baseline, window = steps
    assert "Stim" in stimulus["from"]
    assert stimulus["time_ms"] == pytest.approx(ddf_case["pre_stimulus_ms"], abs=1e-9)
    # 25 pre-stimulus samples of sd 0.05 mN: the mean is within 4 sd / 5 = 0.04 mN of 0.3 mN.
    # Without the calibration it would be 0.22 V (or 0.12 / 0.55 with only one of scale, offset).
    assert baseline["n_samples"] == 25
    assert baseline["value"] == pytest.approx(ddf_case["baseline"],
                                              abs=4 * ddf_case["noise_sd"] / 5)
    assert (window["start_ms"], window["end_ms"], window["n_samples"]) == (0.0, 300.0, 301)
    target = summary["targets"][0]
    assert target["format"] == "ddf"
    assert target["data"]["unit"] == "mN"


@pytest.mark.slow
def test_ddf_summary_json_records_data_hash(ddf_case, tmp_path):
    folder = write_result(ddf_case["result"], tmp_path)
    written = _plain_json((folder / "summary.json").read_text(encoding="utf-8"))
    digest = hashlib.sha256(ddf_case["data"].read_bytes()).hexdigest()
    assert [entry["sha256"] for entry in written["provenance"]["data_files"]] == [digest]
    assert [s["step"] for s in written["provenance"]["preprocessing"][0]["steps"]] == [
        "stimulus", "baseline", "window"]
    assert written["provenance"]["spec_sha256"] == hashlib.sha256(
        ddf_case["spec"].read_bytes()).hexdigest()


# -- infeasible, not converged ---------------------------------------------------------------------

def _closest_on_boundary(t_c, t_half, t_c_sd, t_half_sd):
    """Closest point of the ray t_half = r_min t_c in spread units (orthogonal projection)."""
    direction = np.array([1.0 / t_c_sd, MINIMUM_RATIO / t_half_sd])
    point = np.array([t_c / t_c_sd, t_half / t_half_sd])
    s = point @ direction / (direction @ direction)
    distance = float(np.linalg.norm(point - s * direction))
    return s, MINIMUM_RATIO * s, distance


@pytest.mark.slow
def test_far_infeasible_target(far_result):
    """t_c 53 +- 1, t_half 52 +- 1 (ratio 0.98, 3.5 spreads outside): infeasible, no posterior."""
    closest_t_c, closest_t_half, distance = _closest_on_boundary(53, 52, 1, 1)
    assert distance > FEASIBILITY_TOLERANCE_SD
    assert far_result.status == "infeasible"
    assert far_result.feasible is False
    assert far_result.posterior is None
    summary = far_result.summary()
    assert summary["posterior"] is None and summary["diagnostics"] is None
    check = summary["feasibility"][0]
    assert check["closest_t_c"] == pytest.approx(closest_t_c, rel=1e-6)
    assert check["closest_t_half"] == pytest.approx(closest_t_half, rel=1e-6)
    assert check["distance_sd"] == pytest.approx(distance, rel=1e-6)
    named = [w for w in summary["warnings"] if "closest reachable twitch" in w]
    assert len(named) == 1
    found = re.search(r"t_c = ([0-9.]+) ms, t_half = ([0-9.]+) ms", named[0])
    assert found is not None
    assert float(found.group(1)) == pytest.approx(closest_t_c, abs=0.01)
    assert float(found.group(2)) == pytest.approx(closest_t_half, abs=0.01)
    assert any("no posterior" in w for w in summary["warnings"])
    # Least squares is the closest the model gets: the closest reachable twitch.
    derived = summary["least_squares_derived"]
    assert derived["t_c"] == pytest.approx(closest_t_c, abs=0.05)
    assert derived["t_half"] == pytest.approx(closest_t_half, abs=0.05)


@pytest.mark.slow
def test_near_infeasible_target_samples_closest_twitches(near_result):
    """Spreads 5/5 (0.7 spreads outside): still infeasible, but the posterior is sampled and the
    warnings say it describes the closest reachable twitches; every draw is reachable."""
    assert _closest_on_boundary(53, 52, 5, 5)[2] < FEASIBILITY_TOLERANCE_SD
    assert near_result.status == "infeasible"
    assert near_result.feasible is False
    assert near_result.posterior is not None
    summary = near_result.summary()
    assert summary["posterior"] is not None
    assert any("posterior describes the reachable twitches closest" in w
               for w in summary["warnings"])
    derived = near_result.posterior.derived
    ratio = derived["t_half"] / derived["t_c"]
    assert np.all(ratio >= MINIMUM_RATIO * (1 - 1e-9))


@pytest.mark.slow
def test_reachable_target_is_never_infeasible(short_result, tmp_path):
    assert short_result.feasible is True
    assert short_result.status != "infeasible"
    # Just inside the boundary with tiny spreads, and every reachable literature row.
    path = features_spec(tmp_path, "edge", 50.0, 0.01, 50.0 * MINIMUM_RATIO * (1 + 1e-6), 0.01)
    checks = _check_feasibility(build_problem(load_spec(path)).problem)
    assert checks[0]["feasible"] is True and checks[0]["within_tolerance"] is True


@pytest.mark.slow
def test_not_converged_status(short_result):
    """max_steps 600 with check_every 200: status not_converged, a warning, the posterior
    flagged."""
    assert short_result.status == "not_converged"
    assert short_result.posterior is not None and not short_result.posterior.converged
    summary = short_result.summary()
    assert summary["diagnostics"]["converged"] is False
    assert summary["diagnostics"]["n_steps"] == 600
    assert any(w.startswith("not converged") for w in summary["warnings"])


@pytest.mark.slow
def test_infeasible_summaries_are_plain_json(far_result, near_result, short_result, tmp_path):
    for result in (far_result, near_result, short_result):
        folder = write_result(result, tmp_path)
        summary = _plain_json((folder / "summary.json").read_text(encoding="utf-8"))
        assert summary["status"] == result.status


# -- the shipped specs -----------------------------------------------------------------------------

SPEC_FILES = sorted(FITS.glob("*.toml"))


def test_spec_files_exist():
    assert FROG_SPEC in SPEC_FILES
    assert len([p for p in SPEC_FILES if p.name.startswith("table1_")]) == 18


@pytest.mark.parametrize("path", SPEC_FILES, ids=[p.stem for p in SPEC_FILES])
def test_every_shipped_spec_loads_and_is_consistent(path):
    spec = load_spec(path)
    assert spec.name == path.stem
    assert spec.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    varied = [name for name, p in spec.parameters.items() if p.vary]
    assert varied
    for name in spec.constraints:
        assert name in spec.parameters and spec.parameters[name].vary
    for first, second in zip(spec.constraints[:-1], spec.constraints[1:]):
        assert spec.parameters[first].value >= spec.parameters[second].value
    assert spec.mcmc.nwalkers % 2 == 0 and spec.mcmc.nwalkers >= 2 * len(varied)
    assert spec.mcmc.check_every <= spec.mcmc.max_steps
    for name in varied:
        parameter = spec.parameters[name]
        assert parameter.prior is not None
        assert parameter.min <= parameter.value <= parameter.max
    for target in spec.targets:
        if isinstance(target, TraceTarget):
            assert target.path.is_file()
    prepared = build_problem(spec)
    problem = prepared.problem
    # The problem varies the spec's parameters, plus noise_ar1 with its default prior where a trace
    # got AR(1) noise without declaring it.
    parameters = prepared.parameters or spec.parameters
    assert problem.varied_names == tuple(name for name, p in parameters.items() if p.vary)
    added = {"noise_ar1"}
    if spec.pooling is not None:  # and the parameters a [pooling] mode adds (fit/pooling.py)
        from twitchfit.fit.pooling import pooled_parameters

        added |= set(pooled_parameters(spec.parameters, spec.pooling)) - set(spec.parameters)
    assert set(problem.varied_names) - set(varied) <= added
    assert np.isfinite(problem.log_posterior(problem.initial_coordinates()[None, :])[0])
    checks = _check_feasibility(problem)
    assert len(checks) == sum(isinstance(t, FeaturesTarget) for t in spec.targets)
    json.dumps(spec.summary(), allow_nan=False)


def _literature_rows():
    with LITERATURE_CSV.open(encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))


LITERATURE_ROWS = _literature_rows()


def _spread(row, column, value):
    text = row[column].strip()
    return float(text) if text and float(text) > 0 else 0.10 * value


@pytest.mark.parametrize("row", LITERATURE_ROWS, ids=[r["id"] for r in LITERATURE_ROWS])
def test_table1_spec_matches_literature_row(row):
    """Targets, spreads (reported, or 10 % assumed) and temperature equal the CSV row; priors are
    log-normal with the medians of the row's prior class (the paper's rates scaled to the class's
    typical contraction time, see tests/test_prior_classes.py); rows with t_half/t_c < r_min are
    flagged infeasible unless the onset's upper bound brings them in reach."""
    from twitchfit.inputs.literature import get_literature_row
    from twitchfit.inputs.prior_classes import class_for_row

    spec = load_spec(FITS / f"table1_{row['id']}.toml")
    (target,) = spec.targets
    t_c, t_half = float(row["t_c_ms"]), float(row["t_half_ms"])
    assert target.literature == row["id"]
    assert target.t_c == t_c and target.t_half == t_half
    assert target.t_c_sd == pytest.approx(_spread(row, "t_c_sd_ms", t_c), rel=1e-5)
    assert target.t_half_sd == pytest.approx(_spread(row, "t_half_sd_ms", t_half), rel=1e-5)
    temperature = 0.5 * (float(row["temp_min_c"]) + float(row["temp_max_c"]))
    assert spec.condition.temperature_c == pytest.approx(temperature)
    assert spec.condition.literature == row["id"]
    prior_class = class_for_row(get_literature_row(row["id"]))
    factor = 36.4290 / prior_class.typical_cascade_t_c_ms
    for name in ("k1", "k2", "k3"):
        prior = spec.parameters[name].prior.summary()
        assert prior["dist"] == "lognormal" and prior["sigma"] == prior_class.rate_sigma
        assert prior["median"] == pytest.approx(PAPER[name] * factor, rel=2e-5)
    onset = spec.parameters["onset"]
    assert onset.vary and onset.min == 0.0
    assert onset.max == pytest.approx(min(prior_class.onset_max_ms, t_c / 3.0), rel=1e-5)
    checks = _check_feasibility(build_problem(spec).problem)
    reachable = t_half / (t_c - onset.max) >= MINIMUM_RATIO
    assert checks[0]["feasible"] is reachable
    if reachable:
        assert checks[0]["within_tolerance"] is True


def test_table1_specs_are_what_the_script_makes():
    """fits/make_table1_specs.py re-makes every committed Table 1 spec byte for byte."""
    from twitchfit.inputs.literature import load_literature

    module_spec = importlib.util.spec_from_file_location("make_table1_specs",
                                                         FITS / "make_table1_specs.py")
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    for _, row in load_literature().iterrows():
        path = FITS / f"table1_{row['id']}.toml"
        assert module.spec_text(row) == path.read_text(encoding="utf-8"), path.name


def test_minimum_ratio_reference():
    from twitchfit.model.feasibility import MINIMUM_RATIO as library_value

    assert MINIMUM_RATIO == pytest.approx(1.07796, abs=1e-5)
    assert library_value == pytest.approx(MINIMUM_RATIO, rel=1e-12)
