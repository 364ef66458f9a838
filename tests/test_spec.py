"""Tests of twitchfit.inputs.spec: a full valid spec round trip and one test per validation rule.

Every error test checks that the :class:`SpecError` names the spec file, the dotted key and the
value, both as attributes and in its one-line text. Literature targets use the shipped literature
table.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pytest

from twitchfit.errors import SpecError
from twitchfit.inputs.priors import LogNormalPrior, LogUniformPrior, UniformPrior
from twitchfit.inputs.spec import (
    LEAST_SQUARES_METHODS,
    FeaturesTarget,
    FitSpec,
    LeastSquaresSettings,
    McmcSettings,
    TraceTarget,
    load_spec,
)

HEADER = '''\
name = "frog_tibialis_10C"
title = "Frog anterior tibialis, 10 °C (the paper's twitch)"
model = "biomimetic"
description = "Synthetic test spec"
'''

CONDITION = '''\
[condition]
muscle = "anterior tibialis"
species = "frog"
temperature_c = 10
'''

FEATURES = '''\
[[targets]]
kind = "features"
t_c = 36.2
t_c_sd = 0.5
t_half = 58.4
t_half_sd = 0.5
f_peak = 1.0
f_peak_sd = 0.05
'''

TRACE = '''\
[[targets]]
kind = "trace"
path = "../data/trace.csv"
format = "csv"
time_column = "time_ms"
signal_column = "force"
stimulus_column = "stimulus"
time_unit = "ms"
signal = "force"
stimulus_time = 20.0
window = [0.0, 400.0]
downsample = 2
'''

PARAMETERS = '''\
[parameters.k1]
value = 0.1578
min = 0.001
max = 10.0
vary = true
prior = { dist = "lognormal", median = 0.1578, sigma = 0.5 }

[parameters.k1_star]
value = 0.29
vary = false

[parameters.k2]
value = 0.0628
min = 0.001
max = 10.0

[parameters.k2_star]
value = 0.0572
min = 0.001
max = 10.0

[parameters.k3]
value = 0.0172
min = 0.001
max = 10.0
prior = { dist = "uniform" }

[parameters.p0]
value = 1.0
min = 0.5
max = 2.0
vary = false

[parameters.onset]
value = 2.0
min = -5.0
max = 10.0

[parameters.baseline]
value = 0.0
min = -1.0
max = 1.0
prior = { dist = "normal", mu = 0.0, sigma = 0.1 }

[parameters.noise_sd]
value = 0.01
min = 1e-5
max = 1.0
prior = { dist = "loguniform", lower = 1e-5, upper = 1.0 }
'''

REST = '''\
[constraints]
order = ["k1", "k2", "k3"]

[mechanics]
stiffness = 1.0
dforce_dcalcium = 2.0

[least_squares]
method = "least_squares"
n_starts = 4
seed = 3

[mcmc]
nwalkers = 16
max_steps = 5000
seed = 99
min_tau_multiple = 40
tau_rtol = 0.02
check_every = 250
progress = false
'''

FULL = HEADER + CONDITION + FEATURES + TRACE + PARAMETERS + REST
VARIED = ("k1", "k2", "k2_star", "k3", "onset", "baseline", "noise_sd")

# Shipped literature rows: one with both spreads, one with none.
WITH_SPREADS = "frog_anterior_tibialis_rana_temporaria_2_4c_sun1996"
WITHOUT_SPREADS = "cat_anterior_tibialis_37c_ruch1965"


def write_spec(tmp_path: Path, text: str = FULL, edits=()) -> Path:
    """Write ``text`` (after exact, single-occurrence ``(old, new)`` edits) to specs/fit.toml, with
    the trace file at data/trace.csv next to the specs folder."""
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (tmp_path / "data").mkdir(exist_ok=True)
    (tmp_path / "data" / "trace.csv").write_text("time_ms,force,stimulus\n0,0,1\n1,0.1,0\n")
    (tmp_path / "specs").mkdir(exist_ok=True)
    path = tmp_path / "specs" / "fit.toml"
    path.write_text(text, encoding="utf-8")
    return path


def expect_error(tmp_path, *, edits=(), text=FULL, field, value=None, contains=()) -> SpecError:
    """Load the edited spec, expect a SpecError on ``field`` with ``value``; return it."""
    path = write_spec(tmp_path, text, edits)
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    error = caught.value
    line = error.one_line()
    assert error.file == str(path.resolve()), line
    assert error.field == field, line
    assert error.value == value or (isinstance(value, float) and math.isnan(value)), line
    assert str(path.resolve()) in line and (field is None or field in line), line
    if value is not None:
        assert repr(value) in line, line
    for text_part in (contains if isinstance(contains, tuple) else (contains,)):
        assert text_part in line, line
    assert "\n" not in line
    return error


# --------------------------------------------------------------------------------------------------
# A full valid spec
# --------------------------------------------------------------------------------------------------
def test_full_spec_round_trip(tmp_path):
    path = write_spec(tmp_path)
    spec = load_spec(path)
    assert isinstance(spec, FitSpec)
    assert spec.name == "frog_tibialis_10C"
    assert spec.title == "Frog anterior tibialis, 10 °C (the paper's twitch)"
    assert spec.model == "biomimetic"
    assert spec.description == "Synthetic test spec"
    assert spec.condition.muscle == "anterior tibialis"
    assert spec.condition.temperature_c == 10.0 and isinstance(spec.condition.temperature_c, float)
    assert spec.path == path.resolve()
    assert spec.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()

    features, trace = spec.targets
    assert features == FeaturesTarget(t_c=36.2, t_c_sd=0.5, t_half=58.4, t_half_sd=0.5, f_peak=1.0,
                                      f_peak_sd=0.05)
    assert isinstance(trace, TraceTarget)
    assert trace.path == (tmp_path / "data" / "trace.csv").resolve() and trace.path.is_absolute()
    assert trace.path_text == "../data/trace.csv"
    assert (trace.format, trace.time_column, trace.signal_column, trace.stimulus_column) == (
        "csv", "time_ms", "force", "stimulus")
    assert trace.channel is None
    assert (trace.time_unit, trace.signal, trace.stimulus_time) == ("ms", "force", 20.0)
    assert trace.window == (0.0, 400.0)
    assert trace.downsample == 2
    assert trace.noise_sd is None and trace.fits_noise
    assert spec.features_targets == (features,) and spec.trace_targets == (trace,)

    assert list(spec.parameters) == ["k1", "k1_star", "k2", "k2_star", "k3", "p0", "onset",
                                     "baseline", "noise_sd"]
    assert spec.varied == VARIED and spec.n_varied == 7
    k1 = spec.parameters["k1"]
    assert (k1.value, k1.min, k1.max, k1.vary) == (0.1578, 0.001, 10.0, True)
    assert k1.prior == LogNormalPrior(0.1578, 0.5) and not k1.prior_defaulted
    assert k1.unit == "1/ms"
    k2 = spec.parameters["k2"]
    assert k2.prior == UniformPrior(0.001, 10.0) and k2.prior_defaulted
    k3 = spec.parameters["k3"]
    assert k3.prior == UniformPrior(0.001, 10.0) and not k3.prior_defaulted
    k1_star = spec.parameters["k1_star"]
    assert not k1_star.vary and k1_star.prior is None and not k1_star.prior_defaulted
    assert k1_star.min == -math.inf and k1_star.max == math.inf
    assert spec.parameters["noise_sd"].prior == LogUniformPrior(1e-5, 1.0)

    assert spec.constraints == ("k1", "k2", "k3")
    assert (spec.mechanics.stiffness, spec.mechanics.dforce_dcalcium) == (1.0, 2.0)
    assert spec.least_squares == LeastSquaresSettings(method="least_squares", n_starts=4, seed=3)
    assert spec.mcmc == McmcSettings(nwalkers=16, max_steps=5000, seed=99, min_tau_multiple=40.0,
                                     tau_rtol=0.02, check_every=250, progress=False)

    summary = spec.summary()
    text = json.dumps(summary, allow_nan=False)  # plain JSON: no NaN or infinities
    assert json.loads(text) == summary
    assert summary["path"] == str(path.resolve())
    assert summary["targets"][1]["path"] == str(trace.path)
    assert summary["parameters"]["k1"]["prior"]["dist"] == "lognormal"
    assert summary["parameters"]["k1_star"]["min"] is None
    assert summary["varied"] == list(VARIED)
    assert summary["constraints"] == {"order": ["k1", "k2", "k3"]}


def test_minimal_spec_gets_the_documented_defaults(tmp_path):
    text = HEADER + FEATURES + '''\
[parameters.k1]
value = 0.1578
min = 0.001
max = 10.0
[parameters.k2]
value = 0.0628
min = 0.001
max = 10.0
[parameters.k3]
value = 0.0172
min = 0.001
max = 10.0
[parameters.amplitude]
value = 0.0166
min = 1e-4
max = 1.0
'''
    spec = load_spec(write_spec(tmp_path, text))
    assert spec.least_squares == LeastSquaresSettings("least_squares", 8, 1)
    assert spec.mcmc == McmcSettings(32, 20000, 1234, 50.0, 0.01, 500, True)
    assert spec.constraints == () and spec.mechanics is None
    assert spec.condition.summary() == {"muscle": None, "species": None, "temperature_c": None,
                                        "literature": None}
    assert spec.varied == ("k1", "k2", "k3", "amplitude")
    json.dumps(spec.summary(), allow_nan=False)


def test_ddf_trace_with_fixed_noise(tmp_path):
    trace = '''\
[[targets]]
kind = "trace"
path = "../data/trace.csv"
format = "ddf"
channel = "AI1"
signal = "calcium"
noise_sd = 0.02
'''
    spec = load_spec(write_spec(tmp_path, HEADER + trace + PARAMETERS + REST, edits=[
        ("[parameters.noise_sd]\nvalue = 0.01\nmin = 1e-5\nmax = 1.0\n",
         "[parameters.noise_sd]\nvalue = 0.01\nmin = 1e-5\nmax = 1.0\nvary = false\n")]))
    (target,) = spec.targets
    # A .ddf file's clock comes from its Sample Frequency header: times are ms.
    assert (target.format, target.channel, target.time_unit, target.signal) == ("ddf", "AI1", "ms",
                                                                                  "calcium")
    assert target.time_column is None and target.signal_column is None
    assert target.noise_sd == 0.02 and not target.fits_noise
    assert target.window is None and target.downsample == 1 and target.stimulus_time is None


def test_least_squares_methods_are_lmfit_methods():
    lmfit_minimizer = pytest.importorskip("lmfit.minimizer")
    known = set(lmfit_minimizer.SCALAR_METHODS) | {"least_squares", "leastsq", "basinhopping",
                                                    "ampgo", "shgo", "dual_annealing"}
    assert set(LEAST_SQUARES_METHODS) <= known
    assert "emcee" not in LEAST_SQUARES_METHODS


# --------------------------------------------------------------------------------------------------
# File-level errors
# --------------------------------------------------------------------------------------------------
def test_missing_spec_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(SpecError, match="spec file not found") as caught:
        load_spec(path)
    assert caught.value.file == str(path.resolve())


def test_toml_syntax_error_is_one_line_with_the_tomllib_message(tmp_path):
    error = expect_error(tmp_path, edits=[("t_c = 36.2\n", "t_c 36.2\n")], field=None,
                         contains=("TOML syntax error", "line 11"))
    assert "Expected '=' after a key" in error.message


def test_non_utf8_spec(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "\xff"\n')
    with pytest.raises(SpecError, match="not UTF-8") as caught:
        load_spec(path)
    assert caught.value.file == str(path.resolve())


# --------------------------------------------------------------------------------------------------
# Unknown keys, at every level
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (("model = \"biomimetic\"\n", "model = \"biomimetic\"\ncolour = \"red\"\n"), "colour",
         "red"),
        (("species = \"frog\"\n", "species = \"frog\"\nsex = \"m\"\n"), "condition.sex", "m"),
        (("f_peak_sd = 0.05\n", "f_peak_sd = 0.05\nt_peak = 3.0\n"), "targets[0].t_peak", 3.0),
        (("downsample = 2\n", "downsample = 2\nfilter = true\n"), "targets[1].filter", True),
        (("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n",
          "prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\nstep = 0.1\n"),
         "parameters.k1.step", 0.1),
        (("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n",
          "prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5, mu = 1.0 }\n"),
         "parameters.k1.prior.mu", 1.0),
        (("order = [\"k1\", \"k2\", \"k3\"]\n", "order = [\"k1\", \"k2\", \"k3\"]\nstrict = 1\n"),
         "constraints.strict", 1),
        (("dforce_dcalcium = 2.0\n", "dforce_dcalcium = 2.0\ndamping = 1.0\n"),
         "mechanics.damping", 1.0),
        (("n_starts = 4\n", "n_starts = 4\nmax_nfev = 100\n"), "least_squares.max_nfev", 100),
        (("progress = false\n", "progress = false\nthin = 10\n"), "mcmc.thin", 10),
    ],
)
def test_unknown_keys_are_errors_listing_the_allowed_keys(tmp_path, edit, field, value):
    expect_error(tmp_path, edits=[edit], field=field, value=value,
                 contains=("unknown key", "allowed keys"))


def test_unknown_parameter(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k2]\n", ("[parameters.k4]\nvalue = 1.0\n\n"
                                   "[parameters.k2]\n"))],
                 field="parameters.k4", value={"value": 1.0},
                 contains=("unknown parameter 'k4'", "amplitude", "noise_sd"))


# --------------------------------------------------------------------------------------------------
# Wrong types and values of single keys
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "field", "value", "contains"),
    [
        (("t_c = 36.2\n", "t_c = \"36.2\"\n"), "targets[0].t_c", "36.2", "must be a number"),
        (("t_c = 36.2\n", "t_c = true\n"), "targets[0].t_c", True, "must be a number"),
        (("t_c = 36.2\n", "t_c = -36.2\n"), "targets[0].t_c", -36.2, "must be > 0"),
        (("t_half_sd = 0.5\n", "t_half_sd = 0.0\n"), "targets[0].t_half_sd", 0.0, "must be > 0"),
        (("t_c = 36.2\n", "t_c = nan\n"), "targets[0].t_c", math.nan, "finite"),
        (("value = 0.1578\n", "value = inf\n"), "parameters.k1.value", math.inf, "finite"),
        (("min = 0.5\n", "min = true\n"), "parameters.p0.min", True, "must be a number"),
        (("vary = true\n", "vary = 1\n"), "parameters.k1.vary", 1, "true or false"),
        (("n_starts = 4\n", "n_starts = 4.0\n"), "least_squares.n_starts", 4.0, "integer"),
        (("n_starts = 4\n", "n_starts = 0\n"), "least_squares.n_starts", 0, ">= 1"),
        (("seed = 3\n", "seed = -3\n"), "least_squares.seed", -3, ">= 0"),
        (("method = \"least_squares\"\n", "method = \"simplex\"\n"), "least_squares.method",
         "simplex", "must be one of"),
        (("nwalkers = 16\n", "nwalkers = \"16\"\n"), "mcmc.nwalkers", "16", "integer"),
        (("tau_rtol = 0.02\n", "tau_rtol = 0\n"), "mcmc.tau_rtol", 0, "must be > 0"),
        (("min_tau_multiple = 40\n", "min_tau_multiple = -1\n"), "mcmc.min_tau_multiple", -1,
         "must be > 0"),
        (("progress = false\n", "progress = \"no\"\n"), "mcmc.progress", "no", "true or false"),
        (("check_every = 250\n", "check_every = 6000\n"), "mcmc.check_every", 6000,
         "must not exceed max_steps"),
        (("title = \"Frog anterior tibialis, 10 °C (the paper's twitch)\"\n", "title = 3\n"),
         "title", 3, "must be a string"),
        (("title = \"Frog anterior tibialis, 10 °C (the paper's twitch)\"\n", "title = \"  \"\n"),
         "title", "  ", "must not be empty"),
        (("description = \"Synthetic test spec\"\n", "description = 1\n"), "description", 1,
         "must be a string"),
        (("model = \"biomimetic\"\n", "model = \"hill\"\n"), "model", "hill", "'biomimetic'"),
        (("name = \"frog_tibialis_10C\"\n", "name = \"frog tibialis\"\n"), "name",
         "frog tibialis", "A-Z a-z 0-9"),
        (("name = \"frog_tibialis_10C\"\n", "name = \"..\"\n"), "name", "..", "output folder"),
        (("name = \"frog_tibialis_10C\"\n", "name = \"a/b\"\n"), "name", "a/b", "output folder"),
        (("temperature_c = 10\n", "temperature_c = \"10 C\"\n"), "condition.temperature_c",
         "10 C", "must be a number"),
        (("stiffness = 1.0\n", "stiffness = -1.0\n"), "mechanics.stiffness", -1.0, "must be > 0"),
        (("kind = \"features\"\n", "kind = \"feature\"\n"), "targets[0].kind", "feature",
         "'features'"),
        (("format = \"csv\"\n", "format = \"tsv\"\n"), "targets[1].format", "tsv", "'ddf'"),
        (("time_unit = \"ms\"\n", "time_unit = \"min\"\n"), "targets[1].time_unit", "min", "'s'"),
        (("signal = \"force\"\n", "signal = \"length\"\n"), "targets[1].signal", "length",
         "'calcium'"),
        (("downsample = 2\n", "downsample = 0\n"), "targets[1].downsample", 0, ">= 1"),
        (("downsample = 2\n", "downsample = 1.5\n"), "targets[1].downsample", 1.5, "integer"),
        (("stimulus_time = 20.0\n", "stimulus_time = \"20\"\n"), "targets[1].stimulus_time", "20",
         "must be a number"),
        (("downsample = 2\n", "downsample = 2\nnoise_sd = 0.0\n"), "targets[1].noise_sd", 0.0,
         "must be > 0"),
        (("window = [0.0, 400.0]\n", "window = [400.0, 0.0]\n"), "targets[1].window",
         [400.0, 0.0], "must be less than end"),
        (("window = [0.0, 400.0]\n", "window = [0.0]\n"), "targets[1].window", [0.0],
         "two numbers"),
        (("window = [0.0, 400.0]\n", "window = [\"0\", 400.0]\n"), "targets[1].window", "0",
         "must be a number"),
        (("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n",
          "prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.0 }\n"),
         "parameters.k1.prior.sigma", 0.0, "sigma must be > 0"),
        (("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n",
          "prior = { dist = \"lognormal\", median = 0.1578 }\n"),
         "parameters.k1.prior.sigma", None, "missing required argument 'sigma'"),
        (("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n",
          "prior = { dist = \"cauchy\", median = 0.1578, sigma = 0.5 }\n"),
         "parameters.k1.prior.dist", "cauchy", "unknown prior distribution"),
        (("prior = { dist = \"loguniform\", lower = 1e-5, upper = 1.0 }\n",
          "prior = { dist = \"loguniform\", lower = 0.0, upper = 1.0 }\n"),
         "parameters.noise_sd.prior.lower", 0.0, "lower must be > 0"),
        (("prior = { dist = \"normal\", mu = 0.0, sigma = 0.1 }\n",
          "prior = { dist = \"truncnormal\", mu = 0.0, sigma = 0.1, lower = 1.0, upper = -1.0 }\n"),
         "parameters.baseline.prior.lower", 1.0, "must be less than upper"),
    ],
)
def test_wrong_types_and_values(tmp_path, edit, field, value, contains):
    expect_error(tmp_path, edits=[edit], field=field, value=value, contains=contains)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("name = \"frog_tibialis_10C\"\n", ""), "name"),
        (("title = \"Frog anterior tibialis, 10 °C (the paper's twitch)\"\n", ""), "title"),
        (("model = \"biomimetic\"\n", ""), "model"),
        (("t_c_sd = 0.5\n", ""), "targets[0].t_c_sd"),
        (("t_half = 58.4\n", ""), "targets[0].t_half"),
        (("kind = \"features\"\n", ""), "targets[0].kind"),
        (("path = \"../data/trace.csv\"\n", ""), "targets[1].path"),
        (("format = \"csv\"\n", ""), "targets[1].format"),
        (("time_column = \"time_ms\"\n", ""), "targets[1].time_column"),
        (("signal_column = \"force\"\n", ""), "targets[1].signal_column"),
        (("time_unit = \"ms\"\n", ""), "targets[1].time_unit"),
        (("signal = \"force\"\n", ""), "targets[1].signal"),
        (("value = 0.1578\n", ""), "parameters.k1.value"),
        (("[parameters.k2]\nvalue = 0.0628\nmin = 0.001\n", "[parameters.k2]\nvalue = 0.0628\n"),
         "parameters.k2.min"),
        (("[parameters.k2]\nvalue = 0.0628\nmin = 0.001\nmax = 10.0\n",
          "[parameters.k2]\nvalue = 0.0628\nmin = 0.001\n"), "parameters.k2.max"),
        (("dforce_dcalcium = 2.0\n", ""), "mechanics.dforce_dcalcium"),
    ],
)
def test_missing_required_keys(tmp_path, edit, field):
    expect_error(tmp_path, edits=[edit], field=field, contains="missing required key")


def test_missing_targets_and_parameters(tmp_path):
    expect_error(tmp_path, text=HEADER + PARAMETERS + REST, field="targets",
                 contains="at least one target")
    expect_error(tmp_path, text=HEADER + "targets = []\n" + PARAMETERS + REST, field="targets",
                 value=[], contains="at least one target")
    expect_error(tmp_path, text=HEADER + "[targets]\nkind = \"features\"\n" + PARAMETERS + REST,
                 field="targets", value={"kind": "features"}, contains="[[targets]]")
    expect_error(tmp_path, text=HEADER + FEATURES + REST, field="parameters",
                 contains="missing required table [parameters]")
    prior_line = "prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }\n"
    expect_error(tmp_path, edits=[(prior_line, prior_line + "[parameters.k1.extra]\n")],
                 field="parameters.k1.extra", value={}, contains="unknown key")


def test_parameter_entry_must_be_a_table(tmp_path):
    text = HEADER + FEATURES + "[parameters]\nk1 = 0.1578\n"
    expect_error(tmp_path, text=text, field="parameters.k1", value=0.1578,
                 contains="must be a table")


# --------------------------------------------------------------------------------------------------
# Bounds, values and priors of parameters
# --------------------------------------------------------------------------------------------------
def test_min_greater_than_max_is_an_error_not_a_swap(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k2]\nvalue = 0.0628\nmin = 0.001\nmax = 10.0\n",
                                   "[parameters.k2]\nvalue = 0.0628\nmin = 10.0\nmax = 0.001\n")],
                 field="parameters.k2.min", value=10.0, contains="must be less than max (0.001)")


def test_min_equal_to_max(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.onset]\nvalue = 2.0\nmin = -5.0\nmax = 10.0\n",
                                   "[parameters.onset]\nvalue = 2.0\nmin = 2.0\nmax = 2.0\n")],
                 field="parameters.onset.min", value=2.0, contains="must be less than max")


def test_value_outside_bounds(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k2]\nvalue = 0.0628\n",
                                   "[parameters.k2]\nvalue = 12.5\n")],
                 field="parameters.k2.value", value=12.5, contains="outside [min, max]")


def test_rate_min_must_be_positive(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k2]\nvalue = 0.0628\nmin = 0.001\n",
                                   "[parameters.k2]\nvalue = 0.0628\nmin = 0.0\n")],
                 field="parameters.k2.min", value=0.0, contains="must be > 0")
    expect_error(tmp_path, edits=[("[parameters.noise_sd]\nvalue = 0.01\nmin = 1e-5\n",
                                   "[parameters.noise_sd]\nvalue = 0.01\nmin = -1.0\n")],
                 field="parameters.noise_sd.min", value=-1.0, contains="must be > 0")


def test_scale_must_be_positive(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.p0]\n", ("[parameters.scale]\nvalue = 1.0\n"
                                   "min = -2.0\nmax = 2.0\n\n[parameters.p0]\n"))],
                 field="parameters.scale.min", value=-2.0, contains="must be > 0")


def test_fixed_rate_without_bounds_must_be_positive(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k1_star]\nvalue = 0.29\n",
                                   "[parameters.k1_star]\nvalue = -0.29\n")],
                 field="parameters.k1_star.value", value=-0.29, contains="must be positive")


def test_prior_support_must_contain_the_value(tmp_path):
    expect_error(tmp_path, edits=[("prior = { dist = \"lognormal\", median = 0.1578, sigma = 0.5 }",
                                   "prior = { dist = \"uniform\", lower = 0.2, upper = 1.0 }")],
                 field="parameters.k1.prior", value=0.1578,
                 contains=("zero density", "uniform on [0.2, 1]"))
    expect_error(tmp_path, edits=[("prior = { dist = \"normal\", mu = 0.0, sigma = 0.1 }",
                                   "prior = { dist = \"lognormal\", median = 0.5, sigma = 0.1 }")],
                 field="parameters.baseline.prior", value=0.0, contains="zero density")


def test_prior_must_overlap_the_bounds(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.onset]\nvalue = 2.0\nmin = -5.0\nmax = 10.0\n",
                                   ("[parameters.onset]\nvalue = 2.0\nmin = -5.0\nmax = 2.0\n"
                                   "prior = { dist = \"uniform\", lower = 2.0, upper = 3.0 }\n"))],
                 field="parameters.onset.prior", value=2.0, contains="does not overlap")


def test_uniform_prior_defaults_do_not_apply_to_unbounded_fixed_parameters(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.k1_star]\nvalue = 0.29\nvary = false\n",
                                   ("[parameters.k1_star]\nvalue = 0.29\nvary = false\n"
                                   "prior = { dist = \"uniform\" }\n"))],
                 field="parameters.k1_star.prior.lower", contains="missing required argument")


# --------------------------------------------------------------------------------------------------
# Rules across parameters and targets
# --------------------------------------------------------------------------------------------------
def test_shape_rates_must_be_declared(tmp_path):
    expect_error(tmp_path, edits=[(("[parameters.k3]\nvalue = 0.0172\nmin = 0.001\nmax = 10.0\n"
                                   "prior = { dist = \"uniform\" }\n"), ""),
                                  ("order = [\"k1\", \"k2\", \"k3\"]\n", "")],
                 field="parameters.k3", contains="must be declared")


def test_amplitude_factors_must_be_declared_without_amplitude(tmp_path):
    expect_error(tmp_path, edits=[(("[parameters.p0]\nvalue = 1.0\nmin = 0.5\nmax = 2.0\n"
                                   "vary = false\n"), "")],
                 field="parameters.p0", contains=("must be declared", "amplitude"))


def test_amplitude_excludes_varying_its_factors(tmp_path):
    expect_error(tmp_path, edits=[("[parameters.p0]\n", ("[parameters.amplitude]\nvalue = 0.0166\n"
                                   "min = 1e-4\nmax = 1.0\n\n[parameters.p0]\n"))],
                 field="parameters.k2_star.vary", value=True, contains="amplitude")


def test_no_varied_parameter(tmp_path):
    text = HEADER + FEATURES + '''\
[parameters.k1]
value = 0.1578
vary = false
[parameters.k2]
value = 0.0628
vary = false
[parameters.k3]
value = 0.0172
vary = false
[parameters.amplitude]
value = 0.0166
vary = false
'''
    expect_error(tmp_path, text=text, field="parameters",
                 value=["amplitude", "k1", "k2", "k3"], contains="no parameter varies")


def test_nuisance_parameters_need_a_trace(tmp_path):
    # onset may vary with a features target alone (its t_c includes the latency); baseline may not.
    expect_error(tmp_path, text=HEADER + FEATURES + PARAMETERS + REST,
                 field="parameters.baseline.vary", value=True, contains="no trace target uses it")


def test_trace_without_noise_sd_needs_a_noise_parameter(tmp_path):
    expect_error(tmp_path, edits=[(("[parameters.noise_sd]\nvalue = 0.01\nmin = 1e-5\nmax = 1.0\n"
                                   "prior = { dist = \"loguniform\", lower = 1e-5, "
                                   "upper = 1.0 }\n"),
                                   "")],
                 field="targets[1].noise_sd", contains="[parameters.noise_sd]")


def test_varied_noise_parameter_needs_a_trace_that_fits_noise(tmp_path):
    expect_error(tmp_path, edits=[("downsample = 2\n", "downsample = 2\nnoise_sd = 0.01\n")],
                 field="parameters.noise_sd.vary", value=True,
                 contains="every trace target gives its own noise_sd")


def test_csv_and_ddf_keys_do_not_mix(tmp_path):
    expect_error(tmp_path, edits=[("downsample = 2\n", "downsample = 2\nchannel = \"AI1\"\n")],
                 field="targets[1].channel", value="AI1", contains="only for format = 'ddf'")
    expect_error(tmp_path, edits=[("format = \"csv\"\n", "format = \"ddf\"\n")],
                 field="targets[1].time_column", value="time_ms",
                 contains="only for format = 'csv'")


def test_missing_trace_file(tmp_path):
    expect_error(tmp_path, edits=[("path = \"../data/trace.csv\"\n",
                                   "path = \"../data/missing.csv\"\n")],
                 field="targets[1].path", value="../data/missing.csv",
                 contains=("trace file not found", str(tmp_path / "data" / "missing.csv")))


def test_f_peak_needs_its_spread(tmp_path):
    expect_error(tmp_path, edits=[("f_peak_sd = 0.05\n", "")], field="targets[0].f_peak_sd",
                 value=1.0, contains="give both or neither")
    expect_error(tmp_path, edits=[("f_peak = 1.0\n", "")], field="targets[0].f_peak",
                 value=0.05, contains="give both or neither")


# --------------------------------------------------------------------------------------------------
# Constraints and walkers
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("order", "value", "contains"),
    [
        ('["k1", "k4"]', "k4", "is not a rate"),
        ('["k1", "onset"]', "onset", "is not a rate"),
        ('["k1", "k2", "k1"]', "k1", "more than once"),
        ('["k1_star", "k2"]', "k1_star", "is fixed"),
        ('["k3", "k2"]', ["k3", "k2"], "(k3 >= k2): k3 = 0.0172, k2 = 0.0628"),
        ('["k1"]', ["k1"], "at least two rates"),
        ('"k1 > k2"', "k1 > k2", "array of rate names"),
    ],
)
def test_order_constraint_errors(tmp_path, order, value, contains):
    expect_error(tmp_path, edits=[('order = ["k1", "k2", "k3"]', f"order = {order}")],
                 field="constraints.order", value=value, contains=contains)


def test_order_constraint_names_must_be_declared(tmp_path):
    text = HEADER + FEATURES + '''\
[parameters.k1]
value = 0.1578
min = 0.001
max = 10.0
[parameters.k2]
value = 0.0628
min = 0.001
max = 10.0
[parameters.k3]
value = 0.0172
min = 0.001
max = 10.0
[parameters.amplitude]
value = 0.0166
min = 1e-4
max = 1.0
[constraints]
order = ["k2_star", "k3"]
'''
    expect_error(tmp_path, text=text, field="constraints.order", value="k2_star",
                 contains="not declared")


def test_nwalkers_must_be_even_and_at_least_twice_the_varied_parameters(tmp_path):
    expect_error(tmp_path, edits=[("nwalkers = 16\n", "nwalkers = 17\n")], field="mcmc.nwalkers",
                 value=17, contains="must be even")
    error = expect_error(tmp_path, edits=[("nwalkers = 16\n", "nwalkers = 12\n")],
                         field="mcmc.nwalkers", value=12, contains=("2 x 7", "= 14"))
    assert "noise_sd" in error.message
    expect_error(tmp_path, edits=[("nwalkers = 16\n", "nwalkers = 1\n")], field="mcmc.nwalkers",
                 value=1, contains=">= 2")


# --------------------------------------------------------------------------------------------------
# Literature targets (the shipped table, src/twitchfit/literature.py)
# --------------------------------------------------------------------------------------------------
FEATURES_FROM_LITERATURE = f'''\
[[targets]]
kind = "features"
literature = "{WITH_SPREADS}"
'''


def test_literature_target_takes_times_and_spreads_from_the_table(tmp_path):
    from twitchfit.inputs.literature import load_literature

    row = load_literature().set_index("id").loc[WITH_SPREADS]
    spec = load_spec(write_spec(tmp_path, FULL, edits=[(FEATURES, FEATURES_FROM_LITERATURE)]))
    target = spec.targets[0]
    assert target.literature == WITH_SPREADS
    assert (target.t_c, target.t_c_sd, target.t_half, target.t_half_sd) == (
        row["t_c_ms"], row["t_c_sd_ms"], row["t_half_ms"], row["t_half_sd_ms"])
    assert (target.t_c, target.t_half) == (73.2, 180.0)  # as printed in the paper's Table 1
    assert target.source == row["source"] and "Sun" in target.source
    assert (target.t_c_sd_origin, target.t_half_sd_origin) == ("literature", "literature")
    assert target.f_peak is None
    json.dumps(spec.summary(), allow_nan=False)


def test_literature_spreads_can_be_overridden_or_filled(tmp_path):
    text = FEATURES_FROM_LITERATURE.replace(WITH_SPREADS, WITHOUT_SPREADS) + "t_c_sd = 3.0\n"
    spec = load_spec(write_spec(tmp_path, FULL, edits=[(FEATURES, text + "t_half_sd = 4.0\n")]))
    target = spec.targets[0]
    assert (target.t_c, target.t_c_sd, target.t_half, target.t_half_sd) == (53.0, 3.0, 52.0, 4.0)
    assert (target.t_c_sd_origin, target.t_half_sd_origin) == ("spec", "spec")
    spec = load_spec(write_spec(tmp_path, FULL, edits=[(FEATURES, FEATURES_FROM_LITERATURE
                                                        + "t_half_sd = 1.0\n")]))
    assert (spec.targets[0].t_c_sd, spec.targets[0].t_half_sd) == (2.1, 1.0)
    assert spec.targets[0].t_half_sd_origin == "spec"
    error = expect_error(tmp_path, edits=[(FEATURES, text)], field="targets[0].t_half_sd",
                         value=WITHOUT_SPREADS, contains="no positive spread for t_half")
    assert "give t_half_sd" in error.message


def test_literature_target_without_spreads_is_an_error_naming_the_id(tmp_path):
    expect_error(tmp_path, edits=[(FEATURES, FEATURES_FROM_LITERATURE.replace(WITH_SPREADS,
                                                                              WITHOUT_SPREADS))],
                 field="targets[0].t_c_sd", value=WITHOUT_SPREADS, contains="no positive spread")


def test_unknown_literature_id(tmp_path):
    error = expect_error(tmp_path, edits=[(FEATURES, FEATURES_FROM_LITERATURE.replace(
        WITH_SPREADS, "frog_tibialis_sun1996"))], field="targets[0].literature",
        value="frog_tibialis_sun1996", contains="unknown literature row id")
    assert WITH_SPREADS in error.message  # the literature module suggests the nearest ids
    expect_error(tmp_path, edits=[("temperature_c = 10\n", ("temperature_c = 10\n"
                                   "literature = \"nope\"\n"))],
                 field="condition.literature", value="nope", contains="unknown literature row id")


def test_literature_and_numbers_together(tmp_path):
    expect_error(tmp_path, edits=[(FEATURES, FEATURES_FROM_LITERATURE + "t_c = 70.0\n")],
                 field="targets[0].t_c", value=70.0, contains="not both")


def test_literature_id_must_be_a_string(tmp_path):
    expect_error(tmp_path, edits=[(FEATURES, "[[targets]]\nkind = \"features\"\nliterature = 3\n")],
                 field="targets[0].literature", value=3, contains="must be a literature row id")


def test_ddf_trace_refuses_time_unit(tmp_path):
    trace = '''\
[[targets]]
kind = "trace"
path = "../data/trace.csv"
format = "ddf"
time_unit = "s"
signal = "force"
noise_sd = 0.02
'''
    with pytest.raises(SpecError) as error:
        load_spec(write_spec(tmp_path, HEADER + trace + PARAMETERS + REST))
    assert error.value.field == "targets[0].time_unit"
    assert "only for format = 'csv'" in error.value.one_line()
