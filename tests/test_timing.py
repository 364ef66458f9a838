"""``twitchfit timing``: workloopR's isometric_timing definitions, checked on hand-computed arrays,
on the shipped recordings (against a plain-Python reading of the CSV) and on the noiseless model
twitch (against the exact features and scipy root finding); the model's set-point times of a fit;
and the command line's errors."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from twitchfit.cli import main
from twitchfit.errors import DataError
from twitchfit.inputs.traces import read_trace
from twitchfit.inputs.traces.timing import (
    check_set_points,
    isometric_timing,
    trace_timing,
    workloopr_clock,
)
from twitchfit.model.closed_form import force as model_force
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS
from twitchfit.model.registry import get_model
from twitchfit.results.timing import set_point_times

ROOT = Path(__file__).resolve().parents[1]
CSV_FILE = ROOT / "data" / "synthetic_frog_tibialis_10C.csv"
DDF_FILE = ROOT / "data" / "synthetic_frog_tibialis_10C.ddf"
CSV_OPTIONS = {"time_column": "time_ms", "signal_column": "force", "stimulus_column": "stimulus"}
PAPER = PAPER_PARAMETERS.as_dict()

# A constructed record, 1 ms per sample. Stimulus at sample 2 (force 1.0), peak 11.0 at sample 6,
# so X % is X / 100 * 10 + 1: 10 % -> 2.0, 50 % -> 6.0, 90 % -> 10.0 (all exact in binary).
TIME = np.arange(10.0)
FORCE = np.array([1.0, 1.2, 1.0, 2.0, 5.0, 9.0, 11.0, 8.0, 4.0, 1.5])
MARKER = np.array([0, 0, 1, 0, 0, 0, 0, 0, 0, 0])


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# -- the definitions, by hand ----------------------------------------------------------------------

def test_hand_computed_set_points():
    timing = isometric_timing(TIME, FORCE, MARKER, rising=(10, 90), relaxing=(90, 50, 10))
    fields = timing.workloopr_fields()
    # 10 %: force 2.0 at sample 3 is not strictly above 2.0, so the first above is sample 4.
    # 90 % (10.0): first and last above are both the peak, sample 6. 50 % (6.0): last above is
    # sample 7 (8.0). 10 % on the way down (2.0): last above is sample 8 (4.0).
    assert fields == {
        "time_stim": 2.0, "force_stim": 1.0, "time_peak": 6.0, "force_peak": 11.0,
        "time_rising_10": 4.0, "force_rising_10": 5.0, "time_rising_90": 6.0,
        "force_rising_90": 11.0, "time_relaxing_90": 6.0, "force_relaxing_90": 11.0,
        "time_relaxing_50": 7.0, "force_relaxing_50": 8.0, "time_relaxing_10": 8.0,
        "force_relaxing_10": 4.0}
    assert list(fields)[:4] == ["time_stim", "force_stim", "time_peak", "force_peak"]
    assert timing.time_to_peak_ms == 4.0
    assert [p.level for p in timing.set_points] == [2.0, 10.0, 10.0, 6.0, 2.0]
    summary = timing.summary()
    assert [p["after_stimulus_ms"] for p in summary["set_points"]] == [2.0, 4.0, 4.0, 5.0, 6.0]
    assert [p.get("after_peak_ms") for p in summary["set_points"]] == [None, None, 0.0, 1.0, 2.0]
    assert timing.notes == ()


def test_reference_is_the_force_at_the_stimulus_not_zero():
    """Shifting the whole record shifts every level and moves no sample."""
    shifted = isometric_timing(TIME, FORCE + 100.0, MARKER)
    plain = isometric_timing(TIME, FORCE, MARKER)
    assert [p.index for p in shifted.set_points] == [p.index for p in plain.set_points]
    assert shifted.force_stim == 101.0


def test_pre_stimulus_sample_above_a_rising_level_is_taken_with_a_note():
    """workloopR searches the whole record: a pre-stimulus spike above 10 % is its rising_10."""
    force = FORCE.copy()
    force[1] = 2.5
    timing = isometric_timing(TIME, force, MARKER, rising=(10,), relaxing=())
    assert timing.rising[0].index == 1
    assert "before the stimulus" in timing.notes[0]


def test_stimulus_is_the_first_sample_at_the_markers_maximum():
    marker = np.array([0, 0, 1, 0, 0, 3, 0, 0, 0, 0])  # which.max: sample 5, not the first edge
    timing = isometric_timing(TIME, FORCE, marker, pulse_train=False)
    assert timing.stimulus_index == 5 and timing.force_stim == 9.0
    assert timing.n_stimuli == 2


def test_peak_is_the_first_of_equal_maxima_and_may_precede_the_stimulus():
    force = np.array([1.0, 11.0, 1.0, 2.0, 5.0, 9.0, 11.0, 8.0, 4.0, 1.5])
    timing = isometric_timing(TIME, force, MARKER)
    assert timing.peak_index == 1
    assert any("before the stimulus" in note for note in timing.notes)


def test_pulse_train_gives_rising_set_points_only():
    marker = np.array([0, 0, 1, 0, 1, 0, 0, 0, 0, 0])
    timing = isometric_timing(TIME, FORCE, marker, rising=(10, 90), relaxing=(90, 50))
    assert timing.pulse_train and timing.n_stimuli == 2
    assert timing.relaxing == () and timing.relaxing_requested == (90.0, 50.0)
    assert list(timing.workloopr_fields()) == [
        "time_stim", "force_stim", "time_peak", "force_peak", "time_rising_10", "force_rising_10",
        "time_rising_90", "force_rising_90"]
    assert "pulse train or tetanus" in timing.notes[0]


def test_field_names_as_r_writes_them():
    timing = isometric_timing(TIME, FORCE, MARKER, rising=(12.5, 43), relaxing=(34,))
    assert list(timing.workloopr_fields())[4:] == [
        "time_rising_12.5", "force_rising_12.5", "time_rising_43", "force_rising_43",
        "time_relaxing_34", "force_relaxing_34"]


@pytest.mark.parametrize("phase, values, fragment", [
    ("rising", (90, 10), "must increase strictly"),
    ("rising", (10, 10), "must increase strictly"),
    ("relaxing", (50, 90), "must decrease strictly"),
    ("rising", (0, 50), "strictly between 0 and 100"),
    ("relaxing", (100,), "strictly between 0 and 100"),
    ("rising", (float("nan"),), "strictly between 0 and 100"),
    ("rising", ("a",), "must be numbers"),
])
def test_bad_set_points_are_refused(phase, values, fragment):
    with pytest.raises(DataError, match=fragment):
        check_set_points(values, phase)


def test_no_stimulus_and_no_twitch_are_refused():
    with pytest.raises(DataError, match="no stimulus"):
        isometric_timing(TIME, FORCE, np.zeros(10))
    with pytest.raises(DataError, match="no twitch"):
        isometric_timing(TIME, np.full(10, 3.0), MARKER)


# -- the shipped recordings ------------------------------------------------------------------------

def _plain_python_reading(path, rising, relaxing):
    """workloopR's rules written out over the CSV's rows with the csv module: the reference."""
    with open(path, newline="") as handle:
        rows = [(float(r["time_ms"]), float(r["force"]), float(r["stimulus"]))
                for r in csv.DictReader(handle)]
    stimulus = max(range(len(rows)), key=lambda i: (rows[i][2], -i))
    peak = max(range(len(rows)), key=lambda i: (rows[i][1], -i))
    f_stim, f_peak = rows[stimulus][1], rows[peak][1]
    out = {"stim": stimulus, "peak": peak}
    for x in rising:
        level = x / 100 * (f_peak - f_stim) + f_stim
        out[f"rising_{x}"] = next(i for i, row in enumerate(rows) if row[1] > level)
    for x in relaxing:
        level = x / 100 * (f_peak - f_stim) + f_stim
        out[f"relaxing_{x}"] = max(i for i, row in enumerate(rows) if row[1] > level)
    return out


def test_shipped_csv_matches_a_plain_python_reading():
    rising, relaxing = (10, 25, 50, 75, 90), (90, 75, 50, 25)
    timing = trace_timing(read_trace(CSV_FILE, **CSV_OPTIONS), rising, relaxing)
    expected = _plain_python_reading(CSV_FILE, rising, relaxing)
    found = {"stim": timing.stimulus_index, "peak": timing.peak_index,
             **{p.name: p.index for p in timing.set_points}}
    assert found == expected
    # The file: stimulus at 20 ms, the noisy peak sample at 53 ms (the model's t_c is 36.4 ms).
    assert (timing.time_stim_ms, timing.time_peak_ms) == (20.0, 53.0)


def test_shipped_csv_and_ddf_give_the_same_numbers():
    csv_trace = read_trace(CSV_FILE, **CSV_OPTIONS)
    ddf_trace = read_trace(DDF_FILE)
    from_csv, from_ddf = trace_timing(csv_trace), trace_timing(ddf_trace)
    assert from_csv.summary()["time_to_peak_ms"] == from_ddf.summary()["time_to_peak_ms"] == 33.0
    for a, b in zip(from_csv.set_points, from_ddf.set_points, strict=True):
        assert (a.name, a.index, a.time_ms) == (b.name, b.index, b.time_ms)
        # The .ddf holds the volts to 6 decimals at 1 mN/V: forces agree to 5e-7 mN.
        assert abs(a.force - b.force) <= 5e-7
    # workloopR's clocks: the CSV's time column in s; read_ddf's row r (from 1) at r / rate, one
    # sample (1 ms) later.
    csv_fields = from_csv.workloopr_fields(workloopr_clock(csv_trace))
    ddf_fields = from_ddf.workloopr_fields(workloopr_clock(ddf_trace))
    assert csv_fields["time_stim"] == pytest.approx(0.020, abs=1e-15)
    assert ddf_fields["time_stim"] == pytest.approx(0.021, abs=1e-15)
    for name in csv_fields:
        if name.startswith("time_"):
            assert ddf_fields[name] - csv_fields[name] == pytest.approx(0.001, abs=1e-15)


def test_ddf_calibration_offset_is_noted_and_moves_no_sample(tmp_path):
    """workloopR's read_ddf computes (volts + offset) * scale, twitchfit (volts - offset) * scale:
    the forces differ by a constant, the samples chosen do not."""
    from twitchfit.inputs.traces import write_ddf

    plain = write_ddf(tmp_path / "plain.ddf", FORCE, MARKER, sample_rate_hz=1000, scale=1.0)
    offset = write_ddf(tmp_path / "offset.ddf", FORCE, MARKER, sample_rate_hz=1000, scale=2.0,
                       offset=0.25)
    a, b = trace_timing(read_trace(plain)), trace_timing(read_trace(offset))
    assert [p.index for p in a.set_points] == [p.index for p in b.set_points]
    assert a.notes == ()
    assert "(volts + offset) * scale" in b.notes[0] and "+1 mN" in b.notes[0]


def test_ddf_tetanus_protocol_gives_rising_set_points_only(tmp_path):
    """workloopR's read_ddf makes a tetanus of a Stimulus-Tetanus protocol, whatever the marker."""
    from twitchfit.inputs.traces import write_ddf

    path = write_ddf(tmp_path / "tetanus.ddf", FORCE, MARKER, sample_rate_hz=1000)
    path.write_text(path.read_text().replace("Stimulus-Twitch", "Stimulus-Tetanus"))
    timing = trace_timing(read_trace(path))
    assert timing.n_stimuli == 1 and timing.pulse_train and timing.relaxing == ()
    assert trace_timing(read_trace(write_ddf(tmp_path / "twitch.ddf", FORCE, MARKER,
                                             sample_rate_hz=1000))).relaxing != ()


