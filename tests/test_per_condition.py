"""Parameters per condition (``per = "target"``, ``"temperature"``, ``"recording"`` in a
``[parameters.NAME]`` table), and the condition columns of the database's ``targets`` rows."""
from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from twitchfit.cli.main import main
from twitchfit.errors import SpecError
from twitchfit.fit.per_condition import PerConditionProblem, PerConditionTemperatureProblem
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.spec_per_condition import temperature_suffix

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
LAYOUT4 = Path(__file__).parent / "data" / "layout4" / "params_layout4.sqlite"


def _trace(number: int, extra: str = "") -> str:
    return (f'[[targets]]\nkind = "trace"\n'
            f'path = "{DATA / f"synthetic_frog_tibialis_twitch_{number}.csv"}"\n'
            'format = "csv"\ntime_column = "time_ms"\nsignal_column = "force"\n'
            'stimulus_column = "stimulus"\ntime_unit = "ms"\nsignal = "force"\nnoise = "white"\n'
            f'window = [0.0, 300.0]\n{extra}\n')


def _parameter(name: str, value: float, low: float, high: float, per: str | None = None,
               prior: str | None = None) -> str:
    prior = prior or f'{{ dist = "loguniform", lower = {low}, upper = {high} }}'
    per_line = "" if per is None else f'per = "{per}"\n'
    return (f"[parameters.{name}]\nvalue = {value}\nmin = {low}\nmax = {high}\n{per_line}"
            f"prior = {prior}\n\n")


def _trace_spec(traces: str, per: str | None = "target") -> str:
    """Traces with k3, the amplitude and the onset per target (``per``), everything else
    shared."""
    return ('name = "per_target"\ntitle = "per target"\nmodel = "biomimetic"\n\n' + traces
            + _parameter("k1", 0.2, 0.001, 10.0) + _parameter("k2", 0.05, 0.001, 10.0)
            + _parameter("k3", 0.02, 0.001, 10.0, per)
            + _parameter("amplitude", 0.02, 0.0001, 10.0, per)
            + _parameter("onset", 0.5, 0.0, 5.0, per,
                         '{ dist = "uniform", lower = 0.0, upper = 5.0 }')
            + _parameter("noise_sd", 0.02, 0.0001, 1.0)
            + "[parameters.baseline]\nvalue = 0.001\nvary = false\n\n"
            + '[constraints]\norder = ["k1", "k2", "k3"]\n')


