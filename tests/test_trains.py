"""Pulse trains in the fit: stimulus times from the file or the spec reach the likelihood, and the
nonlinear models fit through the same pipeline from twitch times, from a trace and from a train."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from twitchfit.cli import main
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.model.registry import get_model

REPO_ROOT = Path(__file__).resolve().parents[1]
TETANUS_SPEC = REPO_ROOT / "fits" / "synthetic_tetanus_cooperative.toml"

STAGES = """
[least_squares]
n_starts = 2
seed = 1

[mcmc]
nwalkers = {walkers}
max_steps = 200
seed = 1234
check_every = 100
progress = false
"""


def _tetanus_spec(tmp_path, extra: str = "") -> str:
    """The shipped tetanus spec with ``extra`` lines in its trace target, in ``tmp_path``."""
    text = TETANUS_SPEC.read_text().replace("../data/", str(REPO_ROOT / "data") + "/")
    text = text.replace('noise = "auto"\n', 'noise = "auto"\n' + extra)
    path = tmp_path / "tetanus.toml"
    path.write_text(text)
    return str(path)


def test_file_markers_are_the_trains_stimuli():
    """The CSV's stimulus column marks a twitch's stimulus and, from 100 ms, 15 stimuli at 100 Hz:
    all reach the trace, 0 first, and the model's prediction is the response to the whole train."""
    prepared = build_problem(load_spec(TETANUS_SPEC))
    trace = prepared.problem.traces[0]
    assert trace.stimuli == pytest.approx(np.r_[0.0, np.arange(100.0, 241.0, 10.0)], abs=1e-9)
    assert prepared.targets[0]["data"]["stimuli_ms"][:3] == [0.0, 100.0, 110.0]
    problem = prepared.problem
    truth = {"k1": 0.3, "k2": 0.1, "k3": 0.05, "c50": 1.0, "n_hill": 3.0,
             "amplitude": 0.0514336337, "baseline": 0.0, "noise_sd": 0.006, "noise_ar1": 0.8}
    theta = np.array([[truth[name] for name in problem.varied_names]])
    full = problem.full_parameters(theta)
    train = problem.predicted_trace(full, trace)[0]
    assert np.max(train) == pytest.approx(1.0, abs=2e-3)  # the generator's noiseless peak
    # The residuals at the truth are the generator's noise: sd 0.01 (AR(1), 400 samples).
    assert np.std(trace.signal - train) == pytest.approx(0.01, rel=0.3)
    uniform = problem.log_likelihood(theta)
    direct = sum(-0.5 * np.sum(z * z) - s[0] - 0.5 * z.shape[1] * np.log(2 * np.pi)
                 for z, s in problem._standardised(theta))
    assert uniform[0] == pytest.approx(direct, rel=1e-12)


def test_spec_stimuli_override_the_file(tmp_path):
    """``stimuli = [0, 10]`` makes a doublet of the same record; ``[0]`` one twitch (no train)."""
    doublet = build_problem(load_spec(_tetanus_spec(tmp_path, "stimuli = [0, 10]\n")))
    assert doublet.problem.traces[0].stimuli == (0.0, 10.0)
    single = build_problem(load_spec(_tetanus_spec(tmp_path, "stimuli = [0]\n")))
    assert single.problem.traces[0].stimuli == () and not single.problem.traces[0].is_train


@pytest.mark.parametrize("value, words", [
    ("[5, 10]", "must start with 0"), ("[0, 10, 10]", "increase strictly"),
    ('"10"', "non-empty array"), ("[0, 1000]", "after the record's end")])