def test_dropped_final_zero_row_is_noted_where_it_would_matter(tmp_path):
    """The reader leaves out a final all-zero row (a DMC export artifact) that workloopR keeps; with
    a set-point force below 0 that row would be workloopR's last sample above it."""
    path = tmp_path / "negative.csv"
    rows = [f"{t},{f - 20.0},{m}" for t, f, m in zip(TIME, FORCE, MARKER)] + ["0,0,0"]
    path.write_text("time_ms,force,stimulus\n" + "\n".join(rows) + "\n")
    timing = trace_timing(read_trace(path, **CSV_OPTIONS))
    assert timing.relaxing[-1].index == 7  # as without the row
    assert any("final all-zero row" in note for note in timing.notes)


# -- the noiseless model twitch --------------------------------------------------------------------

@pytest.mark.parametrize("step", [1.0, 0.1])
def test_model_free_times_of_the_noiseless_twitch_are_within_one_sample(step):
    """First sample above a rising level is at most one step after the exact crossing, last sample
    above a relaxing level at most one step before it; the exact crossings are the closed-form
    features (t_c, t_c + t_half) and scipy's brentq on the closed form."""
    exact = twitch_features(**PAPER)
    # Stimulus at 0, force 0 before it.
    time = np.arange(-round(20 / step), round(400 / step) + 1) * step
    force = np.where(time > 0, model_force(np.clip(time, 0, None), **PAPER), 0.0)
    marker = (np.abs(time) < step / 2).astype(float)
    timing = isometric_timing(time, force, marker, rising=(10, 90), relaxing=(90, 50))
    assert timing.time_stim_ms == 0.0 and timing.force_stim == 0.0
    assert abs(timing.time_peak_ms - exact.t_c) <= step / 2 + 1e-12
    crossings = {}
    peak = exact.f_peak
    for x in (10, 90):
        crossings[f"rising_{x}"] = brentq(lambda t, x=x: model_force(t, **PAPER) - x / 100 * peak,
                                          1e-9, exact.t_c, xtol=1e-12)
    for x in (90, 50):
        crossings[f"relaxing_{x}"] = brentq(lambda t, x=x: model_force(t, **PAPER) - x / 100 * peak,
                                            exact.t_c, 400.0, xtol=1e-12)
    assert crossings["relaxing_50"] == pytest.approx(exact.t_c + exact.t_half, abs=1e-8)
    for point in timing.set_points:
        late = point.time_ms - crossings[point.name]
        # The sampled peak is below the exact one by a hair, so a level may sit a hair lower.
        assert (0.0 <= late < step) if point.phase == "rising" else (-step < late <= 0.0)
    # The model's own set points (bisection on the shape) hit the same crossings.
    model_times = set_point_times(get_model("biomimetic"), {**PAPER, "onset": 0.0}, (10, 90),
                                  (90, 50))
    assert model_times["peak"][0] == pytest.approx(exact.t_c, abs=1e-12)
    for name, value in crossings.items():
        assert model_times[name][0] == pytest.approx(value, abs=1e-8)


