"""Reading a window of a long record (``read_trace(..., read_window=...)``) against the full read.

The reference is the format's own reader on the whole file, cut to the rows within the window of
its first stimulus: the windowed read must give the same samples bit for bit (``np.array_equal``),
the same stimulus, unit, channel and the SHA-256 of the whole file, on small generated files,
whether it takes the quick way (PyArrow's streaming reader, several blocks) or falls back to a
whole read (a blank line, trailing all-zero rows). Errors in the window name the file's own row.
"""
from __future__ import annotations

import numpy as np
import pytest

from twitchfit.errors import DataError
from twitchfit.inputs.traces import read_trace, windowed, write_ddf

RATE_HZ = 10_000.0
CSV_OPTIONS = {"time_column": "time (s)", "signal_column": "force (mN)",
               "stimulus_column": "stimulus", "time_unit": "s"}
WINDOW = (-12.5, 30.05)


def _record(count=6000, seed=11):
    """Times (s), force (mN) and a marker: stimuli at 250 ms (5 samples high) and 450 ms."""
    rng = np.random.default_rng(seed)
    time_s = np.arange(count) / RATE_HZ
    since = np.clip(time_s * 1000.0 - 250.0, 0.0, None)
    force = 3.0 * since / 10.0 * np.exp(1.0 - since / 10.0) + rng.normal(0.0, 0.05, count)
    marker = np.zeros(count)
    marker[2500:2505] = 1.0
    marker[4500] = 1.0
    return time_s, force, marker


def _write_csv(path, time_s, force, marker, extra_line=None):
    rows = [f"{t:.10g},{f:.10g},{m:g}" for t, f, m in zip(time_s, force, marker)]
    if extra_line is not None:
        rows.insert(*extra_line)
    path.write_text("time (s),force (mN),stimulus\n" + "\n".join(rows) + "\n")
    return path


def _files(tmp_path):
    time_s, force, marker = _record()
    csv_path = _write_csv(tmp_path / "long.csv", time_s, force, marker)
    ddf_path = write_ddf(tmp_path / "long.ddf", force, marker, sample_rate_hz=RATE_HZ)
    return {"csv": (csv_path, CSV_OPTIONS), "ddf": (ddf_path, {})}


def _assert_window_of_full(path, fmt, options, window=WINDOW, how="window"):
    full = read_trace(path, fmt, **options)
    part = read_trace(path, fmt, read_window=window, **options)
    relative = full.time_ms - full.stimulus_ms
    rows = np.flatnonzero((relative >= window[0]) & (relative <= window[1]))
    assert part.metadata["read_window"]["read"] == how
    assert np.array_equal(part.time_ms, full.time_ms[rows])
    assert np.array_equal(part.signal, full.signal[rows])
    assert part.stimulus_ms == full.stimulus_ms
    assert (part.sha256, part.unit, part.channel) == (full.sha256, full.unit, full.channel)
    assert part.metadata["read_window"]["first_row"] == rows[0] + 1
    assert part.metadata["read_window"]["last_row"] == rows[-1] + 1
    return part, full


@pytest.mark.parametrize("block_bytes", [windowed.BLOCK_BYTES, 2048])
@pytest.mark.parametrize("fmt", ["csv", "ddf"])
def test_window_equals_the_full_read(tmp_path, monkeypatch, fmt, block_bytes):
    # small blocks: the window's start, the stimulus and its end fall in different blocks
    monkeypatch.setattr(windowed, "BLOCK_BYTES", block_bytes)
    path, options = _files(tmp_path)[fmt]
    part, _ = _assert_window_of_full(path, fmt, options)
    # 12.5 ms before the stimulus to 30.05 ms after it: 125 + 1 + 300 samples
    assert part.time_ms.shape[0] == 426
    assert part.metadata["stimulus_times_ms"] == [part.stimulus_ms]


def test_blank_line_falls_back_to_a_whole_read(tmp_path):
    time_s, force, marker = _record()
    path = _write_csv(tmp_path / "blank.csv", time_s, force, marker, extra_line=(100, ""))
    _assert_window_of_full(path, "csv", CSV_OPTIONS, how="whole")


