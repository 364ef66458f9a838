"""Tests of twitchfit.inputs.traces (CSV and Aurora .ddf readers, preprocessing) and
twitchfit.model.synthetic.

References are independent of the code under test: a hand-written .ddf in the layout of DMC v5.3
exports (ropensci/workloopR's inst/extdata/twitch.ddf) with calibrated values worked out by hand, an
ODE solution (scipy, rtol 1e-10) for the synthetic force, and explicit loops for block averages.
Seeds are fixed; statistical tolerances are 4 standard errors.
"""
from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from twitchfit.errors import DataError, ParameterError
from twitchfit.inputs.traces import (
    FORCE_UNITS,
    PreparedTrace,
    Trace,
    preprocess,
    read_csv_trace,
    read_ddf,
    read_trace,
    write_ddf,
    write_trace_csv,
)
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS
from twitchfit.model.synthetic import synthetic_twitch

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
SCRIPT = DATA / "make_synthetic_trace.py"
SHIPPED_CSV = DATA / "synthetic_frog_tibialis_10C.csv"
SHIPPED_DDF = DATA / "synthetic_frog_tibialis_10C.ddf"

# --------------------------------------------------------------------------------------------------
# A .ddf in the exact layout of a DMC v5.3 twitch export: ten channels, empty units for unused
# inputs, a TADs row, AO1 (force command) in mN like AI1, CRLF line ends. Force AI1 has scale 500
# mN/V and an offset of 0.1 V; the stimulus rises at sample 3 (0.3 ms at 10 kHz).

_ZEROS = "\t".join(["0.000000"] * 10)
# Test data rows: Sample, AI0-AI7, AO0, AO1, Stim (separated by spaces here, by tabs in the file).
_ROWS = [
    ("0 -6.004655 0.446521 -0.000242 0.000403 -0.019597 -0.002823"
     " -0.007662 -0.003468 0.000000 0.000000 0"),
    ("1 -6.003042 0.445876 0.000080 0.004274 -0.017016 -0.005404"
     " -0.008952 -0.002500 0.000000 0.000000 0"),
    ("2 -6.002397 0.445876 0.000403 -0.000565 -0.017016 -0.002178"
     " -0.003146 -0.005081 0.000000 0.000000 0"),
    ("3 -6.006591 0.448134 4.132906 0.988444 0.270396 0.095239"
     " 0.020402 0.013306 0.000000 0.000000 1"),
    ("4 -6.002075 0.447489 4.185809 1.727460 0.660710 0.234591"
     " 0.076853 0.032983 0.000000 0.000000 1"),
    ("5 -5.997559 0.448134 0.005564 1.294566 0.787803 0.327169"
     " 0.142012 0.052660 0.000000 0.000000 0"),
    ("6 -5.999816 0.447489 -0.003146 0.990702 0.802964 0.427812"
     " 0.207817 0.088788 0.000000 0.000000 0"),
]
REAL_LAYOUT = "\r\n".join([
    "DMCv5.3 Data File",
    "Sample Frequency (Hz): 10000",
    "Reference Area: NaN sq. mm",
    "Reference Force: NaN mN",
    "Reference Length: NaN mm",
    "Calibration Data:",
    "Channel\tAI0\tAI1\tAI2\tAI3\tAI4\tAI5\tAI6\tAI7\tAO0\tAO1",
    "Units\tmm\tmN\tTTL\t\t\t\t\t\tmm\tmN",
    "\t".join(["Scale (units/V)", "1.000000", "500.000000", "0.200000"] + ["0.000000"] * 5
              + ["1.000000", "500.000000"]),
    "\t".join(["Offset (volts)", "0.000000", "0.100000"] + ["0.000000"] * 8),
    "TADs\t" + _ZEROS,
    "Test Comments:",
    "",
    "",
    "Protocol Array:",
    "",
    "0.000000\tStimulus-Twitch\tStimulator\t.0003,.2\t",
    "0.400000\tStop\t\t\t",
    "",
    "",
    "Test Data in Volts:",
    "",
    "Sample\tAI0\tAI1\tAI2\tAI3\tAI4\tAI5\tAI6\tAI7\tAO0\tAO1\tStim",
    *(row.replace(" ", "\t") for row in _ROWS),
]) + "\r\n"

# (volts - 0.1 V) * 500 mN/V, worked out by hand from the AI1 column above.
REAL_LAYOUT_FORCE_MN = [173.2605, 172.938, 172.938, 174.067, 173.7445, 174.067, 173.7445]


@pytest.fixture
def real_layout(tmp_path):
    path = tmp_path / "twitch.ddf"
    path.write_bytes(REAL_LAYOUT.encode("latin-1"))
    return path


def _edit(path, old, new, count=1):
    text = _text(path)
    assert old in text
    path.write_bytes(text.replace(old, new, count).encode("utf-8"))
    return path


def _text(path):
    """The file's text with its line ends as they are (no newline translation)."""
    return path.read_bytes().decode("utf-8")


def _written_ddf(tmp_path, **options):
    """A synthetic twitch written with write_ddf; returns (path, frame)."""
    frame = synthetic_twitch(sample_rate_hz=2000.0, duration_ms=100.0, pre_stimulus_ms=10.0,
                             scale=40.0, baseline=2.5, noise_sd=0.2, seed=7)
    settings = {"sample_rate_hz": 2000.0, "units": "mN", "scale": 500.0, "offset": 0.25} | options
    path = write_ddf(tmp_path / "written.ddf", frame["force"], frame["stimulus"], **settings)
    return path, frame


