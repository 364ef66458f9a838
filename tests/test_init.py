"""``twitchfit init``: starter specs from the shipped recordings, twitch times and a Table 1 row.

References: the shipped synthetic traces are the paper's twitch (data/make_synthetic_trace.py,
peak 1.0, no latency), whose exact contraction time is 36.4290 ms
(:func:`twitchfit.model.scaled.reference_contraction_time`) and whose force falls to 5 % of the
peak at a time found here on a 0.01 ms grid of the closed-form solution. The fits (slow tests) use
the written spec unedited except for shorter sampling settings on the loaded object (fewer
autocorrelation times for convergence), so the suite stays fast.
"""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from twitchfit import simulate, twitch_features
from twitchfit.cli import main
from twitchfit.fit.pipeline import run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.model.scaled import reference_contraction_time

DATA = Path(__file__).resolve().parents[1] / "data"
TRACES = {"csv": DATA / "synthetic_frog_tibialis_10C.csv",
          "ddf": DATA / "synthetic_frog_tibialis_10C.ddf",
          "ar1": DATA / "synthetic_frog_tibialis_10C_ar1.csv"}
#: A Table 1 row the cascade reaches (t_half / t_c = 1.40).
REACHABLE_ROW = "rat_edl_27c_posterino2000"


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def _init(capsys, tmp_path, *argv, name="spec.toml"):
    out = tmp_path / "specs" / name
    out.parent.mkdir(exist_ok=True)
    status, stdout, stderr = run(capsys, "init", *argv, "--out", out)
    assert status == 0, stderr
    return out


def _paper_fall_time(fraction=0.05):
    """ms from the start to where the paper's twitch falls back below ``fraction`` of its peak."""
    frame = simulate(np.arange(0.0, 600.0, 0.01))
    force = frame["F"].to_numpy()
    peak = int(np.argmax(force))
    below = np.flatnonzero(force[peak:] < fraction * force[peak])
    return float(frame["t"].to_numpy()[peak + below[0]])


@pytest.mark.parametrize("kind", ["csv", "ddf", "ar1"])
def test_trace_starter_loads_with_data_scaled_choices(capsys, tmp_path, kind):
    out = _init(capsys, tmp_path, "--trace", TRACES[kind])
    spec = load_spec(out)
    target = spec.targets[0]
    # The path is written relative to the spec's folder and resolves to the recording.
    written = tomllib.loads(out.read_text(encoding="utf-8"))["targets"][0]["path"]
    assert not Path(written).is_absolute()
    assert (out.parent / written).resolve() == TRACES[kind].resolve()
    assert target.noise == "auto"
    assert spec.constraints == ("k1", "k2", "k3")
    # Window: to 5 % of the peak plus 25 %; noise moves the smoothed crossing by a few ms.
    assert target.window[0] == 0.0
    assert target.window[1] == pytest.approx(1.25 * _paper_fall_time(), rel=0.04)
    start = {name: parameter.value for name, parameter in spec.parameters.items()}
    rates = {name: start[name] for name in ("k1", "k2", "k3")}
    unit_peak = twitch_features(**rates, k1_star=1.0, k2_star=1.0, p0=1.0).f_peak
    # The starting amplitude gives the recorded peak (1.0 plus noise of sd 0.01).
    assert start["amplitude"] * unit_peak == pytest.approx(1.0, abs=0.03)
    # The starting rates give the paper's shape at the recording's sampled times: t_c within 10 %.
    assert twitch_features(**rates).t_c == pytest.approx(reference_contraction_time(), rel=0.10)
    # The noise prior is centred on the pre-stimulus sd (the truth: 0.01).
    assert spec.parameters["noise_sd"].prior.describe().startswith("log-normal")
    assert start["noise_sd"] == pytest.approx(0.01, rel=0.2)
    assert spec.parameters["onset"].vary


