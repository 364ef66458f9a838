"""Each linear model (chain_4, two_component, raikova, fuglevand) fitted through the same pipeline
as the cascade: from twitch times and from a synthetic trace of the model itself (seed 7, white
noise sd 0.01, 1 kHz), the trace fits then written, reported and exported to a database. Short
chains (600 to 1,000 steps of 16 walkers) keep the module within its budget: the multi-parameter
fits may end ``not_converged``, so the checks are that the posterior covers the truth (4
posterior sds, p < 1e-4 for a calibrated posterior) and reproduces the target times."""
from __future__ import annotations

import json
import re
from html import escape
from pathlib import Path

import numpy as np
import pytest

from spec_writers import CSV_TARGET, STAGES
from twitchfit.cli import main
from twitchfit.fit.pipeline import run_fit
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.registry import get_model
from twitchfit.model.synthetic import synthetic_twitch
from twitchfit.results.folder import write_result

pytestmark = pytest.mark.slow

TRACE_TARGET = {**CSV_TARGET, "noise": "white", "noise_sd": 0.01}


def _stages(max_steps: int) -> str:
    return STAGES.format(n_starts=4, max_steps=max_steps, check_every=500)


#: model -> (truth, {parameter: (start, min, max)} of the trace fit, order, trace max_steps).
CASES = {
    "fuglevand": ({"contraction_time": 42.0, "peak_force": 1.3},
                  {"contraction_time": (30.0, 1.0, 500.0), "peak_force": (0.5, 0.01, 10.0)},
                  None, 600),
    "raikova": ({"power": 3.0, "rate": 0.1, "peak_force": 1.3},
                {"power": (2.0, 0.1, 50.0), "rate": (0.05, 1e-3, 10.0),
                 "peak_force": (0.5, 0.01, 10.0)}, None, 600),
    "chain_4": ({"rate_1": 0.3, "rate_2": 0.15, "rate_3": 0.08, "rate_4": 0.03,
                 "amplitude": 1e-3},
                {"rate_1": (0.2, 1e-3, 10.0), "rate_2": (0.1, 1e-3, 10.0),
                 "rate_3": (0.06, 1e-3, 10.0), "rate_4": (0.02, 1e-3, 10.0),
                 "amplitude": (5e-4, 1e-8, 1.0)},
                ["rate_1", "rate_2", "rate_3", "rate_4"], 1000),
    "two_component": ({"k1": 0.16, "k2": 0.063, "k3_fast": 0.05, "k3_slow": 0.008,
                       "amplitude_fast": 0.01, "amplitude_slow": 0.004},
                      {"k1": (0.1, 1e-3, 10.0), "k2": (0.05, 1e-3, 10.0),
                       "k3_fast": (0.03, 1e-4, 10.0), "k3_slow": (0.01, 1e-4, 10.0),
                       "amplitude_fast": (0.01, 1e-5, 1.0), "amplitude_slow": (0.01, 1e-5, 1.0)},
                      ["k1", "k2", "k3_fast", "k3_slow"], 1000),
}


def _parameter(name, value, low=None, high=None, prior=None) -> str:
    text = f"\n[parameters.{name}]\nvalue = {value!r}\n"
    if low is None:
        return text + "vary = false\n"
    prior = prior or f'{{ dist = "loguniform", lower = {low!r}, upper = {high!r} }}'
    return text + f"min = {low!r}\nmax = {high!r}\nprior = {prior}\n"


def _head(name, model) -> str:
    return f'name = "{name}"\ntitle = "{name}"\nmodel = "{model}"\n'


def _order(order) -> str:
    return f"\n[constraints]\norder = {json.dumps(order)}\n" if order else ""


def trace_spec(folder: Path, model: str) -> Path:
    truth, bounds, order, max_steps = CASES[model]
    frame = synthetic_twitch(truth, model=model, sample_rate_hz=1000.0, duration_ms=300.0,
                             pre_stimulus_ms=20.0, noise_sd=0.01, seed=7)
    write_trace_csv(frame, folder / f"{model}.csv")
    target = {"kind": "trace", "path": f"{model}.csv", **TRACE_TARGET}
    text = _head(f"{model}_trace", model) + "\n[[targets]]\n" + "".join(
        f"{key} = {json.dumps(value)}\n" for key, value in target.items())
    text += "".join(_parameter(name, *bound) for name, bound in bounds.items())
    path = folder / f"{model}_trace.toml"
    path.write_text(text + _order(order) + _stages(max_steps))
    return path


