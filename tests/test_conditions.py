"""Multi-condition specs: the temperature model per rate, the spec's [temperature] table, the
objective of targets at several temperatures, and ``twitchfit predict``."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from twitchfit.cli.main import main
from twitchfit.errors import SpecError
from twitchfit.fit.conditions import TemperatureProblem
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.model.registry import get_model
from twitchfit.model.temperature import (
    GAS_CONSTANT,
    at_temperature,
    q10_from_activation_energy,
    rate_names,
    temperature_factor,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "fits" / "frog_anterior_tibialis_temperature.toml"
MODEL = get_model("biomimetic")
RATES = rate_names(MODEL)
#: The paper's parameters (its Fig. 5), by the model's own names.
PAPER = dict(zip(MODEL.parameter_names, (0.1578, 0.29, 0.0628, 0.0572, 0.0172, 1.0)))


def _paper_values():
    values = {name: PAPER[name] for name in MODEL.parameter_names if name in PAPER}
    return MODEL.complete(values)


# -- the temperature model ---------------------------------------------------------------------

def test_q10_factor_is_q10_per_ten_degrees():
    assert temperature_factor("q10", 2.5, 20.0, 10.0) == pytest.approx(2.5, rel=1e-15)
    assert temperature_factor("q10", 2.5, 0.0, 10.0) == pytest.approx(0.4, rel=1e-15)
    assert temperature_factor("q10", 3.0, 15.0, 10.0) == pytest.approx(math.sqrt(3.0), rel=1e-15)


def test_arrhenius_factor_against_the_formula_by_hand():
    """E_a 66 kJ/mol from 10 to 20 °C: exp(66 / R (1/283.15 - 1/293.15)) = 2.6 (Stein et al.'s
    twitch contraction enthalpy, whose Q10 LITERATURE.md gives as about 2.4)."""
    by_hand = math.exp(66.0 / 8.314462618e-3 * (1.0 / 283.15 - 1.0 / 293.15))
    assert temperature_factor("arrhenius", 66.0, 20.0, 10.0) == pytest.approx(by_hand, rel=1e-14)
    assert q10_from_activation_energy(66.0, 10.0) == pytest.approx(by_hand, rel=1e-14)
    assert 2.4 < by_hand < 2.7
    assert GAS_CONSTANT == pytest.approx(8.314462618e-3, rel=1e-12)


def test_one_q10_for_all_rates_keeps_the_twitch_shape():
    """Proof: the force is F(t) = A t^2 e[-k1 t, -k2 t, -k3 t], a divided difference of exp at
    the nodes -k_i t, with A = p0 k1* k2*. With every rate times s the nodes at time t are the old
    nodes at time s t, so F_s(t) = A t^2 e[-k (s t)] = F(s t) / s^2 (times s^2 more where k1* and
    k2* are scaled too): the old twitch on the clock s t, times a constant. A constant factor moves
    neither the peak nor the half-relaxation point, so t_c and t_half are both divided by s and
    t_half / t_c is unchanged. Checked here on the exact features, s = Q10^((T - T_ref)/10), at 0,
    4.5 and 25 °C, against the hand values t(T) = t(T_ref) / s."""
    reference = MODEL.shape_features(_paper_values())
    coefficients = dict.fromkeys(RATES, "q10")
    for temperature in (0.0, 4.5, 25.0):
        values = {**_paper_values(), "q10": 2.3}
        moved = MODEL.complete(at_temperature(
            {k: v for k, v in values.items() if k != "amplitude"}, coefficients, "q10",
            temperature, 10.0))
        features = MODEL.shape_features(moved)
        scale = 2.3 ** ((temperature - 10.0) / 10.0)
        assert features["t_c"] == pytest.approx(reference["t_c"] / scale, rel=1e-11)
        assert features["t_half"] == pytest.approx(reference["t_half"] / scale, rel=1e-11)
        assert (features["t_half"] / features["t_c"]
                == pytest.approx(reference["t_half"] / reference["t_c"], rel=1e-11))


def test_separate_q10s_change_the_twitch_shape():
    """A larger Q10 of the force relaxation rate than of the calcium rates: on cooling the force
    decays relatively more slowly, and t_half / t_c grows (here by more than 10 % at 0 °C)."""
    slowest = RATES[-1]  # the model's last rate, the force relaxation of the cascade
    coefficients = {rate: f"q10_{rate}" for rate in RATES}
    values = dict(PAPER)
    values.update({f"q10_{rate}": 2.0 for rate in RATES})
    values[f"q10_{slowest}"] = 4.0
    reference = MODEL.shape_features(MODEL.complete(dict(values)))
    cold = MODEL.shape_features(MODEL.complete(at_temperature(values, coefficients, "q10", 0.0,
                                                              10.0)))
    ratio_reference = reference["t_half"] / reference["t_c"]
    ratio_cold = cold["t_half"] / cold["t_c"]
    assert ratio_cold > 1.10 * ratio_reference


# -- specs ---------------------------------------------------------------------------------------

_RATE_TABLES = "".join(
    f"[parameters.{rate}]\nvalue = {PAPER[rate]}\nmin = 0.0001\nmax = 50.0\n"
    f"prior = {{ dist = \"lognormal\", median = {PAPER[rate]}, sigma = 1 }}\n\n"
    for rate in (RATES[0], RATES[2], RATES[4]))
_FIXED = "".join(f"[parameters.{name}]\nvalue = {PAPER[name]}\nvary = false\n\n"
                 for name in (RATES[1], RATES[3], "p0"))
_Q10 = "".join(f"[parameters.q10_{rate}]\nvalue = 2.5\nmin = 1.0\nmax = 10.0\n"
               "prior = { dist = \"lognormal\", median = 2.5, sigma = 0.4 }\n\n"
               for rate in (RATES[0], RATES[2], RATES[4]))
_ORDER = ", ".join(f'"{rate}"' for rate in (RATES[0], RATES[2], RATES[4]))


def _spec_text(temperature="[temperature]\nreference_c = 10.0\n", q10=_Q10, targets=None,
               mcmc="") -> str:
    targets = targets if targets is not None else (
        '[[targets]]\nkind = "features"\nt_c = 50.0\nt_c_sd = 2.0\nt_half = 75.0\n'
        't_half_sd = 3.0\ntemperature_c = 5.0\n\n'
        '[[targets]]\nkind = "features"\nt_c = 30.0\nt_c_sd = 2.0\nt_half = 40.0\n'
        't_half_sd = 3.0\ntemperature_c = 15.0\n\n')
    return (f'name = "two_temperatures"\ntitle = "t"\nmodel = "biomimetic"\n\n{temperature}\n'
            f"{targets}{_RATE_TABLES}{_FIXED}{q10}[constraints]\norder = [{_ORDER}]\n\n{mcmc}")


def _write(tmp_path, text) -> Path:
    path = tmp_path / "two_temperatures.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_spec_reads_temperatures_and_coefficients(tmp_path):
    spec = load_spec(_write(tmp_path, _spec_text()))
    temperature = spec.temperature
    assert temperature.reference_c == 10.0 and temperature.form == "q10"
    # the default rates: the varied ones (the fixed k1_star, k2_star keep their value)
    assert temperature.rates == (RATES[0], RATES[2], RATES[4])
    assert temperature.coefficients == {rate: f"q10_{rate}" for rate in temperature.rates}
    assert temperature.target_temperatures == (5.0, 15.0)
    assert spec.summary()["temperature"]["target_temperatures_c"] == [5.0, 15.0]


def test_literature_target_takes_the_middle_of_its_temperatures():
    spec = load_spec(SHIPPED)
    assert spec.temperature.target_temperatures == (3.0, 4.5, 5.5)


@pytest.mark.parametrize("text, field", [
    (_spec_text(temperature=""), "targets[0].temperature_c"),
    (_spec_text(temperature="[temperature]\nreference_c = 10.0\nrates = [\"onset\"]\n"),
     "temperature.rates"),
    (_spec_text(temperature="[temperature]\nreference_c = 10.0\nform = \"eyring\"\n"),
     "temperature.form"),
    (_spec_text(temperature="[temperature]\nreference_c = 400.0\n"), "temperature.reference_c"),
    (_spec_text(temperature="[temperature]\nreference_c = 10.0\nshared = true\n"),
     f"parameters.q10_{RATES[0]}"),
    (_spec_text(q10=_Q10.split("\n\n", 1)[1]), f"parameters.q10_{RATES[0]}"),
    (_spec_text(temperature="[temperature]\nreference_c = 10.0\nslope = 1\n"),
     "temperature.slope"),
])
def test_bad_temperature_specs_name_the_key(tmp_path, text, field):
    with pytest.raises(SpecError) as caught:
        load_spec(_write(tmp_path, text))
    fields = [getattr(error, "field", None) for error in getattr(caught.value, "errors", [])]
    assert field in [caught.value.field, *fields], caught.value.one_line()


def test_bad_spec_is_one_line_and_status_2(tmp_path, capsys):
    path = _write(tmp_path, _spec_text(temperature="[temperature]\nreference_c = \"warm\"\n"))
    assert main(["fit", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "temperature.reference_c" in err[0]
    assert not (tmp_path / "out").exists()


# -- the objective -------------------------------------------------------------------------------

def test_each_target_is_predicted_at_its_temperature(tmp_path):
    """The predicted features of each target equal the exact features at k_i Q10_i^((T-10)/10),
    computed here by hand from the rates."""
    from twitchfit.model.features import twitch_features

    problem = build_problem(load_spec(_write(tmp_path, _spec_text()))).problem
    assert isinstance(problem, TemperatureProblem)
    names = problem.varied_names
    theta = np.array([[0.2, 0.05, 0.01, 1.8, 2.6, 4.1]])
    assert names == (RATES[0], RATES[2], RATES[4], *(f"q10_{r}" for r in names[:3]))
    full = problem.full_parameters(theta)
    for target, predicted in zip(problem.features, problem.features_per_target(full)):
        temperature = problem.target_temperatures[target.label]
        moved = {name: theta[0, j] * theta[0, j + 3] ** ((temperature - 10.0) / 10.0)
                 for j, name in enumerate(names[:3])}
        moved.update({name: PAPER[name] for name in (RATES[1], RATES[3], "p0")})
        expected = twitch_features(**moved)
        assert predicted["t_c"][0] == pytest.approx(float(expected.t_c), rel=1e-12)
        assert predicted["t_half"][0] == pytest.approx(float(expected.t_half), rel=1e-12)
    # the Q10 of the twitch times at the reference (t(10) / t(20)), by hand
    derived = problem.derived(theta)
    warm = {name: theta[0, j] * theta[0, j + 3] for j, name in enumerate(names[:3])}
    warm.update({name: PAPER[name] for name in (RATES[1], RATES[3], "p0")})
    cold = dict(zip(names[:3], theta[0, :3]), **{name: PAPER[name]
                                                 for name in (RATES[1], RATES[3], "p0")})
    hot, reference = twitch_features(**warm), twitch_features(**cold)
    assert derived["t_c_q10"][0] == pytest.approx(float(reference.t_c / hot.t_c), rel=1e-12)
    assert derived["t_half_q10"][0] == pytest.approx(float(reference.t_half / hot.t_half),
                                                     rel=1e-12)


def test_log_likelihood_is_the_sum_over_targets_at_their_temperatures(tmp_path):
    from twitchfit.model.features import twitch_features

    problem = build_problem(load_spec(_write(tmp_path, _spec_text()))).problem
    theta = np.array([0.2, 0.05, 0.01, 1.8, 2.6, 4.1])
    expected = 0.0
    for target, temperature in zip(problem.features, (5.0, 15.0)):
        moved = {name: theta[j] * theta[j + 3] ** ((temperature - 10.0) / 10.0)
                 for j, name in enumerate(problem.varied_names[:3])}
        moved.update({name: PAPER[name] for name in (RATES[1], RATES[3], "p0")})
        features = twitch_features(**moved)
        for value, observed, spread in ((features.t_c, target.t_c, target.t_c_sd),
                                        (features.t_half, target.t_half, target.t_half_sd)):
            expected += (-0.5 * ((float(value) - observed) / spread) ** 2
                         - math.log(spread) - 0.5 * math.log(2 * math.pi))
    assert problem.log_likelihood(theta[None, :])[0] == pytest.approx(expected, rel=1e-12)


# -- predict -------------------------------------------------------------------------------------

_SHORT_MCMC = ("[least_squares]\nn_starts = 2\n\n[mcmc]\nnwalkers = 14\nmax_steps = 500\n"
               "seed = 7\ncheck_every = 250\nprogress = false\n")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("temperature")
    path = folder / "two_temperatures.toml"
    path.write_text(_spec_text(mcmc=_SHORT_MCMC), encoding="utf-8")
    return run_fit(path).write(folder / "results")


@pytest.mark.slow
def test_predict_json_matches_the_posterior_moved_by_hand(fitted, capsys):
    """``predict --json`` at 12 °C: its t_c median equals that of t_c computed here from every
    posterior draw of posterior.nc, moved to 12 °C by k Q10^(0.2); it covers the targets the fit
    was made from at their own temperatures."""
    import xarray as xr

    from twitchfit.model.features import twitch_features

    assert main(["predict", str(fitted), "--temperature", "12", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload["t_c"]) >= {"mean", "sd", "median", "q05", "q95"}
    assert set(payload["t_half"]) >= {"mean", "sd", "median", "q05", "q95"}
    with xr.open_dataset(fitted / "posterior.nc", engine="h5netcdf", group="posterior") as data:
        draws = {name: data[name].values.ravel() for name in data.data_vars}
    rates = (RATES[0], RATES[2], RATES[4])
    moved = {rate: draws[rate] * draws[f"q10_{rate}"] ** 0.2 for rate in rates}
    moved.update({name: PAPER[name] for name in (RATES[1], RATES[3], "p0")})
    t_c = np.asarray(twitch_features(**moved).t_c)
    assert payload["t_c"]["median"] == pytest.approx(float(np.median(t_c)), rel=1e-9)
    assert payload["rates"][rates[0]]["mean"] == pytest.approx(float(np.mean(moved[rates[0]])),
                                                               rel=1e-9)
    for temperature, t_c_target, t_half_target in ((5, 50.0, 75.0), (15, 30.0, 40.0)):
        assert main(["predict", str(fitted), "--temperature", str(temperature), "--json"]) == 0
        at = json.loads(capsys.readouterr().out)
        # the 90 % interval of the model, widened by the targets' spreads (2 and 3 ms)
        assert at["t_c"]["q05"] - 2 * 2.0 <= t_c_target <= at["t_c"]["q95"] + 2 * 2.0
        assert at["t_half"]["q05"] - 2 * 3.0 <= t_half_target <= at["t_half"]["q95"] + 2 * 3.0


@pytest.mark.slow
def test_index_draws_the_temperature_models_curves(fitted):
    """The interactive index's t_c and t_half against temperature carry the fit's predictive
    curve: at each temperature the 5/50/95 % of t_c over 400 posterior draws, within sampling
    error of the same quantiles over every draw moved there by hand (k Q10^((T - 10)/10))."""
    import xarray as xr

    from twitchfit.model.features import twitch_features
    from twitchfit.results.report.across import CURVE_DRAWS, temperature_curve
    from twitchfit.results.report.index import render_index
    from twitchfit.results.report.javascript import shared

    curve = temperature_curve(fitted)
    assert [target["temperature_c"] for target in curve["targets"]] == [5.0, 15.0]
    with xr.open_dataset(fitted / "posterior.nc", engine="h5netcdf", group="posterior") as data:
        draws = {name: data[name].values.ravel() for name in data.data_vars}
    rates = (RATES[0], RATES[2], RATES[4])
    for column in (0, len(curve["temperatures"]) // 2, len(curve["temperatures"]) - 1):
        temperature = curve["temperatures"][column]
        moved = {rate: draws[rate] * draws[f"q10_{rate}"] ** ((temperature - 10.0) / 10.0)
                 for rate in rates}
        moved.update({name: PAPER[name] for name in (RATES[1], RATES[3], "p0")})
        t_c = np.asarray(twitch_features(**moved).t_c)
        t_c_from_stimulus = t_c + (draws["onset"] if "onset" in draws else 0.0)
        spread = float(np.std(t_c_from_stimulus))
        expected = np.quantile(t_c_from_stimulus, [0.05, 0.5, 0.95])
        got = [curve["t_c"][quantile][column] for quantile in range(3)]
        # the standard error of a quantile of CURVE_DRAWS draws is below 2 sd / sqrt(draws)
        assert np.allclose(got, expected, atol=5 * 2 * spread / math.sqrt(CURVE_DRAWS))
    page = render_index(fitted.parent, shared(0))
    assert f"{fitted.name} (temperature model), median" in page
    assert render_index(fitted.parent).count("temperature model") == 0  # the static index


@pytest.mark.slow
def test_predict_plot_and_bad_input(fitted, tmp_path, capsys):
    figure = tmp_path / "temperature.png"
    assert main(["predict", str(fitted), "--temperature", "10", "--plot", str(figure)]) == 0
    assert figure.stat().st_size > 10_000
    assert "t_c (ms)" in capsys.readouterr().out
    assert main(["predict", str(fitted), "--temperature", "hot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--temperature" in err[0]
    before = (fitted / "fit.png").read_bytes()
    assert main(["predict", str(fitted), "--temperature", "10", "--plot",
                 str(fitted / "fit.png")]) == 2
    assert "--plot" in capsys.readouterr().err and (fitted / "fit.png").read_bytes() == before
    (tmp_path / "other").mkdir()
    assert main(["predict", str(tmp_path / "other"), "--temperature", "10"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.slow
def test_sbc_of_a_two_temperature_spec(tmp_path, capsys):
    """A small SBC study of the two-temperature spec end to end: data simulated at each target's
    temperature, every replicate fitted and ranked, the Q10s among the ranked parameters (a smoke
    test: N = 3 cannot test calibration)."""
    path = tmp_path / "two_temperatures.toml"
    path.write_text(_spec_text(mcmc=_SHORT_MCMC), encoding="utf-8")
    out = tmp_path / "sbc"
    assert main(["validate", "sbc", str(path), "--n", "3", "--out", str(out), "--no-progress",
                 "--seed", "5", "--json"]) == 0
    summary = json.loads((out / "sbc.json").read_text(encoding="utf-8"))
    assert summary["n_failed"] == 0 and summary["n_ranked"] == 3
    assert {f"q10_{rate}" for rate in (RATES[0], RATES[2], RATES[4])} <= set(summary["parameters"])
    capsys.readouterr()


@pytest.mark.slow
def test_database_has_each_targets_temperature(fitted, tmp_path):
    """Exported into the parameter database, every target row carries its own temperature."""
    import sqlite3

    from twitchfit.results import database as db

    path = tmp_path / "params.sqlite"
    db.export_results([fitted], path)
    with sqlite3.connect(path) as connection:
        rows = connection.execute("SELECT target_index, quantity, temperature_c FROM targets "
                                  "ORDER BY target_index, quantity").fetchall()
    assert rows == [(0, "t_c", 5.0), (0, "t_half", 5.0), (1, "t_c", 15.0), (1, "t_half", 15.0)]
    assert {"t_c_q10", "t_half_q10"} <= set(db.derived_table(path)["quantity"])


def test_arrhenius_spec_derives_each_rates_q10(tmp_path):
    """``form = "arrhenius"``: coefficients ``activation_energy_<rate>`` (kJ/mol); the derived Q10
    of each rate at T_ref equals exp(E_a / R (1/283.15 - 1/293.15)), by hand."""
    rates = (RATES[0], RATES[2], RATES[4])
    energies = "".join(f"[parameters.activation_energy_{rate}]\nvalue = 60.0\nmin = 1.0\n"
                       "max = 300.0\nprior = { dist = \"lognormal\", median = 60.0, sigma = 0.5 }"
                       "\n\n" for rate in rates)
    text = _spec_text(temperature="[temperature]\nreference_c = 10.0\nform = \"arrhenius\"\n",
                      q10=energies)
    problem = build_problem(load_spec(_write(tmp_path, text))).problem
    theta = np.array([[0.2, 0.05, 0.01, 40.0, 66.0, 120.0]])
    derived = problem.derived(theta)
    for rate, energy in zip(rates, (40.0, 66.0, 120.0)):
        by_hand = math.exp(energy / 8.314462618e-3 * (1.0 / 283.15 - 1.0 / 293.15))
        assert derived[f"q10_{rate}"][0] == pytest.approx(by_hand, rel=1e-12)
    assert problem.extra_derived_units[f"q10_{rates[0]}"] == ""
    with pytest.raises(SpecError) as caught:  # Q10 coefficients are not the Arrhenius form's
        load_spec(_write(tmp_path, _spec_text(
            temperature="[temperature]\nreference_c = 10.0\nform = \"arrhenius\"\n")))
    assert "q10_" in caught.value.one_line()