def test_trailing_zero_rows_window_to_the_end(tmp_path):
    time_s, force, marker = _record()
    force[-1], marker[-1] = 0.0, 0.0
    path = write_ddf(tmp_path / "end.ddf", force, marker, sample_rate_hz=RATE_HZ)
    text = path.read_text().replace(f"\n{time_s.size - 1}\t", "\n0\t")  # DMC's final all-zero row
    path.write_text(text)
    part, full = _assert_window_of_full(path, "ddf", {}, window=(-10.0, 1e6), how="whole")
    assert full.metadata["trailing_zero_rows"]["n_rows"] == 1
    assert part.time_ms[-1] == full.time_ms[-1]


def test_bad_cell_in_the_window_names_the_files_row(tmp_path):
    time_s, force, marker = _record()
    path = _write_csv(tmp_path / "bad.csv", time_s, force, marker)
    lines = path.read_text().splitlines()
    lines[2601] = lines[2601].replace(",", ",x", 1)  # data row 2601, inside the window
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as full:
        read_trace(path, "csv", **CSV_OPTIONS)
    with pytest.raises(DataError) as part:
        read_trace(path, "csv", read_window=WINDOW, **CSV_OPTIONS)
    assert "row 2601" in full.value.message
    assert part.value.one_line() == full.value.one_line()


@pytest.mark.parametrize("window", [(5.0, 30.0), (-5.0, 0.0), (-5.0,), "x", (-1.0, float("nan"))])
def test_read_window_must_hold_the_stimulus(tmp_path, window):
    path, options = _files(tmp_path)["csv"]
    with pytest.raises(DataError) as error:
        read_trace(path, "csv", read_window=window, **options)
    assert error.value.field == "read_window"


def test_read_window_needs_a_marker_column(tmp_path):
    path, options = _files(tmp_path)["csv"]
    with pytest.raises(DataError) as error:
        read_trace(path, "csv", read_window=WINDOW, **{**options, "stimulus_column": None})
    assert error.value.field == "stimulus_column"


def _spec_target(path):
    return {"path": str(path), "time_column": "time (s)", "signal_column": "force (mN)",
            "time_unit": "s"}


@pytest.mark.slow
def test_spec_read_window_fits_the_rows_read(tmp_path):
    """``read_window`` in a spec: the prepared trace (baseline, samples) is that of a file holding
    only the rows of the window."""
    from spec_writers import trace_spec
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    time_s, force, marker = _record()
    long_path = _write_csv(tmp_path / "long.csv", time_s, force, marker)
    relative_ms = time_s * 1000.0 - 250.0
    inside = (relative_ms >= WINDOW[0]) & (relative_ms <= WINDOW[1])
    lines = long_path.read_text().splitlines()
    short_path = tmp_path / "short.csv"
    short_path.write_text("\n".join([lines[0]] + [lines[i + 1] for i in np.flatnonzero(inside)])
                          + "\n")
    window = {"window": [-10.0, 30.0]}
    windowed_spec = trace_spec(tmp_path, "windowed", long_path,
                               {**_spec_target(long_path), **window, "read_window": list(WINDOW)})
    short_spec = trace_spec(tmp_path, "short", short_path, {**_spec_target(short_path), **window})
    (read,), (short,) = (build_problem(load_spec(spec)).prepared_traces
                         for spec in (windowed_spec, short_spec))
    assert read.baseline == short.baseline and read.baseline_sd == short.baseline_sd
    assert np.array_equal(read.time_ms, short.time_ms)
    assert np.array_equal(read.signal, short.signal)


@pytest.mark.parametrize("target, key", [
    ({"read_window": [1.0, 30.0]}, "read_window"),
    ({"read_window": [-10.0, 30.0], "window": [-20.0, 20.0]}, "window"),
    ({"read_window": [-10.0, 30.0], "stimulus_column": None}, "read_window"),
    ({"read_window": [-10.0]}, "read_window"),
])
def test_spec_read_window_errors(tmp_path, target, key):
    from spec_writers import trace_spec
    from twitchfit.errors import SpecError
    from twitchfit.inputs.spec import load_spec

    time_s, force, marker = _record()
    path = _write_csv(tmp_path / "long.csv", time_s, force, marker)
    spec = trace_spec(tmp_path, "bad", path, {**_spec_target(path), **target})
    with pytest.raises(SpecError) as error:
        load_spec(spec)
    assert error.value.field == f"targets[0].{key}"