def test_model_set_points_follow_the_onset_and_many_draws():
    rng = np.random.default_rng(1234)
    draws = {"k1": 0.1578 * np.exp(rng.normal(0, 0.1, 70)), "k2": np.full(70, 0.0628),
             "k3": np.full(70, 0.0172), "k1_star": 0.29, "k2_star": 0.0572, "p0": 1.0,
             "onset": np.full(70, 2.5)}
    times = set_point_times(get_model("biomimetic"), draws, (50,), (50,))
    exact = twitch_features(draws["k1"], 0.29, 0.0628, 0.0572, 0.0172, 1.0)
    np.testing.assert_allclose(times["peak"], exact.t_c + 2.5, atol=1e-10)
    np.testing.assert_allclose(times["relaxing_50"], exact.t_c + exact.t_half + 2.5, atol=1e-7)


# -- the command line ------------------------------------------------------------------------------

def test_cli_json_has_workloopr_fields_in_seconds(capsys):
    status, out, err = run(capsys, "timing", DDF_FILE, "--json")
    assert status == 0, err
    payload = json.loads(out)
    assert payload["workloopR_time_unit"] == "s"
    assert payload["workloopR"]["time_stim"] == pytest.approx(0.021, abs=1e-15)
    assert payload["workloopR"]["time_peak"] == pytest.approx(0.054, abs=1e-15)
    assert payload["timing"]["time_to_peak_ms"] == 33.0
    assert payload["model"] is None