def test_bad_stimuli_are_one_line_and_exit_2(tmp_path, capsys, value, words):
    spec = _tetanus_spec(tmp_path, f"stimuli = {value}\n")
    assert main(["fit", spec, "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "stimuli" in error[0] and words in error[0], error
    assert not (tmp_path / "out").exists()


COOPERATIVE_PARAMETERS = """
[parameters.k1]
value = 0.2
min = 0.01
max = 5.0
prior = { dist = "loguniform", lower = 0.01, upper = 5.0 }

[parameters.k2]
value = 0.08
min = 0.01
max = 5.0
prior = { dist = "loguniform", lower = 0.01, upper = 5.0 }

[parameters.k3]
value = 0.04
min = 0.001
max = 5.0
prior = { dist = "loguniform", lower = 0.001, upper = 5.0 }

[parameters.c50]
value = 1.0
vary = false

[parameters.n_hill]
value = 2.0
vary = false

[parameters.amplitude]
value = 0.05
vary = false

[constraints]
order = ["k1", "k2"]
"""


@pytest.mark.slow
def test_cooperative_fits_from_twitch_times(tmp_path):
    """A features target (times of a cooperative twitch of known rates) through run_fit: the
    least-squares stage reproduces both times, and the posterior's t_c covers the target."""
    model = get_model("cooperative")
    truth = {"k1": np.array([0.3]), "k2": np.array([0.1]), "k3": np.array([0.05]),
             "c50": np.array([1.0]), "n_hill": np.array([2.0]), "amplitude": 0.05}
    features = model.shape_features(truth)
    t_c, t_half = float(features["t_c"][0]), float(features["t_half"][0])
    text = textwrap.dedent(f"""\
        name = "cooperative_times"
        title = "cooperative from times"
        model = "cooperative"

        [[targets]]
        kind = "features"
        t_c = {t_c}
        t_c_sd = 0.5
        t_half = {t_half}
        t_half_sd = 0.5
        """) + COOPERATIVE_PARAMETERS + STAGES.format(walkers=8)
    path = tmp_path / "times.toml"
    path.write_text(text)
    result = run_fit(str(path), progress=False)
    least = result.least_squares
    problem = result.prepared.problem
    predicted = problem.predicted_features(problem.full_parameters(least.values[None, :]))
    assert predicted["t_c"][0] == pytest.approx(t_c, abs=0.05)
    assert predicted["t_half"][0] == pytest.approx(t_half, abs=0.05)
    assert result.posterior is not None
    samples = problem.derived(result.posterior.flat_samples()[:200])["t_c"]
    assert np.quantile(samples, 0.01) < t_c < np.quantile(samples, 0.99)


@pytest.mark.slow
def test_ding2003_fits_a_trace_and_reports(tmp_path):
    """A noisy Ding twitch (published parameters) as a CSV through the pipeline: the summary names
    the model, and least squares recovers tau1 within 4 of its standard errors (which are
    under 1.25 % of it)."""
    model = get_model("ding2003")
    values = {"scaling_factor": 3.009, "tau1": 50.957, "tau2": 60.0, "km": 0.103, "tau_c": 20.0,
              "r0_offset": 1.04}
    time = np.arange(-20.0, 400.0, 2.0)
    arrays = {name: np.array([value]) for name, value in values.items()}
    force = values["scaling_factor"] * model.shape_matrix(time, arrays, np.zeros(1))[0]
    rng = np.random.default_rng(11)
    force = force + 0.3 * rng.standard_normal(time.size)
    rows = "\n".join(f"{t:g},{f:.9f},{int(t == 0.0)}" for t, f in zip(time, force))
    (tmp_path / "ding.csv").write_text("time_ms,force,stimulus\n" + rows + "\n")
    text = textwrap.dedent("""\
        name = "ding_trace"
        title = "Ding 2003 from a trace"
        model = "ding2003"

        [[targets]]
        kind = "trace"
        path = "ding.csv"
        format = "csv"
        time_column = "time_ms"
        signal_column = "force"
        stimulus_column = "stimulus"
        time_unit = "ms"
        signal = "force"
        noise = "white"
        noise_sd = 0.3

        [parameters.scaling_factor]
        value = 2.0
        min = 0.1
        max = 20.0
        prior = { dist = "loguniform", lower = 0.1, upper = 20.0 }

        [parameters.tau1]
        value = 40.0
        min = 2.0
        max = 500.0
        prior = { dist = "loguniform", lower = 2.0, upper = 500.0 }

        [parameters.tau2]
        value = 60.0
        vary = false

        [parameters.km]
        value = 0.2
        min = 0.01
        max = 5.0
        prior = { dist = "loguniform", lower = 0.01, upper = 5.0 }
        """) + STAGES.format(walkers=8)
    (tmp_path / "ding.toml").write_text(text)
    result = run_fit(str(tmp_path / "ding.toml"), progress=False)
    assert result.summary()["model"] == "ding2003"
    index = result.least_squares.names.index("tau1")
    value, error = result.least_squares.values[index], result.least_squares.stderr[index]
    assert abs(value - values["tau1"]) < 4.0 * error < 0.05 * values["tau1"]
    assert result.posterior is not None


def test_simulate_a_train_from_the_command_line(tmp_path, capsys):
    """``simulate --stimuli`` for the cascade writes the superposition of the closed-form twitch
    (paper parameters) shifted to each stimulus, to 1e-11 of the peak (the CSV keeps 12 digits);
    ``--frequencies`` for the cooperative model reports a curve that rises and stays below
    amplitude c50 / k3."""
    import json

    import pandas as pd

    from twitchfit.model.closed_form import force
    from twitchfit.model.parameters import PAPER_PARAMETERS

    out = tmp_path / "train.csv"
    assert main(["simulate", "--stimuli", "0,15,40", "--t-max", "300", "--dt", "0.5",
                 "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    expected = sum(force(np.clip(frame["t"].to_numpy() - start, 0.0, None),
                         **PAPER_PARAMETERS.as_dict()) for start in (0.0, 15.0, 40.0))
    assert np.max(np.abs(frame["F"] - expected)) < 1e-11 * np.max(expected)
    capsys.readouterr()
    assert main(["simulate", "--model", "cooperative", "--frequencies", "1,20,100,200",
                 "--train-ms", "300", "--json", "--out", str(tmp_path / "c.csv")]) == 0
    curve = json.loads(capsys.readouterr().out)["force_frequency"]
    peaks = np.array(curve["peak_force"])
    example = get_model("cooperative").example
    assert np.all(np.diff(peaks) > 0)
    assert peaks[-1] < example["amplitude"] * example["c50"] / example["k3"]


@pytest.mark.parametrize("arguments, words", [
    (["--model", "cooperative", "--set", "k9=1"], "no parameter 'k9'"),
    (["--model", "cooperative", "--set", "c50=-1"], "positive"),
    (["--stimuli", "0,5,5"], "increase strictly"),
    (["--model", "nope"], "--model must be one of")])
def test_simulate_bad_options_are_one_line(tmp_path, capsys, arguments, words):
    out = tmp_path / "x.csv"
    assert main(["simulate", *arguments, "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and words in error[0], error
    assert not out.exists()