def _write(tmp_path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _problem(tmp_path, text: str, name: str = "spec.toml"):
    return build_problem(load_spec(_write(tmp_path, text, name))).problem


#: Three parameter sets of the two-trace spec: k1, k2, k3 x 2, amplitude x 2, onset x 2, noise_sd.
TWO_TRACE_SETS = np.array([
    [0.18, 0.05, 0.018, 0.024, 0.0157, 0.0183, 0.3, 1.2, 0.011],
    [0.15, 0.06, 0.017, 0.021, 0.0166, 0.0170, 0.0, 2.0, 0.020],
    [0.30, 0.04, 0.010, 0.030, 0.0100, 0.0300, 4.0, 0.1, 0.005]])


def test_two_traces_with_per_target_parameters_are_two_single_trace_problems_summed(tmp_path):
    """k3, amplitude and onset per target: the log-likelihood (and its pointwise terms) of the
    two-trace spec equals, to 1e-12, that of the two single-trace specs, each with its target's
    copies, summed; the copies are named after the targets."""
    both = _problem(tmp_path, _trace_spec(_trace(1) + _trace(2)))
    assert isinstance(both, PerConditionProblem)
    assert both.varied_names == ("k1", "k2", "k3_target0", "k3_target1", "amplitude_target0",
                                 "amplitude_target1", "onset_target0", "onset_target1",
                                 "noise_sd")
    singles = [_problem(tmp_path, _trace_spec(_trace(number), per=None), f"single{number}.toml")
               for number in (1, 2)]
    assert singles[0].varied_names == ("k1", "k2", "k3", "amplitude", "onset", "noise_sd")
    own = [[0, 1, 2, 4, 6, 8], [0, 1, 3, 5, 7, 8]]  # each target's columns, single-spec order
    reference = sum(single.log_likelihood(TWO_TRACE_SETS[:, columns])
                    for single, columns in zip(singles, own))
    total = both.log_likelihood(TWO_TRACE_SETS)
    assert np.all(np.isfinite(total))
    np.testing.assert_allclose(total, reference, rtol=1e-12, atol=0)
    pointwise = sum(values.sum(axis=1)
                    for values in both.pointwise_log_likelihood(TWO_TRACE_SETS).values())
    np.testing.assert_allclose(pointwise, reference, rtol=1e-12, atol=0)


def test_what_is_no_ones_is_the_mean_of_the_copies_and_the_order_holds_for_each(tmp_path):
    """The declared name carries the copies' geometric mean (fitted in its logarithm) or
    arithmetic mean (onset, not); a parameter set is inside only where every target's own k3 is
    at most k2 (the mean alone would let the second set through)."""
    both = _problem(tmp_path, _trace_spec(_trace(1) + _trace(2)))
    full = both.full_parameters(TWO_TRACE_SETS)
    np.testing.assert_allclose(full["amplitude"], np.sqrt(TWO_TRACE_SETS[:, 4]
                                                          * TWO_TRACE_SETS[:, 5]), rtol=1e-14)
    np.testing.assert_allclose(full["onset"], 0.5 * (TWO_TRACE_SETS[:, 6]
                                                     + TWO_TRACE_SETS[:, 7]), rtol=1e-14)
    broken = TWO_TRACE_SETS.copy()
    broken[1, 3] = 0.065  # k3 of targets[1] above k2 = 0.06; their geometric mean 0.033 is not
    assert list(both.inside(broken)) == [True, False, True]
    assert np.isneginf(both.log_posterior(both.to_coordinates(broken))[1])


def _lognormal(median: float, sigma: float) -> str:
    return f'{{ dist = "lognormal", median = {median}, sigma = {sigma} }}'


_TEMPERATURE_PARAMETERS = (
    _parameter("k1", 0.1578, 0.001, 10.0, prior=_lognormal(0.16, 0.5))
    + _parameter("k2", 0.0628, 0.001, 10.0, prior=_lognormal(0.06, 0.5))
    + _parameter("k3", 0.0172, 0.001, 10.0, prior=_lognormal(0.02, 0.5))
    + _parameter("q10", 2.5, 1.0, 10.0, prior=_lognormal(2.5, 0.4))
    + "[parameters.amplitude]\nvalue = 0.0166\nvary = false\n\n")


def _features(t_c: float, t_half: float, temperature: float) -> str:
    return (f'[[targets]]\nkind = "features"\nt_c = {t_c}\nt_c_sd = 2.0\nt_half = {t_half}\n'
            f't_half_sd = 3.0\ntemperature_c = {temperature}\n\n')


def _temperature_spec(targets: str, per: str | None = "temperature", extra: str = "") -> str:
    return ('name = "per_temperature"\ntitle = "per temperature"\nmodel = "biomimetic"\n\n'
            '[temperature]\nreference_c = 10.0\nshared = true\n\n' + targets
            + _TEMPERATURE_PARAMETERS
            + _parameter("onset", 2.0, 0.0, 10.0, per,
                         '{ dist = "uniform", lower = 0.0, upper = 10.0 }') + extra
            + '[constraints]\norder = ["k1", "k2", "k3"]\n')


def test_onset_per_temperature_is_the_single_temperature_problems_summed(tmp_path):
    """Three features targets at 4.5, 15 and 4.5 °C with the onset per temperature: two copies,
    ``onset_4p5c`` shared by the two cold targets; the log-likelihood is the sum of the three
    single-target temperature specs' (the Q10 shared), to 1e-12."""
    rows = [(50.0, 75.0, 4.5), (30.0, 40.0, 15.0), (54.0, 80.0, 4.5)]
    spec = load_spec(_write(tmp_path, _temperature_spec("".join(_features(*row) for row in rows))))
    assert spec.per_condition.target_copies == {"onset": ("onset_4p5c", "onset_15c",
                                                          "onset_4p5c")}
    both = build_problem(spec).problem
    assert isinstance(both, PerConditionTemperatureProblem)
    assert both.varied_names == ("k1", "k2", "k3", "q10", "onset_4p5c", "onset_15c")
    sets = np.array([[0.16, 0.06, 0.02, 2.5, 1.0, 3.0], [0.3, 0.05, 0.01, 1.5, 6.0, 0.5]])
    reference = 0.0
    for index, row in enumerate(rows):
        single = _problem(tmp_path, _temperature_spec(_features(*row), per=None), f"{index}.toml")
        onset = 4 if row[2] == 4.5 else 5
        reference = reference + single.log_likelihood(sets[:, [0, 1, 2, 3, onset]])
    np.testing.assert_allclose(both.log_likelihood(sets), reference, rtol=1e-12, atol=0)
    assert [temperature_suffix(value) for value in (5.0, 4.5, -2.0, 37.25)] == [
        "5c", "4p5c", "m2c", "37p25c"]


_POOLED = ('name = "per_recording"\ntitle = "per recording"\nmodel = "biomimetic"\n\n'
           '[pooling]\nmode = "none"\nrates = ["k3"]\n\n'
           + _trace(1, 'recording = "animal_a"') + _trace(2, 'recording = "animal_a"')
           + _trace(3, 'recording = "animal_b"')
           + _parameter("k1", 0.2, 0.001, 10.0) + _parameter("k2", 0.05, 0.001, 10.0)
           + _parameter("k3", 0.02, 0.001, 10.0)
           + _parameter("amplitude", 0.02, 0.0001, 10.0, "recording")
           + _parameter("noise_sd", 0.02, 0.0001, 1.0)
           + "[parameters.baseline]\nvalue = 0.0\nvary = false\n\n"
           + "[parameters.onset]\nvalue = 0.0\nvary = false\n\n")


def test_amplitude_per_recording_in_a_pooled_fit(tmp_path):
    """With ``[pooling]`` (k3 per recording, no pooling) the amplitude per recording: copies
    ``amplitude_animal_a`` (two traces) and ``amplitude_animal_b``; the likelihood is that of the
    spec without pooling or copies for each recording, summed, to 1e-12."""
    pooled = _problem(tmp_path, _POOLED)
    assert pooled.varied_names == ("k1", "k2", "k3_animal_a", "k3_animal_b",
                                   "amplitude_animal_a", "amplitude_animal_b", "noise_sd")
    theta = np.array([[0.18, 0.05, 0.018, 0.024, 0.0157, 0.0183, 0.011]])
    reference = 0.0
    for number, (k3, amplitude) in ((1, (2, 4)), (2, (2, 4)), (3, (3, 5))):
        text = _trace_spec(_trace(number), per=None).replace(
            "[parameters.baseline]\nvalue = 0.001", "[parameters.baseline]\nvalue = 0.0")
        single = _problem(tmp_path, text, f"trace{number}.toml")
        values = np.array([[theta[0, 0], theta[0, 1], theta[0, k3], theta[0, amplitude], 0.0,
                            theta[0, 6]]])
        reference = reference + single.log_likelihood(values)
    np.testing.assert_allclose(pooled.log_likelihood(theta), reference, rtol=1e-12, atol=0)


_GOOD = _trace_spec(_trace(1) + _trace(2))
_AMPLITUDE_PER = 'per = "target"\nprior = { dist = "loguniform", lower = 0.0001'


def _amplitude_per(value: str) -> str:
    """The two-trace spec with the amplitude's ``per = value`` (TOML)."""
    return _GOOD.replace(_AMPLITUDE_PER, _AMPLITUDE_PER.replace('"target"', value))


BAD_DECLARATIONS = [
    ("unknown", _amplitude_per('"animal"'), "parameters.amplitude.per", "'animal'"),
    ("not a string", _amplitude_per("2"), "parameters.amplitude.per", "2"),
    ("no [temperature]", _amplitude_per('"temperature"'), "parameters.amplitude.per",
     "[temperature]"),
    ("no [pooling]", _amplitude_per('"recording"'), "parameters.amplitude.per", "[pooling]"),
    ("fixed", _GOOD.replace("[parameters.baseline]\nvalue = 0.001\nvary = false",
                            '[parameters.baseline]\nvalue = 0.001\nvary = false\nper = "target"'),
     "parameters.baseline.per", "vary = false"),
    ("noise_sd", _GOOD.replace("min = 0.0001\nmax = 1.0\n",
                               'min = 0.0001\nmax = 1.0\nper = "target"\n'),
     "parameters.noise_sd.per", "noise_sd"),
    ("one target", _trace_spec(_trace(1)), "parameters.k3.per", "only one target"),
    ("a function of temperature", _temperature_spec(
        _features(50.0, 75.0, 5.0) + _features(30.0, 40.0, 15.0), per=None).replace(
        "[parameters.q10]\nvalue = 2.5", "[parameters.q10]\nper = \"temperature\"\nvalue = 2.5"),
     "parameters.q10.per", "a function of temperature"),
    ("same temperature", _temperature_spec(_features(50.0, 75.0, 5.0) + _features(52.0, 76.0, 5.0)),
     "parameters.onset.per", "only one temperature"),
    ("pooled rate", _POOLED.replace('[parameters.k3]\nvalue = 0.02\nmin = 0.001\nmax = 10.0\n',
                                    '[parameters.k3]\nvalue = 0.02\nmin = 0.001\nmax = 10.0\n'
                                    'per = "recording"\n'),
     "parameters.k3.per", "pooled"),
]


@pytest.mark.parametrize("case, text, field, words", BAD_DECLARATIONS,
                         ids=[case[0] for case in BAD_DECLARATIONS])
def test_bad_declarations_are_one_line_naming_file_field_and_value(tmp_path, capsys, case, text,
                                                                   field, words):
    path = _write(tmp_path, text)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    line = str(info.value)
    assert info.value.field == field and str(path) in line and words in line
    assert "\n" not in line
    out = tmp_path / "out"
    assert main(["fit", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("twitchfit: error: ") and field in err[0]
    assert not out.exists() or not any(out.iterdir())


def test_per_is_in_the_spec_reference():
    text = (ROOT / "docs" / "spec.md").read_text(encoding="utf-8")
    assert "| `per` | string |" in text


# -- a fit end to end, the database's condition columns -------------------------------------

_SHORT_MCMC = ("[mcmc]\nnwalkers = 12\nmax_steps = 300\ncheck_every = 100\nseed = 3\n"
               "progress = false\n\n[least_squares]\nn_starts = 2\n\n")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> Path:
    """A fit of two features targets at 5 and 15 °C with the onset per temperature."""
    base = tmp_path_factory.mktemp("per_condition")
    text = _temperature_spec(_features(50.0, 75.0, 5.0) + _features(30.0, 40.0, 15.0),
                             extra=_SHORT_MCMC).replace(
        'model = "biomimetic"\n',
        'model = "biomimetic"\n\n[condition]\nmuscle = "anterior tibialis"\n'
        'species = "frog"\n')
    from twitchfit.fit.pipeline import run_fit
    from twitchfit.results.folder import write_result

    result = run_fit(load_spec(_write(base, text)), progress=False)
    return write_result(result, base / "results", figures=False)


@pytest.mark.slow
def test_each_copy_is_in_the_summary_posterior_report_and_database(fitted, tmp_path):
    import xarray as xr

    from twitchfit.results import database as db
    from twitchfit.results.report import render_index, render_report

    copies = ["onset_5c", "onset_15c"]
    summary = json.loads((fitted / "summary.json").read_text(encoding="utf-8"))
    assert set(copies) <= set(summary["parameters"]) and "onset" not in summary["parameters"]
    assert summary["provenance"]["spec"]["per_condition"] == {
        "onset": {"per": "temperature", "copies": copies, "target_copies": copies,
                  "mean": "arithmetic"}}
    with xr.open_dataset(fitted / "posterior.nc", group="posterior") as posterior:
        assert set(copies) <= set(posterior.data_vars)
    html = render_report(fitted)
    assert "onset: one per temperature (onset_5c, onset_15c)" in html
    assert "At 5 \u00b0C. Own parameters: <code>onset_5c</code>." in html
    assert "per temperature (per temperature: onset)</span>" in render_index(fitted.parent)
    path = tmp_path / "params.sqlite"
    db.export_results([fitted], path)
    with sqlite3.connect(path) as connection:
        rows = connection.execute(
            "SELECT target_index, quantity, temperature_c, recording, species, muscle FROM "
            "targets ORDER BY target_index, quantity").fetchall()
    frog = ("frog", "anterior tibialis")
    assert rows == [(0, "t_c", 5.0, None, *frog), (0, "t_half", 5.0, None, *frog),
                    (1, "t_c", 15.0, None, *frog), (1, "t_half", 15.0, None, *frog)]
    assert set(copies) <= set(db.parameters_table(path)["parameter"])


def test_a_layout_4_database_is_upgraded_to_5_with_each_targets_condition(tmp_path):
    """``tests/data/layout4/params_layout4.sqlite`` was written by twitchfit at layout 4 (commit
    b40f582: ``twitchfit fit`` of the two specs beside it, then ``twitchfit export`` of them and
    of ``tests/data/format1/frog_tibialis_10C``). Read here, it is upgraded in place: every row
    kept, ``targets`` gains recording, species and muscle, and every target row its condition
    (a pooled fit's recordings, the fit's temperature where the target has none of its own)."""
    from twitchfit.results import database as db

    path = tmp_path / "old.sqlite"
    shutil.copyfile(LAYOUT4, path)
    with sqlite3.connect(path) as connection:
        assert dict(connection.execute("SELECT * FROM schema_meta"))["schema_version"] == "4"
        before = {table: connection.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()
                  for table in ("fits", "parameters", "derived", "targets")}
    assert len(db.list_fits(path)) == 3  # reading upgrades
    with sqlite3.connect(path) as connection:
        assert dict(connection.execute("SELECT * FROM schema_meta"))["schema_version"] == "5"
        after = {table: connection.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()
                 for table in before}
        rows = connection.execute(
            "SELECT f.name, t.target_index, t.quantity, t.temperature_c, t.recording, t.species, "
            "t.muscle FROM targets t JOIN fits f USING (fit_id) ORDER BY f.name, t.target_index, "
            "t.quantity").fetchall()
    assert after["fits"] == before["fits"]
    assert after["parameters"] == before["parameters"] and after["derived"] == before["derived"]
    width = len(before["targets"][0])
    assert [row[:width - 1] for row in after["targets"]] == [
        row[:width - 1] for row in before["targets"]]  # all but temperature_c, then the new ones
    frog, cat = ("frog", "anterior tibialis"), ("cat", "soleus")
    assert rows == [
        ("frog_tibialis_10C", 0, "f_peak", 10.0, None, *frog),
        ("frog_tibialis_10C", 0, "t_c", 10.0, None, *frog),
        ("frog_tibialis_10C", 0, "t_half", 10.0, None, *frog),
        ("layout4_pooled", 0, "t_c", 37.0, "animal_a", *cat),
        ("layout4_pooled", 0, "t_half", 37.0, "animal_a", *cat),
        ("layout4_pooled", 1, "t_c", 37.0, "animal_b", *cat),
        ("layout4_pooled", 1, "t_half", 37.0, "animal_b", *cat),
        ("layout4_temperature", 0, "t_c", 5.0, None, *frog),
        ("layout4_temperature", 0, "t_half", 5.0, None, *frog),
        ("layout4_temperature", 1, "t_c", 15.0, None, *frog),
        ("layout4_temperature", 1, "t_half", 15.0, None, *frog)]


@pytest.mark.slow
def test_predict_uses_the_mean_onset_of_the_copies(fitted, capsys):
    """``twitchfit predict --temperature 10`` (the reference temperature, where the rates are the
    fitted ones) of the fit with the onset per temperature: t_c of each draw is the twitch's own
    t_c plus the arithmetic mean of onset_5c and onset_15c."""
    import xarray as xr

    from twitchfit.model.registry import get_model

    assert main(["predict", str(fitted), "--temperature", "10", "--json"]) == 0
    predicted = json.loads(capsys.readouterr().out)
    model = get_model("biomimetic")
    with xr.open_dataset(fitted / "posterior.nc", group="posterior") as posterior:
        draws = {name: posterior[name].values.ravel() for name in posterior.data_vars}
    values = model.complete({**model.defaults(), **{name: draws[name] for name in draws
                                                    if name in model.parameter_names},
                             "amplitude": 0.0166})
    t_c = model.shape_features(values)["t_c"] + 0.5 * (draws["onset_5c"] + draws["onset_15c"])
    assert predicted["t_c"]["median"] == pytest.approx(float(np.median(t_c)), rel=1e-12)