def test_cli_table_names_fields_and_units(capsys):
    status, out, _ = run(capsys, "timing", CSV_FILE, "--rising", "25,50,75", "--relaxing", "50")
    assert status == 0
    assert "time_rising_25" in out and "time_relaxing_50" in out and "time_relaxing_90" not in out
    assert "model-free numbers only" in out


def test_cli_pulse_train(capsys, tmp_path):
    path = tmp_path / "train.csv"
    rows = ["time_ms,force,stimulus"] + [f"{t},{f},{s}" for t, f, s in
                                         zip(TIME, FORCE, [0, 0, 1, 0, 1, 0, 0, 0, 0, 0])]
    path.write_text("\n".join(rows) + "\n")
    status, out, err = run(capsys, "timing", path, "--json")
    assert status == 0, err
    payload = json.loads(out)
    assert payload["timing"]["pulse_train"] is True
    assert [k for k in payload["workloopR"] if "relaxing" in k] == []
    assert payload["workloopR"]["time_rising_10"] == pytest.approx(0.004, abs=1e-15)
    status, _, err = run(capsys, "timing", path, "--result", tmp_path)
    assert status == 2 and "single twitches only" in err


@pytest.mark.parametrize("arguments, fragment", [
    (["missing.csv"], "file not found"),
    ([CSV_FILE, "--rising", "90,10"], "--rising: rising set points must increase"),
    ([CSV_FILE, "--rising", "0,50"], "--rising: set points must lie strictly between 0 and 100"),
    ([CSV_FILE, "--relaxing", "50,100"], "--relaxing: set points must lie strictly between"),
    ([CSV_FILE, "--relaxing", "90,x"], "--relaxing: must be comma-separated numbers"),
    ([CSV_FILE, "--stimulus-column", "stim"], "--stimulus-column: no column 'stim'"),
    ([DDF_FILE, "--time-unit", "s"], "--time-unit: is only for CSV files"),
    ([CSV_FILE, "--result", "no_such_folder"], "no_such_folder"),
])
def test_cli_errors_are_one_line_and_exit_2(capsys, arguments, fragment):
    status, out, err = run(capsys, "timing", *arguments)
    assert status == 2
    assert fragment in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_cli_without_a_stimulus_column(capsys, tmp_path):
    path = tmp_path / "no_marker.csv"
    path.write_text("time,force\n" + "".join(f"{t},{f}\n" for t, f in zip(TIME, FORCE)))
    status, _, err = run(capsys, "timing", path, "--time-column", "time")
    assert status == 2 and err.count("\n") == 1
    assert "--stimulus-column: no column 'stimulus'" in err


