"""Force as stress and length over the reference length (``normalise = "stress"``,
twitchfit.inputs.traces.normalise).

References are hand-computed: a .ddf written by write_ddf with a 2.5 mm^2 reference area and a
12 mm reference length (position channel 12.3 mm, then 11.7 mm), so stress = force [mN] / 2.5 in
kPa and L/L0 = 12.3/12 = 1.025 and 11.7/12 = 0.975. The volts carry 6 decimals of a 500 mN/V
calibration, so a force is exact to 0.5e-6 * 500 = 2.5e-4 mN, a stress to 1e-4 kPa.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from spec_writers import DDF_TARGET, trace_spec
from twitchfit.cli.main import main
from twitchfit.errors import DataError, SpecError
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.traces import read_csv_trace, read_ddf, write_ddf, write_trace_csv
from twitchfit.inputs.traces.normalise import STRESS_UNIT, to_stress
from twitchfit.model.synthetic import synthetic_twitch

AREA_MM2, LENGTH_MM = 2.5, 12.0
#: Largest error of a force read back from 6-decimal volts at 500 mN/V, mN.
FORCE_RESOLUTION = 0.5e-6 * 500.0


def _frame():
    return synthetic_twitch(pre_stimulus_ms=20.0, duration_ms=200.0, noise_sd=0.01, seed=6,
                            scale=40.0)


def _ddf(tmp_path, area=AREA_MM2, length=LENGTH_MM, units="mN", name="stress.ddf"):
    frame = _frame()
    position = np.where(np.arange(len(frame)) < 100, 12.3, 11.7)
    path = write_ddf(tmp_path / name, frame["force"], frame["stimulus"], sample_rate_hz=1000.0,
                     units=units, scale=500.0, position=position, reference_area_mm2=area,
                     reference_length_mm=length)
    return path, frame


def test_ddf_force_becomes_stress_in_kpa(tmp_path):
    path, frame = _ddf(tmp_path)
    trace = read_ddf(path)
    stress = to_stress(trace)
    assert stress.unit == STRESS_UNIT == "kPa"
    np.testing.assert_allclose(stress.signal, frame["force"].to_numpy() / 2.5, rtol=0,
                               atol=FORCE_RESOLUTION / 2.5)
    info = stress.metadata["normalisation"]
    assert info["area_mm2"] == 2.5 and info["factor"] == 1 / 2.5 and info["force_unit"] == "mN"
    assert info["area_from"] == "the header's Reference Area"
    length = info["length"]
    assert length["channel"] == "AI0" and length["unit"] == "mm"
    assert length["reference_length_mm"] == 12.0
    assert length["first"] == pytest.approx(1.025, abs=1e-12)
    assert length["max"] == pytest.approx(1.025, abs=1e-12)
    assert length["min"] == pytest.approx(0.975, abs=1e-12)
    n = len(frame)
    assert length["mean"] == pytest.approx((100 * 12.3 + (n - 100) * 11.7) / n / 12.0, abs=1e-12)


def test_gram_force_and_newton_convert_exactly(tmp_path):
    """1 g (gram-force) = 9.80665 mN, 1 N = 1000 mN: the factor is that over the area."""
    path, _ = _ddf(tmp_path, units="g", name="grams.ddf")
    assert to_stress(read_ddf(path)).metadata["normalisation"]["factor"] == 9.80665 / 2.5
    path, _ = _ddf(tmp_path, units="N", name="newtons.ddf")
    assert to_stress(read_ddf(path)).metadata["normalisation"]["factor"] == 1000.0 / 2.5


def test_stress_target_in_the_problem_and_summary(tmp_path):
    path, frame = _ddf(tmp_path)
    spec = load_spec(trace_spec(tmp_path, "stress", path, {"normalise": "stress"},
                                base=DDF_TARGET))
    prepared = build_problem(spec)
    plain = build_problem(load_spec(trace_spec(tmp_path, "force", path, base=DDF_TARGET)))
    # The fitted samples are the force ones over 2.5 (baseline subtracted from both alike).
    np.testing.assert_allclose(prepared.problem.traces[0].signal,
                               plain.problem.traces[0].signal / 2.5, rtol=1e-12, atol=1e-15)
    entry = prepared.targets[0]
    assert entry["normalise"] == "stress" and entry["data"]["unit"] == "kPa"
    assert entry["data"]["normalisation"]["area_mm2"] == 2.5
    # Targets without the option keep their summary keys as before.
    assert "normalise" not in plain.targets[0] and "normalisation" not in plain.targets[0]["data"]


def test_csv_stress_takes_the_area_from_the_spec(tmp_path):
    frame = _frame()
    csv = write_trace_csv(frame, tmp_path / "trace.csv")
    spec = load_spec(trace_spec(tmp_path, "csv_stress", csv,
                                {"signal_unit": "mN", "normalise": "stress",
                                 "reference_area_mm2": 0.8}))
    prepared = build_problem(spec)
    trace = prepared.prepared_traces[0].trace
    recorded = read_csv_trace(csv, "time_ms", "force", stimulus_column="stimulus").signal
    np.testing.assert_allclose(trace.signal, recorded / 0.8, rtol=1e-15, atol=0)
    info = prepared.targets[0]["data"]["normalisation"]
    assert info["area_from"] == "reference_area_mm2 in the spec" and info["length"] is None


def test_no_reference_area_is_refused_with_one_line(tmp_path, capsys):
    """A .ddf whose header says NaN: exit status 2 and one line naming the file, field, value."""
    path, _ = _ddf(tmp_path, area=None)
    with pytest.raises(DataError) as caught:
        to_stress(read_ddf(path))
    assert caught.value.field == "Reference Area" and caught.value.value == "NaN sq. mm"
    spec = trace_spec(tmp_path, "nan_area", path, {"normalise": "stress"}, base=DDF_TARGET)
    status = main(["fit", str(spec), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "Traceback" not in err[0]
    assert str(path) in err[0] and "Reference Area" in err[0] and "NaN" in err[0]


@pytest.mark.parametrize("target, field, text", [
    ({"signal_unit": "mN", "normalise": "stress"}, "targets[0].normalise",
     "needs the muscle's cross-sectional area"),
    ({"signal_unit": "mN", "reference_area_mm2": 1.0}, "targets[0].reference_area_mm2",
     "only used with normalise"),
    ({"signal_unit": "mN", "normalise": "stress", "reference_area_mm2": -1.0},
     "targets[0].reference_area_mm2", "must be > 0"),
    ({"signal_unit": "mN", "normalise": "strain", "reference_area_mm2": 1.0},
     "targets[0].normalise", "must be one of"),
])
def test_bad_normalise_keys_are_refused(tmp_path, target, field, text):
    csv = write_trace_csv(_frame(), tmp_path / "trace.csv")
    with pytest.raises(SpecError, match=text) as caught:
        load_spec(trace_spec(tmp_path, "bad", csv, target))
    assert caught.value.field == field


def test_ddf_target_may_not_state_an_area(tmp_path):
    path, _ = _ddf(tmp_path)
    with pytest.raises(SpecError, match="only for format = 'csv'"):
        load_spec(trace_spec(tmp_path, "ddf_area", path,
                             {"normalise": "stress", "reference_area_mm2": 1.0}, base=DDF_TARGET))


def test_length_without_reference_is_recorded_as_missing(tmp_path):
    path, _ = _ddf(tmp_path, length=None)
    length = to_stress(read_ddf(path)).metadata["normalisation"]["length"]
    assert length["reference_length_mm"] is None and length["mean"] is None
    assert "no reference length" in length["note"]
    assert math.isclose(read_ddf(path).metadata["length_channel"]["first"], 12.3, abs_tol=1e-5)