# --------------------------------------------------------------------------------------------------
# read_ddf


def test_real_layout_calibration_stimulus_and_channel(real_layout):
    trace = read_ddf(real_layout)
    assert isinstance(trace, Trace)
    # AI1 is the only analog input in mN; AO1 (the force command, also mN) is not an input.
    assert trace.channel == "AI1" and trace.unit == "mN" and trace.signal_kind == "force"
    np.testing.assert_allclose(trace.signal, REAL_LAYOUT_FORCE_MN, rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace.time_ms, np.arange(7) * 0.1, rtol=0, atol=1e-12)
    assert trace.stimulus_ms == pytest.approx(0.3, abs=1e-12)
    assert trace.sample_rate_hz == pytest.approx(10000.0)
    assert trace.sha256 == hashlib.sha256(real_layout.read_bytes()).hexdigest()
    assert trace.source == str(real_layout)
    meta = trace.metadata
    assert meta["software"] == "DMCv5.3 Data File"
    assert meta["calibration"]["AI1"]["TADs"] == "0.000000"
    assert meta["calibration"]["AI3"]["Units"] == ""
    assert meta["protocol"][0] == ["0.000000", "Stimulus-Twitch", "Stimulator", ".0003,.2"]
    assert meta["stimulus_from"] == "Stim column"
    assert meta["stimulus_times_ms"] == pytest.approx([0.3])
    assert meta["calibration_formula"] == "(volts - offset) * scale"


def test_latin1_file_with_micro_sign(tmp_path):
    # DMC runs on Windows and writes 8-bit text; a unit of micronewtons arrives as Latin-1 "\xb5N".
    path = tmp_path / "micro.ddf"
    path.write_bytes(REAL_LAYOUT.replace("Units\tmm\tmN", "Units\tmm\t\u00b5N").encode("latin-1"))
    trace = read_ddf(path)
    assert trace.unit == "\u00b5N" and trace.channel == "AI1"


def test_explicit_channel_and_calcium(real_layout):
    _edit(real_layout, "Units\tmm\tmN\tTTL\t", "Units\tmm\tmN\tratio\t")
    calcium = read_ddf(real_layout, signal="calcium")
    assert calcium.channel == "AI2" and calcium.unit == "ratio" and calcium.signal_kind == "calcium"
    # AI2 volts times its scale 0.2 (offset 0), by hand.
    expected = [-0.0000484, 0.000016, 0.0000806, 0.8265812, 0.8371618, 0.0011128, -0.0006292]
    np.testing.assert_allclose(calcium.signal, expected, rtol=0, atol=1e-12)
    assert read_ddf(real_layout, channel="AI2", signal="calcium").channel == "AI2"
    with pytest.raises(DataError, match="signal must be one of") as caught:
        read_ddf(real_layout, signal="length")
    assert caught.value.field == "signal"


def test_round_trip_write_read(tmp_path):
    path, frame = _written_ddf(tmp_path)
    trace = read_ddf(path)
    # Volts are written with 6 decimals: physical values are within 0.5e-6 V * 500 mN/V.
    tolerance = 0.5e-6 * 500.0 + 1e-9
    np.testing.assert_allclose(trace.signal, frame["force"], rtol=0, atol=tolerance)
    np.testing.assert_allclose(trace.time_ms, frame["time_ms"], rtol=0, atol=1e-12)
    assert trace.stimulus_ms == pytest.approx(frame.attrs["stimulus_ms"], abs=1e-12)
    assert trace.sample_rate_hz == pytest.approx(2000.0)
    assert trace.channel == "AI1" and trace.unit == "mN"
    assert trace.metadata["offset_volts"] == 0.25 and trace.metadata["scale"] == 500.0


@pytest.mark.parametrize("unit", FORCE_UNITS)
def test_force_channel_chosen_by_unit(tmp_path, unit):
    # The force on AI0 and the position on AI1: the reader follows the units, not the position.
    path, frame = _written_ddf(tmp_path, units=unit)
    _edit(path, f"Units\tmm\t{unit}\tmm\t{unit}", f"Units\t{unit}\tmm\t{unit}\tmm")
    _edit(path, "Scale (units/V)\t1.000000\t500.000000", "Scale (units/V)\t500.000000\t1.000000")
    _edit(path, "Offset (volts)\t0.000000\t0.250000", "Offset (volts)\t0.250000\t0.000000")
    lines = _text(path).splitlines()
    start = lines.index("Sample\tAI0\tAI1\tAO0\tAO1\tStim") + 1
    for index in range(start, len(lines)):
        cells = lines[index].split("\t")
        cells[1], cells[2] = cells[2], cells[1]
        lines[index] = "\t".join(cells)
    path.write_bytes(("\n".join(lines) + "\n").encode("utf-8"))
    trace = read_ddf(path)
    assert trace.channel == "AI0" and trace.unit == unit
    np.testing.assert_allclose(trace.signal, frame["force"], rtol=0, atol=0.5e-6 * 500 + 1e-9)