# -- with a fit ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_fit(tmp_path_factory):
    from spec_writers import trace_spec
    from twitchfit.fit.pipeline import run_fit
    from twitchfit.inputs.spec import load_spec
    from twitchfit.results.folder import write_result

    folder = tmp_path_factory.mktemp("timing_fit")
    spec = trace_spec(folder, "timing_trace", CSV_FILE, {"window": [0.0, 400.0]}, max_steps=1000)
    return write_result(run_fit(load_spec(spec), progress=False), folder / "out")


@pytest.mark.slow
def test_cli_with_result_gives_posterior_set_points(capsys, short_fit):
    import arviz as az

    status, out, err = run(capsys, "timing", CSV_FILE, "--result", short_fit, "--json")
    assert status == 0, err
    model = json.loads(out)["model"]
    points = {p["name"]: p for p in model["points"]}
    posterior = az.from_netcdf(str(short_fit / "posterior.nc")).posterior
    t_c = posterior["t_c"].values.ravel()
    t_half = posterior["t_half"].values.ravel()
    assert model["n_draws"] == t_c.size  # fewer than MAX_DRAWS: every draw
    # Independent path: the fit's own features (Halley iterations) against bisection on the shape.
    assert points["peak"]["median_ms"] == pytest.approx(np.median(t_c), abs=1e-8)
    assert points["relaxing_50"]["median_ms"] == pytest.approx(np.median(t_c + t_half), abs=1e-6)
    assert points["relaxing_50"]["q05_ms"] == pytest.approx(np.quantile(t_c + t_half, 0.05),
                                                            abs=1e-6)
    for point in points.values():
        assert point["q05_ms"] <= point["median_ms"] <= point["q95_ms"]
    status, out, _ = run(capsys, "timing", CSV_FILE, "--result", short_fit)
    assert "90 % interval" in out and "time to peak" in out


@pytest.mark.slow
def test_cli_with_the_result_of_another_file_exits_2(capsys, short_fit):
    status, _, err = run(capsys, "timing", DDF_FILE, "--result", short_fit)
    assert status == 2
    assert "was not fitted to" in err and err.count("\n") == 1
