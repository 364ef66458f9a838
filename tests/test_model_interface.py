"""A twitch model defined here, registered, and fitted, reported and exported without any other
module knowing of it: the model interface (twitchfit.model.base) is the only place a model lives.

The model is Fuglevand, Winter & Patla's (1993) twitch ``F(t) = P (t / T) exp(1 - t / T)``:
contraction time T (ms) and peak force P. Its features follow by hand: the peak is at t = T with F =
P; the half point on the decay is at ``x_h T`` with ``x_h > 1`` the root of ``x exp(1 - x) = 1/2``,
so ``t_half = (x_h - 1) T``; the impulse is ``e P T``.
"""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from twitchfit.cli import main
from twitchfit.model.base import ModelDefinitionError, ParameterInfo, Reachability, TwitchModel
from twitchfit.model.registry import get_model, model_names, register_model, unregister_model

#: x_h > 1 with x_h exp(1 - x_h) = 1/2.
HALF_POINT = brentq(lambda x: x * math.exp(1.0 - x) - 0.5, 1.0 + 1e-12, 20.0, xtol=1e-15)
RATIO = HALF_POINT - 1.0


class Fuglevand(TwitchModel):
    """``F(t) = P (t / T) exp(1 - t / T)`` (Fuglevand et al. 1993)."""

    name = "fuglevand_test"
    title = "critically damped second-order twitch (Fuglevand et al. 1993)"
    short_title = "Fuglevand twitch"
    equations = "F(t) = P (t / T) exp(1 - t / T)"
    parameters = (
        ParameterInfo("contraction_time", "ms", "time from the start of the twitch to its peak"),
        ParameterInfo("peak_force", "model force units", "peak force"),
    )
    symmetric = {"force": frozenset()}

    def check_declared(self, declared, signals):
        if "contraction_time" not in declared:
            raise ModelDefinitionError("contraction_time must be declared",
                                       "parameters.contraction_time")

    def defaults(self):
        return {"peak_force": 1.0}

    def gain(self, values, signal="force"):
        return values["peak_force"]

    def shape_matrix(self, time, values, onset, signal="force"):
        onset = np.atleast_1d(onset)
        period = np.broadcast_to(values["contraction_time"], onset.shape)[:, None]
        x = np.clip(np.asarray(time)[None, :] - onset[:, None], 0.0, None) / period
        return x * np.exp(1.0 - x)

    def shape_features(self, values):
        period = np.asarray(values["contraction_time"], dtype=float)
        return {"t_c": period, "t_half": RATIO * period, "f_peak": np.ones_like(period),
                "impulse": math.e * period}

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None):
        # The reachable set is the ray t_half = RATIO t_c; distance in spreads to its nearest point.
        sx, sy = (t_c_sd or 1.0), (t_half_sd or 1.0)
        u, v = t_c / sx, t_half / sy
        dx, dy = 1.0 / sx, RATIO / sy
        scale = (u * dx + v * dy) / (dx * dx + dy * dy)
        distance = math.hypot(u - scale * dx, v - scale * dy)
        feasible = distance < 1e-9
        summary = {"feasible": feasible, "ratio": t_half / t_c, "minimum_ratio": RATIO,
                   "closest_t_c": scale, "closest_t_half": RATIO * scale, "distance_sd": distance}
        return Reachability(feasible, summary, f"distance {distance:.3g} spreads from the ray",
                            distance)

    def reachable_boundary(self):
        return (RATIO, RATIO)


@pytest.fixture()
def fuglevand():
    model = register_model(Fuglevand())
    yield model
    unregister_model(model.name)


def test_hand_derived_features_match_the_shape(fuglevand):
    """The model's stated features against the shape it computes, by root finding and quadrature."""
    period = 37.0
    values = {"contraction_time": np.array([period]), "peak_force": np.array([2.0])}
    features = fuglevand.shape_features(values)

    def shape(t):
        return float(fuglevand.shape_matrix(np.array([t]), values, np.array([0.0]))[0, 0])

    assert shape(period) == pytest.approx(1.0, rel=1e-15)
    half = brentq(lambda t: shape(t) - 0.5, period, 20 * period, xtol=1e-12)
    assert features["t_half"][0] == pytest.approx(half - period, rel=1e-10)
    assert features["impulse"][0] == pytest.approx(quad(shape, 0, 60 * period, limit=200)[0],
                                                   rel=1e-8)


def test_registry_lists_the_builtin_and_the_registered_model(fuglevand):
    assert "biomimetic" in model_names() and fuglevand.name in model_names()
    assert get_model(fuglevand.name) is fuglevand
    with pytest.raises(ValueError):
        register_model(Fuglevand())  # a second object under the same name


SPEC = '''name = "fuglevand_trace"
title = "A Fuglevand twitch recovered from a trace"
model = "fuglevand_test"

[[targets]]
kind = "trace"
path = "trace.csv"
format = "csv"
time_column = "time_ms"
signal_column = "force"
stimulus_column = "stimulus"
time_unit = "ms"
signal = "force"
noise_sd = 0.01

[parameters.contraction_time]
value = 30.0
min = 1.0
max = 500.0
prior = {{ dist = "loguniform", lower = 1.0, upper = 500.0 }}

[parameters.peak_force]
value = 0.5
min = 0.01
max = 10.0
prior = {{ dist = "loguniform", lower = 0.01, upper = 10.0 }}

[least_squares]
n_starts = 4
seed = 1

[mcmc]
nwalkers = 16
max_steps = {max_steps}
seed = 1234
check_every = 500
tau_rtol = 0.05
progress = false
'''