def test_ambiguous_force_channel(real_layout):
    _edit(real_layout, "Units\tmm\tmN\tTTL", "Units\tmN\tmN\tTTL")
    with pytest.raises(DataError) as caught:
        read_ddf(real_layout)
    error = caught.value
    assert error.file == str(real_layout) and error.field == "channel"
    assert error.value == ["AI0", "AI1"]
    message = error.one_line()
    assert str(real_layout) in message and "AI0 [mN]" in message and "AI2 [TTL]" in message
    # Naming the channel resolves it.
    assert read_ddf(real_layout, channel="AI1").channel == "AI1"


def test_no_force_channel(real_layout):
    _edit(real_layout, "Units\tmm\tmN\tTTL", "Units\tmm\tV\tTTL")
    with pytest.raises(DataError, match=r"none of the input channels.*AI1 \[V\]") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "channel" and caught.value.file == str(real_layout)


def test_explicit_channel_errors(real_layout):
    with pytest.raises(DataError, match="no channel 'AI9'") as caught:
        read_ddf(real_layout, channel="AI9")
    assert caught.value.field == "channel" and caught.value.value == "AI9"
    with pytest.raises(DataError, match="unit 'mm', which is not a force unit") as caught:
        read_ddf(real_layout, channel="AI0")
    assert caught.value.field == "Units" and caught.value.value == "mm"


def test_missing_file(tmp_path):
    missing = tmp_path / "absent.ddf"
    with pytest.raises(DataError, match="file not found") as caught:
        read_ddf(missing)
    assert caught.value.file == str(missing) and caught.value.field == "path"
    assert str(missing) in caught.value.one_line()


def test_no_stim_column(real_layout):
    lines = _text(real_layout).split("\r\n")
    start = lines.index("Test Data in Volts:")
    lines = [line.rsplit("\t", 1)[0] if index > start else line for index, line in enumerate(lines)]
    real_layout.write_bytes("\r\n".join(lines).encode("utf-8"))
    with pytest.raises(DataError, match="no 'Stim' column") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "Stim" and caught.value.file == str(real_layout)
    # Without a stimulus column the trace has no stimulus, and preprocess needs one.
    trace = read_ddf(real_layout, stimulus_column=None)
    assert trace.stimulus_ms is None
    with pytest.raises(DataError, match="no stimulus time") as caught:
        preprocess(trace)
    assert caught.value.field == "stimulus_time"
    assert preprocess(trace, stimulus_time=0.3).steps[0] == {"step": "stimulus", "time_ms": 0.3,
                                                             "from": "spec"}


def test_stim_never_on(real_layout):
    real_layout.write_bytes(_text(real_layout).replace("\t1\r\n", "\t0\r\n").encode("utf-8"))
    with pytest.raises(DataError, match="no stimulus found") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "Stim"


def test_bad_numbers(real_layout):
    _edit(real_layout, "\t0.447489\t4.185809", "\t0.44x489\t4.185809")
    with pytest.raises(DataError, match=r"data row 5: not a finite number: '0.44x489'") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "AI1" and caught.value.value == "0.44x489"
    assert caught.value.file == str(real_layout)


def test_bad_calibration_and_header(real_layout, tmp_path):
    _edit(real_layout, "500.000000\t0.200000", "five\t0.200000")
    with pytest.raises(DataError, match="calibration of channel AI1") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "Scale (units/V)" and caught.value.value == "five"

    other = tmp_path / "other.ddf"
    other.write_bytes(REAL_LAYOUT.replace("(Hz): 10000", "(Hz): fast").encode())
    with pytest.raises(DataError, match="sample frequency") as caught:
        read_ddf(other)
    assert caught.value.field == "Sample Frequency (Hz)" and caught.value.value == "fast"

    other.write_bytes(REAL_LAYOUT.replace("DMCv5.3 Data File", "Some other file").encode())
    with pytest.raises(DataError, match="not an Aurora Scientific DMC data file"):
        read_ddf(other)

    other.write_bytes(REAL_LAYOUT.replace("Offset (volts)", "Zero (volts)").encode())
    with pytest.raises(DataError, match="no 'Offset' row") as caught:
        read_ddf(other)
    assert caught.value.field == "Offset"


def test_empty_data_table(real_layout):
    text = _text(real_layout)
    header = "Sample\tAI0\tAI1\tAI2\tAI3\tAI4\tAI5\tAI6\tAI7\tAO0\tAO1\tStim\r\n"
    real_layout.write_bytes(text[:text.index(header) + len(header)].encode("utf-8"))
    with pytest.raises(DataError, match="no rows") as caught:
        read_ddf(real_layout)
    assert caught.value.field == "Test Data in Volts"