def test_init_comments_every_choice(capsys, tmp_path):
    text = _init(capsys, tmp_path, "--trace", TRACES["csv"]).read_text(encoding="utf-8")
    for phrase in ("time column: 'time_ms'", "stimulus column: 'stimulus'", "window [0,",
                   "noise sd", "[parameters.onset]\n# electromechanical latency"):
        assert phrase in text
    for section in text.split("\n[parameters.")[1:]:
        assert section.splitlines()[1].startswith("# "), section


def test_times_and_literature_starters_load(capsys, tmp_path):
    spec = load_spec(_init(capsys, tmp_path, "--times", "36.2", "58.4", name="times.toml"))
    target = spec.targets[0]
    assert (target.t_c, target.t_half) == (36.2, 58.4)
    assert (target.t_c_sd, target.t_half_sd) == pytest.approx((3.62, 5.84), rel=1e-12)
    assert not spec.parameters["amplitude"].vary
    spec = load_spec(_init(capsys, tmp_path, "--times", "36.2", "58.4", "--sd", "0.5", "0.7",
                           name="times_sd.toml"))
    assert (spec.targets[0].t_c_sd, spec.targets[0].t_half_sd) == (0.5, 0.7)
    spec = load_spec(_init(capsys, tmp_path, "--literature", REACHABLE_ROW, name="lit.toml"))
    assert spec.targets[0].literature == REACHABLE_ROW
    assert spec.condition.literature == REACHABLE_ROW


def test_literature_starter_has_the_table1_specs_priors(capsys, tmp_path):
    """The same priors as the committed fits/table1_<id>.toml (shared code, one source)."""
    spec = load_spec(_init(capsys, tmp_path, "--literature", REACHABLE_ROW))
    shipped = load_spec(Path(__file__).resolve().parents[1] / "fits"
                        / f"table1_{REACHABLE_ROW}.toml")
    for name in ("k1", "k2", "k3", "onset"):
        assert spec.parameters[name].prior == shipped.parameters[name].prior, name
        assert spec.parameters[name].value == shipped.parameters[name].value, name


@pytest.mark.parametrize("argv, field", [
    (["--trace", "missing.csv"], "--trace"),
    (["--literature", "no_such_row"], "--literature: unknown literature row id"),
    (["--times", "36.2", "0"], "--times"),
    (["--times", "36.2", "-3"], "--times"),
    (["--times", "36.2", "58.4", "--sd", "0", "1"], "--sd"),
    (["--times", "36.2", "58.4", "--model", "no_such_model"], "--model: unknown model"),
])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, argv, field):
    status, out, err = run(capsys, "init", *argv, "--out", tmp_path / "x.toml")
    assert status == 2
    assert err.startswith("twitchfit: error: ") and err.count("\n") == 1 and field in err
    assert not (tmp_path / "x.toml").exists()


def test_units_and_columns_from_a_header_with_units(capsys, tmp_path):
    """``time (s)``, ``tension (mN)``, ``trigger``: seconds, mN and the marker, by their names;
    the window (in ms after the stimulus) is the same as for the file in ms."""
    rows = DATA.joinpath("synthetic_frog_tibialis_10C.csv").read_text(encoding="utf-8")
    lines = rows.splitlines()[1:]
    converted = ["trigger,time (s),tension (mN)"]
    for line in lines:
        time, force, marker = line.split(",")
        converted.append(f"{marker},{float(time) / 1000:.6f},{force}")
    trace = tmp_path / "recording.csv"
    trace.write_text("\n".join(converted) + "\n", encoding="utf-8")
    out = _init(capsys, tmp_path, "--trace", trace)
    spec = load_spec(out)
    target = spec.targets[0]
    assert (target.time_column, target.signal_column, target.stimulus_column) == (
        "time (s)", "tension (mN)", "trigger")
    assert target.time_unit == "s"
    reference = load_spec(_init(capsys, tmp_path, "--trace", TRACES["csv"], name="ms.toml"))
    assert target.window == pytest.approx(reference.targets[0].window, abs=1e-9)
    assert "# in mN: the sd of the noise" in out.read_text(encoding="utf-8")