def test_a_model_defined_here_is_fitted_reported_and_exported(fuglevand, tmp_path, capsys):
    """Fit a noisy Fuglevand trace through the CLI, then report and export it: the posterior covers
    the truth, the report names the model's own parameters and meanings, and the database holds
    them."""
    truth = {"contraction_time": 42.0, "peak_force": 1.3}
    rng = np.random.default_rng(7)
    time = np.arange(-20.0, 300.0, 1.0)
    x = np.clip(time, 0.0, None) / truth["contraction_time"]
    force = truth["peak_force"] * x * np.exp(1.0 - x) + 0.01 * rng.standard_normal(time.size)
    stimulus = (time == 0.0).astype(int)
    rows = "\n".join(f"{t:g},{f:.9f},{s}" for t, f, s in zip(time, force, stimulus))
    (tmp_path / "trace.csv").write_text("time_ms,force,stimulus\n" + rows + "\n")
    spec = tmp_path / "fuglevand.toml"
    spec.write_text(SPEC.format(max_steps=20000))

    out = tmp_path / "results"
    assert main(["fit", str(spec), "--out", str(out)]) == 0
    folder = out / "fuglevand_trace"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["model"] == "fuglevand_test"
    assert summary["status"] == "ok"
    for name, value in truth.items():
        stats = summary["posterior"]["parameters"][name]
        # 4 posterior sds: a failure is a wrong fit, not chance (p < 1e-4 for a calibrated
        # posterior).
        assert abs(stats["mean"] - value) < 4 * stats["sd"], (name, stats)
    t_c = summary["posterior"]["derived"]["t_c"]
    assert t_c["q05"] <= truth["contraction_time"] <= t_c["q95"] or abs(
        t_c["mean"] - truth["contraction_time"]) < 4 * t_c["sd"]
    assert summary["units"]["parameters"]["contraction_time"] == "ms"

    assert main(["report", str(folder)]) == 0
    html = (folder / "report.html").read_text()
    assert "contraction_time" in html and "time from the start of the twitch to its peak" in html
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", html)  # the figures' bytes aside
    assert not re.search(r"\bk[123]\b", text)  # nothing of the cascade leaks into this report

    database = tmp_path / "params.sqlite"
    assert main(["export", str(out), "--db", str(database)]) == 0
    from twitchfit.results import database as db

    table = db.parameters_table(f"sqlite:///{database}", statistic="mean", wide=True)
    assert table.loc[0, "contraction_time"] == pytest.approx(
        summary["posterior"]["parameters"]["contraction_time"]["mean"], rel=1e-12)
    capsys.readouterr()


def test_a_spec_names_only_the_models_parameters(fuglevand, tmp_path, capsys):
    """The spec reader takes the vocabulary from the model: a cascade rate is unknown to it."""
    spec = tmp_path / "bad.toml"
    spec.write_text(SPEC.format(max_steps=100).replace("[parameters.peak_force]",
                                                       "[parameters.k1]"))
    (tmp_path / "trace.csv").write_text("time_ms,force,stimulus\n0,0,1\n1,1,0\n")
    assert main(["fit", str(spec), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "parameters.k1" in error[0] and "contraction_time" in error[0]


def test_cascade_train_is_the_ode_with_a_release_at_every_stimulus():
    """A train of stimuli: each adds p0 to the permeability P. The model's train prediction
    (superposition of the exact twitch) against scipy's Radau solution of the ODEs, restarted at
    each stimulus, at rtol 1e-11; agreement to 1e-8 relative to the peak."""
    from scipy.integrate import solve_ivp

    from twitchfit.model.parameters import PAPER_PARAMETERS

    cascade = get_model("biomimetic")
    values = cascade.complete(PAPER_PARAMETERS.as_dict())
    k1, k1s, k2, k2s, k3 = (values[name] for name in ("k1", "k1_star", "k2", "k2_star", "k3"))
    stimuli = [0.0, 25.0, 40.0, 90.0]
    time = np.linspace(0.0, 300.0, 601)
    predicted = cascade.gain(values) * cascade.train_matrix(time, values, np.array([0.0]),
                                                            stimuli)[0]

    def rhs(_, x):
        return [-k1 * x[0], k1s * x[0] - k2 * x[1], k2s * x[1] - k3 * x[2]]

    state = np.zeros(3)
    reference = np.zeros_like(time)
    edges = stimuli + [time[-1] + 1.0]
    for start, stop in zip(edges[:-1], edges[1:]):
        state = state + np.array([values["p0"], 0.0, 0.0])
        inside = (time >= start) & (time < stop)
        solution = solve_ivp(rhs, (start, stop), state, method="Radau", rtol=1e-11, atol=1e-14,
                             t_eval=time[inside], dense_output=True)
        reference[inside] = solution.y[2]
        state = solution.sol(stop)
    assert np.max(np.abs(predicted - reference)) < 1e-8 * np.max(reference)