def times_spec(folder: Path, model: str) -> tuple[Path, dict]:
    """A features target at the truth's own times (spreads 2 % of each); the shape parameters
    varied with log-normal priors (sigma 0.5) around the model's reference shape for those
    times, the force scale fixed."""
    truth, bounds, order, _ = CASES[model]
    instance = get_model(model)
    features = instance.shape_features({name: np.array([value]) for name, value in truth.items()})
    t_c, t_half = float(features["t_c"][0]), float(features["t_half"][0])
    text = _head(f"{model}_times", model) + (
        f'\n[[targets]]\nkind = "features"\nt_c = {t_c!r}\nt_c_sd = {0.02 * t_c!r}\n'
        f"t_half = {t_half!r}\nt_half_sd = {0.02 * t_half!r}\n")
    reference = instance.reference_values(t_c, t_half)
    for name, (_, low, high) in bounds.items():
        if name in reference:
            median = reference[name]
            text += _parameter(name, median, low, high,
                               f'{{ dist = "lognormal", median = {median!r}, sigma = 0.5 }}')
        else:
            text += _parameter(name, truth[name])
    path = folder / f"{model}_times.toml"
    path.write_text(text + _order(order) + _stages(600))
    return path, {"t_c": t_c, "t_half": t_half}


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    folder = tmp_path_factory.mktemp("linear_fits")
    out = folder / "results"
    results = {}
    for model in CASES:
        trace = run_fit(trace_spec(folder, model), progress=False)
        write_result(trace, out)
        spec, times = times_spec(folder, model)
        timed = run_fit(spec, progress=False)
        results[model] = {"trace": trace.summary(), "times": timed.summary(), "target": times}
    return {"results": results, "out": out, "folder": folder}


def _covers(stats, value, width=4.0) -> bool:
    return abs(stats["mean"] - value) < width * stats["sd"]


@pytest.mark.parametrize("model", list(CASES))
def test_trace_fit_recovers_the_generating_parameters(fits, model):
    summary = fits["results"][model]["trace"]
    assert summary["model"] == model
    assert summary["status"] in ("ok", "not_converged")
    for name, value in CASES[model][0].items():
        assert _covers(summary["posterior"]["parameters"][name], value), name


@pytest.mark.parametrize("model", list(CASES))
def test_times_fit_reproduces_the_target_times(fits, model):
    """The posterior of t_c and t_half covers the target (4 sds of the posterior plus the
    target's spread: the times are matched, whatever the prior does with the rest)."""
    case = fits["results"][model]
    summary = case["times"]
    assert summary["status"] in ("ok", "not_converged")
    assert summary["feasibility"][0]["feasible"]
    for name in ("t_c", "t_half"):
        stats = summary["posterior"]["derived"][name]
        assert abs(stats["mean"] - case["target"][name]) < 4 * stats["sd"] + 0.02 * case[
            "target"][name], name


def test_reports_and_database_name_each_models_parameters(fits, capsys):
    """Every fit's report names its model's parameters and meanings and nothing of another
    model; the database export holds each parameter's posterior mean."""
    out = fits["out"]
    for model in CASES:
        folder = out / f"{model}_trace"
        assert main(["report", str(folder)]) == 0
        html = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "",
                      (folder / "report.html").read_text())
        for info in get_model(model).parameters:
            assert info.name in html and escape(info.meaning) in html, (model, info.name)
        if model != "two_component":
            assert not re.search(r"\bk[123]\b", html), model
    database = fits["folder"] / "fits.sqlite"
    assert main(["export", str(out), "--db", str(database)]) == 0
    from twitchfit.results import database as db

    table = db.parameters_table(f"sqlite:///{database}", statistic="mean", wide=True)
    table = table.set_index("name")
    for model in CASES:
        summary = fits["results"][model]["trace"]
        for name in CASES[model][0]:
            assert table.loc[f"{model}_trace", name] == pytest.approx(
                summary["posterior"]["parameters"][name]["mean"], rel=1e-12)
    capsys.readouterr()