@pytest.mark.parametrize("divisor, unit", [(1000.0, "s"), (1.0, "ms")])
def test_time_unit_without_a_name_from_the_record_length(capsys, tmp_path, divisor, unit):
    """A bare ``time`` column: the 420 ms record spans 0.42 in seconds (< 10: s), 420 in ms."""
    lines = DATA.joinpath("synthetic_frog_tibialis_10C.csv").read_text(encoding="utf-8")
    converted = ["time,force,stimulus"]
    for line in lines.splitlines()[1:]:
        time, force, marker = line.split(",")
        converted.append(f"{float(time) / divisor:.6f},{force},{marker}")
    trace = tmp_path / "bare.csv"
    trace.write_text("\n".join(converted) + "\n", encoding="utf-8")
    out = _init(capsys, tmp_path, "--trace", trace)
    assert load_spec(out).targets[0].time_unit == unit
    assert f"time unit: {unit} assumed" in out.read_text(encoding="utf-8")


def test_no_stimulus_is_one_line_exit_2(capsys, tmp_path):
    trace = tmp_path / "no_marker.csv"
    trace.write_text("time_ms,force\n" + "".join(f"{i},{np.sin(i / 9):.4f}\n" for i in range(60)),
                     encoding="utf-8")
    status, out, err = run(capsys, "init", "--trace", trace, "--out", tmp_path / "x.toml")
    assert status == 2 and err.count("\n") == 1
    assert "no_marker.csv" in err and "--stimulus-column" in err


def test_a_record_without_a_twitch_is_refused(capsys, tmp_path):
    """Pure noise (sd 0.01) after a stimulus: the fit's no-twitch rule (5 noise sd), at init."""
    noise = np.random.default_rng(7).normal(0.0, 0.01, 300)
    trace = tmp_path / "flat.csv"
    trace.write_text("time_ms,force,stimulus\n" + "".join(
        f"{i},{value:.5f},{int(i == 20)}\n" for i, value in enumerate(noise)), encoding="utf-8")
    status, out, err = run(capsys, "init", "--trace", trace, "--out", tmp_path / "x.toml")
    assert status == 2 and err.count("\n") == 1 and "no twitch" in err
    assert not (tmp_path / "x.toml").exists()


def test_refuses_to_overwrite_without_force(capsys, tmp_path):
    out = tmp_path / "spec.toml"
    out.write_text("# mine\n", encoding="utf-8")
    status, _, err = run(capsys, "init", "--times", "36.2", "58.4", "--out", out)
    assert status == 2 and "--force" in err
    assert out.read_text(encoding="utf-8") == "# mine\n"
    status, _, err = run(capsys, "init", "--times", "36.2", "58.4", "--out", out, "--force")
    assert status == 0, err
    assert load_spec(out).targets[0].t_c == 36.2


def _quick_fit(path):
    """The spec as written, sampled with a shorter convergence rule (20 autocorrelation times,
    tau stable to 10 %)."""
    spec = load_spec(path)
    mcmc = dataclasses.replace(spec.mcmc, min_tau_multiple=20, tau_rtol=0.1, check_every=250,
                               progress=False)
    return run_fit(dataclasses.replace(spec, mcmc=mcmc), progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["csv", "ddf", "ar1"])
def test_trace_starter_fits_unedited(capsys, tmp_path, kind):
    result = _quick_fit(_init(capsys, tmp_path, "--trace", TRACES[kind]))
    assert result.status == "ok"
    t_c = np.median(result.posterior.derived["t_c"])
    assert t_c == pytest.approx(reference_contraction_time(), rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["--times", "36.2", "58.4"], ["--literature", REACHABLE_ROW]])
def test_times_starters_fit_unedited(capsys, tmp_path, argv):
    result = _quick_fit(_init(capsys, tmp_path, *argv))
    assert result.status == "ok"