def test_extra_calibration_rows_kept(real_layout):
    _edit(real_layout, "TADs\t", "TC Enabled\t" + "\t".join(["0"] * 10) + "\r\nTADs\t")
    trace = read_ddf(real_layout)
    assert trace.metadata["calibration"]["AI1"]["TC Enabled"] == "0"
    np.testing.assert_allclose(trace.signal, REAL_LAYOUT_FORCE_MN, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------------------------------
# read_csv_trace and read_trace


def test_csv_seconds_to_ms(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("t_s,force (mN),stim\n0.000,1.5,0\n0.001,1.5,0\n0.002,1.75,1\n0.003,2.0,1\n"
                    "0.004,1.0,0\n")
    trace = read_csv_trace(path, "t_s", "force (mN)", stimulus_column="stim", time_unit="s")
    np.testing.assert_allclose(trace.time_ms, [0.0, 1.0, 2.0, 3.0, 4.0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(trace.signal, [1.5, 1.5, 1.75, 2.0, 1.0])
    assert trace.stimulus_ms == pytest.approx(2.0, abs=1e-12)
    assert trace.unit == "mN" and trace.channel == "force (mN)"
    assert trace.sample_rate_hz == pytest.approx(1000.0)
    assert trace.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    same = read_trace(path, time_column="t_s", signal_column="force (mN)", stimulus_column="stim",
                      time_unit="s")
    np.testing.assert_array_equal(same.time_ms, trace.time_ms)


def test_csv_errors(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("time_ms,force\n0,1\n1,oops\n")
    with pytest.raises(DataError, match=r"row 2: not a finite number: 'oops'") as caught:
        read_csv_trace(path, "time_ms", "force")
    assert caught.value.field == "force" and caught.value.file == str(path)

    with pytest.raises(DataError, match="no column 'F'") as caught:
        read_csv_trace(path, "time_ms", "F")
    assert caught.value.field == "signal_column" and caught.value.value == "F"

    path.write_text("time_ms,force\n0,1\n0,2\n")
    with pytest.raises(DataError, match="increase strictly") as caught:
        read_csv_trace(path, "time_ms", "force")
    assert caught.value.field == "time_ms"

    path.write_text("time_ms,force,stim\n0,1,0\n1,2,0\n")
    with pytest.raises(DataError, match="no stimulus found") as caught:
        read_csv_trace(path, "time_ms", "force", stimulus_column="stim")
    assert caught.value.field == "stim"

    path.write_text("time_ms,force\n")
    with pytest.raises(DataError, match="no rows"):
        read_csv_trace(path, "time_ms", "force")

    path.write_text("time_ms,force\n0,\n")
    with pytest.raises(DataError, match="empty cell"):
        read_csv_trace(path, "time_ms", "force")

    with pytest.raises(DataError, match="time unit") as caught:
        read_csv_trace(path, "time_ms", "force", time_unit="min")
    assert caught.value.field == "time_unit"

    with pytest.raises(DataError, match="file not found") as caught:
        read_csv_trace(tmp_path / "none.csv", "time_ms", "force")
    assert caught.value.field == "path"

    with pytest.raises(DataError, match="unknown trace format") as caught:
        read_trace(path, format="xlsx")
    assert caught.value.field == "format"
    with pytest.raises(DataError, match="bad options for the csv reader") as caught:
        read_trace(path, time_column="time_ms", signal_column="force", channel="AI1")
    assert caught.value.field == "options"


# --------------------------------------------------------------------------------------------------
# preprocess


def _csv_trace(tmp_path, frame, name="trace.csv"):
    path = write_trace_csv(frame, tmp_path / name)
    return read_csv_trace(path, "time_ms", "force", stimulus_column="stimulus")


def test_baseline_is_the_offset(tmp_path):
    noise, offset, pre_ms = 0.05, 0.3, 200.0
    frame = synthetic_twitch(pre_stimulus_ms=pre_ms, duration_ms=300.0, baseline=offset,
                             noise_sd=noise, seed=11)
    prepared = preprocess(_csv_trace(tmp_path, frame))
    assert isinstance(prepared, PreparedTrace)
    n = 200
    # The model force is exactly 0 before the stimulus, so the segment is offset + noise:
    # mean within 4 standard errors, SD within 4 standard errors of an SD (noise / sqrt(2 (n - 1))).
    assert abs(prepared.baseline - offset) < 4 * noise / np.sqrt(n)
    assert abs(prepared.baseline_sd - noise) < 4 * noise / np.sqrt(2 * (n - 1))
    assert prepared.steps[1] == {"step": "baseline", "method": "pre-stimulus mean",
                                 "value": prepared.baseline, "sd": prepared.baseline_sd,
                                 "n_samples": n, "segment_ms": [-200.0, -1.0]}
    np.testing.assert_allclose(prepared.time_ms, frame["time_ms"] - pre_ms, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prepared.signal, frame["force"] - prepared.baseline, rtol=0,
                               atol=1e-9)
    assert prepared.steps[0] == {"step": "stimulus", "time_ms": 200.0, "from": "csv column"}


def test_window_and_downsample(tmp_path):
    frame = synthetic_twitch(sample_rate_hz=1000.0, pre_stimulus_ms=20.0, duration_ms=400.0,
                             noise_sd=0.01, seed=3)
    trace = _csv_trace(tmp_path, frame)
    prepared = preprocess(trace, window=[0.0, 100.0], downsample=3)
    # 101 samples from 0 to 100 ms; 33 blocks of 3, the last 2 samples dropped.
    base = preprocess(trace)
    kept_time = base.time_ms[(base.time_ms >= 0) & (base.time_ms <= 100)]
    kept_signal = base.signal[(base.time_ms >= 0) & (base.time_ms <= 100)]
    expected_time = [sum(kept_time[3 * b + j] for j in range(3)) / 3 for b in range(33)]
    expected_signal = [sum(kept_signal[3 * b + j] for j in range(3)) / 3 for b in range(33)]
    np.testing.assert_allclose(prepared.time_ms, expected_time, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prepared.signal, expected_signal, rtol=0, atol=1e-12)
    assert [step["step"] for step in prepared.steps] == ["stimulus", "baseline", "window",
                                                         "downsample"]
    assert prepared.steps[2] == {"step": "window", "start_ms": 0.0, "end_ms": 100.0,
                                 "n_samples": 101}
    assert prepared.steps[3] == {"step": "downsample", "factor": 3, "method": "block average",
                                 "n_samples": 33, "dropped_samples": 2}
    assert prepared.downsample_factor == 3
    summary = prepared.summary()
    assert summary["n_samples"] == 33 and summary["steps"] == prepared.steps
    # The baseline comes from the whole pre-stimulus segment, not from the window.
    assert prepared.baseline == base.baseline


def test_explicit_stimulus_overrides_file(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=100.0, noise_sd=0.0)
    prepared = preprocess(_csv_trace(tmp_path, frame), stimulus_time=15.0)
    assert prepared.steps[0] == {"step": "stimulus", "time_ms": 15.0, "from": "spec",
                                 "file_time_ms": 20.0}
    assert prepared.time_ms[0] == -15.0 and prepared.steps[1]["n_samples"] == 15


def test_preprocess_errors(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=100.0, noise_sd=0.01, seed=5)
    trace = _csv_trace(tmp_path, frame)
    cases = [
        ({"window": [50.0, 10.0]}, "window", "below its end"),
        # A window reaching past the record is clipped (test_window_past_the_record_is_clipped);
        # one entirely outside it is refused.
        ({"window": [-60.0, -30.0]}, "window", "outside the record"),
        ({"window": [150.0, 200.0]}, "window", "outside the record"),
        ({"window": [0.2, 0.8]}, "window", "holds no sample"),
        ({"window": [0.0]}, "window", "pair"),
        ({"downsample": 0}, "downsample", "positive integer"),
        ({"downsample": 2.0}, "downsample", "positive integer"),
        ({"downsample": 10_000}, "downsample", "exceeds"),
        ({"baseline": "median"}, "baseline", "pre_stimulus"),
        ({"stimulus_time": 500.0}, "stimulus_time", "outside the record"),
        ({"stimulus_time": float("nan")}, "stimulus_time", "finite"),
        ({"stimulus_time": 0.0}, "baseline", "0 sample"),
    ]
    for options, field, text in cases:
        with pytest.raises(DataError, match=text) as caught:
            preprocess(trace, **options)
        assert caught.value.field == field, options
        assert caught.value.file == trace.source


def test_no_pre_stimulus_segment(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=0.0, duration_ms=50.0, noise_sd=0.0)
    trace = _csv_trace(tmp_path, frame)
    with pytest.raises(DataError, match="cannot estimate the baseline"):
        preprocess(trace)
    prepared = preprocess(trace, baseline=None)
    assert prepared.baseline == 0.0 and prepared.baseline_sd is None
    assert prepared.steps[1]["method"] == "not subtracted"
    np.testing.assert_array_equal(prepared.signal, trace.signal)


def test_trace_arrays_are_read_only(tmp_path):
    trace = _csv_trace(tmp_path, synthetic_twitch(duration_ms=10.0))
    with pytest.raises(ValueError):
        trace.signal[0] = 1.0


# --------------------------------------------------------------------------------------------------
# synthetic_twitch against an independent ODE solution


def test_synthetic_twitch_matches_ode():
    p = PAPER_PARAMETERS
    onset, scale, baseline = 3.5, 2.0, 0.5
    frame = synthetic_twitch(sample_rate_hz=500.0, duration_ms=300.0, pre_stimulus_ms=10.0,
                             onset_ms=onset, scale=scale, baseline=baseline, noise_sd=0.0)

    def rhs(_, y):
        return [-p.k1 * y[0], p.k1_star * y[0] - p.k2 * y[1], p.k2_star * y[1] - p.k3 * y[2]]

    model_time = frame["time_ms"].to_numpy() - 10.0 - onset
    after = model_time >= 0
    solution = solve_ivp(rhs, (0.0, model_time[-1]), [p.p0, 0.0, 0.0], t_eval=model_time[after],
                         rtol=1e-10, atol=1e-13, method="DOP853")
    expected = np.full(model_time.shape, baseline)
    expected[after] += scale * solution.y[2]
    peak = scale * float(twitch_features(**p.as_dict()).f_peak)
    np.testing.assert_allclose(frame["force"], expected, rtol=0, atol=1e-8 * peak)
    assert frame["stimulus"].sum() == 1 and frame["stimulus"].iloc[5] == 1


def test_synthetic_noise_is_seeded():
    first = synthetic_twitch(noise_sd=0.01, seed=42)
    second = synthetic_twitch(noise_sd=0.01, seed=42)
    other = synthetic_twitch(noise_sd=0.01, seed=43)
    pd.testing.assert_frame_equal(first, second)
    assert not np.array_equal(first["force"], other["force"])
    assert first.attrs["seed"] == 42 and first.attrs["noise_sd"] == 0.01
    with pytest.raises(ParameterError) as caught:
        synthetic_twitch(pre_stimulus_ms=20.5)
    assert caught.value.field == "pre_stimulus_ms"
    with pytest.raises(ParameterError):
        synthetic_twitch(seed=-1)


# --------------------------------------------------------------------------------------------------
# The shipped synthetic trace


@pytest.mark.slow
def test_shipped_csv_is_what_the_script_writes(tmp_path):
    subprocess.run([sys.executable, str(SCRIPT), "--output-dir", str(tmp_path)], check=True,
                   capture_output=True, cwd=tmp_path)
    shipped = pd.read_csv(SHIPPED_CSV)
    regenerated = pd.read_csv(tmp_path / SHIPPED_CSV.name)
    assert list(shipped.columns) == ["time_ms", "force", "stimulus"] == list(regenerated.columns)
    np.testing.assert_array_equal(shipped["time_ms"], regenerated["time_ms"])
    np.testing.assert_array_equal(shipped["stimulus"], regenerated["stimulus"])
    # 10 significant digits are written; allow one unit in the last digit across platforms.
    np.testing.assert_allclose(shipped["force"], regenerated["force"], rtol=0, atol=1e-9)
    shipped_ddf = read_ddf(SHIPPED_DDF)
    regenerated_ddf = read_ddf(tmp_path / SHIPPED_DDF.name)
    np.testing.assert_allclose(shipped_ddf.signal, regenerated_ddf.signal, rtol=0, atol=1.001e-6)
    # The .ddf holds the same trace to its 6 decimals (scale 1 mN/V).
    np.testing.assert_allclose(shipped_ddf.signal, shipped["force"], rtol=0, atol=0.5e-6 + 1e-12)
    assert shipped_ddf.stimulus_ms == 20.0


def test_shipped_csv_matches_its_description():
    trace = read_csv_trace(SHIPPED_CSV, "time_ms", "force", stimulus_column="stimulus")
    np.testing.assert_array_equal(trace.time_ms, np.arange(421.0))
    assert trace.stimulus_ms == 20.0 and trace.sample_rate_hz == 1000.0
    peak = float(twitch_features(**PAPER_PARAMETERS.as_dict()).f_peak)
    noiseless = synthetic_twitch(scale=1.0 / peak, noise_sd=0.0)["force"].to_numpy()
    # Peak 1 within the 1 ms sampling (the sampled maximum sits within 0.5 ms of the true peak).
    assert 1.0 - 1e-3 < noiseless.max() <= 1.0 + 1e-12
    residual = trace.signal - noiseless
    n = residual.size
    assert abs(residual.mean()) < 4 * 0.01 / np.sqrt(n)
    assert abs(residual.std(ddof=1) - 0.01) < 4 * 0.01 / np.sqrt(2 * (n - 1))


# --------------------------------------------------------------------------------------------------
# What instruments really write: trailing all-zero rows, single-sample spikes, windows past the end,
# force units, DMC reference values.

def _zero_row_csv(tmp_path, frame, rows=1, name="zero_rows.csv"):
    """The frame as CSV with ``rows`` rows of zeros in every column appended."""
    path = write_trace_csv(frame, tmp_path / name)
    with path.open("a", encoding="utf-8") as handle:
        handle.write("0,0,0\n" * rows)
    return path


def test_trailing_all_zero_csv_rows_are_dropped_recorded_and_warned(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=200.0, noise_sd=0.01, seed=4)
    clean = preprocess(_csv_trace(tmp_path, frame, "clean.csv"))
    path = _zero_row_csv(tmp_path, frame, rows=2)
    trace = read_csv_trace(path, "time_ms", "force", stimulus_column="stimulus")
    # The time column going back to 0 would otherwise be refused; the two rows are left out.
    assert trace.n_samples == len(frame)
    assert trace.metadata["trailing_zero_rows"] == {
        "n_rows": 2, "data_rows": [len(frame) + 1, len(frame) + 2],
        "rule": "final rows exactly zero in every column"}
    prepared = preprocess(trace)
    step = prepared.steps[1]
    assert [s["step"] for s in prepared.steps] == ["stimulus", "artifacts", "baseline"]
    assert step["trailing_zero_rows"] == 2 and step["spikes_ms"] == []
    assert "2 final all-zero row(s)" in step["warning"] and str(path) in step["warning"]
    np.testing.assert_array_equal(prepared.signal, clean.signal)
    # A zero row that is not the last, or a last row with a nonzero time, is data.
    assert "trailing_zero_rows" not in _csv_trace(tmp_path, frame, "plain.csv").metadata


def test_trailing_all_zero_ddf_row_is_dropped(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=200.0, noise_sd=0.01, seed=4)
    path = write_ddf(tmp_path / "zero.ddf", frame["force"], frame["stimulus"],
                     sample_rate_hz=1000.0, scale=1.0)
    clean = read_ddf(path)
    with path.open("a", encoding="utf-8") as handle:
        handle.write("\t".join(["0"] + ["0.000000"] * 4 + ["0"]) + "\n")
    trace = read_ddf(path)
    assert trace.n_samples == clean.n_samples
    np.testing.assert_array_equal(trace.signal, clean.signal)
    assert trace.metadata["trailing_zero_rows"]["n_rows"] == 1
    assert preprocess(trace).steps[1]["trailing_zero_rows"] == 1


def test_single_sample_spikes_are_dropped_and_recorded(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=50.0, duration_ms=300.0, noise_sd=0.01, seed=8)
    spiked = frame.copy()
    # One spike before the stimulus (10 ms), one on the slow decay (250 ms after it), 100 noise sds.
    for time_ms in (10.0, 300.0):
        spiked.loc[spiked["time_ms"] == time_ms, "force"] += 1.0
    clean = preprocess(_csv_trace(tmp_path, frame, "clean.csv"))
    prepared = preprocess(_csv_trace(tmp_path, spiked, "spiked.csv"))
    step = prepared.steps[1]
    assert step["step"] == "artifacts" and step["trailing_zero_rows"] == 0
    assert step["spikes_ms"] == [-40.0, 250.0]
    # The robust noise estimate from 49 differences: within 30 %, about 2 of its standard errors.
    assert abs(step["noise_sd"] - 0.01) < 0.003
    assert "2 single-sample spike(s)" in step["warning"] and "-40, 250 ms" in step["warning"]
    assert prepared.n_samples == clean.n_samples - 2
    keep = ~np.isin(clean.time_ms, [-40.0, 250.0])
    np.testing.assert_allclose(prepared.time_ms, clean.time_ms[keep])
    # The baseline comes from the clean pre-stimulus samples: the spike does not move it.
    assert abs(prepared.baseline - clean.baseline) < 1e-3
    # artifact_sd=None keeps every sample.
    kept = preprocess(_csv_trace(tmp_path, spiked, "spiked.csv"), artifact_sd=None)
    assert kept.n_samples == clean.n_samples and "artifacts" not in [s["step"] for s in kept.steps]


def test_spike_rule_leaves_clean_twitches_alone(tmp_path):
    # Noisy and noise-free twitches, the paper's and one 10 times faster (every rate x 10),
    # sampled at 1 and 10 kHz: no sample qualifies.
    paper = PAPER_PARAMETERS.as_dict()
    fast = {name: value * 10.0 if name.startswith("k") else value for name, value in paper.items()}
    for seed, rate, noise, parameters in ((1, 1000.0, 0.01, paper), (2, 10000.0, 0.01, fast),
                                          (3, 1000.0, 0.001, fast), (4, 1000.0, 0.0, paper),
                                          (5, 1000.0, 0.01, fast)):
        frame = synthetic_twitch(parameters, sample_rate_hz=rate, pre_stimulus_ms=20.0,
                                 duration_ms=300.0, noise_sd=noise, seed=seed)
        prepared = preprocess(_csv_trace(tmp_path, frame), min_rise_sd=None if noise == 0 else 5)
        assert "artifacts" not in [step["step"] for step in prepared.steps], (seed, rate, noise)


def test_single_sample_artifact_rule_by_hand():
    from twitchfit.inputs.traces.preprocess import robust_noise_sd, single_sample_artifacts

    x = np.array([0.0, 0.1, -0.1, 5.0, 0.0, 0.05, 3.0, 3.1, 0.0, 0.0, 0.0, 4.0])
    # Index 3 jumps 5 from both neighbours, which agree (0.1 apart) and agree with theirs; 6 and 7
    # are a two-sample step, not a single-sample spike; the last sample jumps 4 from a flat end.
    assert single_sample_artifacts(x, noise_sd=0.1).tolist() == [3, 11]
    assert single_sample_artifacts(x, noise_sd=1.0).tolist() == []
    # The peak of a twitch sampled far too coarsely is not a spike: its neighbours' neighbours
    # differ from them.
    peak = np.array([0.0, 0.0, 1.0, 3.0, 1.05, 0.0, 0.0])
    assert single_sample_artifacts(peak, noise_sd=0.1).tolist() == []
    assert robust_noise_sd([1.0, 2.0]) is None
    rng = np.random.default_rng(0)
    assert abs(robust_noise_sd(rng.normal(0.0, 2.0, 20000)) - 2.0) < 0.05


def test_window_past_the_record_is_clipped_with_a_warning(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=100.0, noise_sd=0.01, seed=5)
    trace = _csv_trace(tmp_path, frame)
    prepared = preprocess(trace, window=[0.0, 200.0])
    step = prepared.steps[-1]
    assert step["step"] == "window" and step["requested_ms"] == [0.0, 200.0]
    assert (step["start_ms"], step["end_ms"]) == (0.0, 100.0) and step["n_samples"] == 101
    assert "reaches past the record" in step["warning"] and "[0, 100] ms" in step["warning"]
    np.testing.assert_array_equal(prepared.signal,
                                  preprocess(trace, window=[0.0, 100.0]).signal)
    start = preprocess(trace, window=[-30.0, 10.0]).steps[-1]
    assert (start["start_ms"], start["end_ms"]) == (-20.0, 10.0) and "warning" in start
    assert "warning" not in preprocess(trace, window=[0.0, 50.0]).steps[-1]


def test_signal_unit_from_the_header_or_the_argument(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=50.0, noise_sd=0.0)
    plain = write_trace_csv(frame, tmp_path / "plain.csv")
    named = write_trace_csv(frame.rename(columns={"force": "force (mN)"}), tmp_path / "named.csv")
    assert read_csv_trace(plain, "time_ms", "force").unit == "unspecified"
    assert read_csv_trace(plain, "time_ms", "force", unit="g").unit == "g"
    trace = read_csv_trace(named, "time_ms", "force (mN)")
    assert trace.unit == "mN" and trace.metadata["signal_unit_from"] == "column name"
    assert read_csv_trace(named, "time_ms", "force (mN)", unit="mN").unit == "mN"
    with pytest.raises(DataError, match="column name gives the force unit 'mN'") as caught:
        read_csv_trace(named, "time_ms", "force (mN)", unit="N")
    assert caught.value.field == "force (mN)"
    # force_mN is a name, not a unit.
    underscored = write_trace_csv(frame.rename(columns={"force": "force_mN"}),
                                  tmp_path / "underscored.csv")
    assert read_csv_trace(underscored, "time_ms", "force_mN").unit == "unspecified"


def test_ddf_reference_area_force_and_length(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=50.0, noise_sd=0.0)
    path = write_ddf(tmp_path / "reference.ddf", frame["force"], frame["stimulus"],
                     sample_rate_hz=1000.0, reference_area_mm2=1.5, reference_force=120.0,
                     reference_length_mm=27.5)
    assert "Reference Area: 1.5 sq. mm" in path.read_text()
    reference = read_ddf(path).metadata["reference"]
    assert reference["area"] == {"value": 1.5, "unit": "sq. mm", "text": "1.5 sq. mm"}
    assert reference["force"]["value"] == 120.0 and reference["force"]["unit"] == "mN"
    assert reference["length"]["value"] == 27.5 and reference["length"]["unit"] == "mm"
    # The shipped file has none (NaN).
    shipped = read_ddf(SHIPPED_DDF).metadata["reference"]
    assert all(entry["value"] is None for entry in shipped.values())
    assert shipped["area"]["unit"] == "sq. mm"
    with pytest.raises(ParameterError):
        write_ddf(tmp_path / "bad.ddf", frame["force"], frame["stimulus"], sample_rate_hz=1000.0,
                  reference_area_mm2=-1.0)


def test_spec_signal_unit_reaches_the_trace(tmp_path):
    from spec_writers import DDF_TARGET, trace_spec
    from twitchfit.errors import SpecError
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=200.0, noise_sd=0.01, seed=6)
    path = write_trace_csv(frame, tmp_path / "trace.csv")
    spec = load_spec(trace_spec(tmp_path, "unit", path, {"signal_unit": "mN"}))
    assert spec.targets[0].signal_unit == "mN"
    assert spec.targets[0].summary()["signal_unit"] == "mN"
    prepared = build_problem(spec)
    assert prepared.prepared_traces[0].trace.unit == "mN"
    assert prepared.targets[0]["data"]["unit"] == "mN"
    # Without it the plain column name says nothing.
    plain = build_problem(load_spec(trace_spec(tmp_path, "no_unit", path)))
    assert plain.prepared_traces[0].trace.unit == "unspecified"
    with pytest.raises(SpecError, match="must be one of") as caught:
        load_spec(trace_spec(tmp_path, "bad_unit", path, {"signal_unit": "kgf"}))
    assert caught.value.field == "targets[0].signal_unit"
    ddf = write_ddf(tmp_path / "trace.ddf", frame["force"], frame["stimulus"],
                    sample_rate_hz=1000.0)
    with pytest.raises(SpecError, match="only for format = 'csv'") as caught:
        load_spec(trace_spec(tmp_path, "ddf_unit", ddf, {"signal_unit": "mN"}, base=DDF_TARGET))
    assert caught.value.field == "targets[0].signal_unit"


@pytest.mark.slow
def test_fit_reports_dropped_artifacts_clipped_window_and_units(tmp_path):
    from spec_writers import trace_spec
    from twitchfit.fit.pipeline import run_fit

    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=400.0, noise_sd=0.01, seed=7)
    spiked = frame.copy()
    spiked.loc[spiked["time_ms"] == 350.0, "force"] += 0.5
    path = _zero_row_csv(tmp_path, spiked)
    spec = trace_spec(tmp_path, "artifacts", path, {"signal_unit": "mN", "window": [0.0, 1000.0]},
                      max_steps=1000)
    result = run_fit(spec, progress=False)
    text = " | ".join(result.warnings)
    assert "targets[0]: dropped 1 final all-zero row(s)" in text
    assert "1 single-sample spike(s)" in text and "330 ms" in text
    assert "reaches past the record" in text and "clipped to [0, 400] ms" in text
    summary = result.summary()
    assert summary["units"]["derived"]["f_peak"] == "mN"
    steps = summary["targets"][0]["data"]["steps"]
    assert [step["step"] for step in steps] == ["stimulus", "artifacts", "baseline", "window"]
    # The fit itself is unharmed: the dropped samples are not fitted.
    assert result.prepared.problem.traces[0].time_ms.size == 400


def test_ddf_reference_reaches_the_target_summary(tmp_path):
    from spec_writers import DDF_TARGET, trace_spec
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=200.0, noise_sd=0.01, seed=6)
    path = write_ddf(tmp_path / "trace.ddf", frame["force"], frame["stimulus"],
                     sample_rate_hz=1000.0, reference_area_mm2=2.25, reference_length_mm=31.0)
    prepared = build_problem(load_spec(trace_spec(tmp_path, "ddf", path, base=DDF_TARGET)))
    reference = prepared.targets[0]["data"]["reference"]
    assert reference["area"]["value"] == 2.25 and reference["area"]["unit"] == "sq. mm"
    assert reference["length"]["value"] == 31.0 and reference["force"]["value"] is None


def test_zero_rows_are_recorded_even_without_the_spike_search(tmp_path):
    frame = synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=100.0, noise_sd=0.01, seed=2)
    trace = read_csv_trace(_zero_row_csv(tmp_path, frame), "time_ms", "force",
                           stimulus_column="stimulus")
    step = preprocess(trace, artifact_sd=None).steps[1]
    assert step["trailing_zero_rows"] == 1 and "no spike search" in step["rule"]
    with pytest.raises(DataError) as caught:
        preprocess(trace, artifact_sd=0.0)
    assert caught.value.field == "artifact_sd"
