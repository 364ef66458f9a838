"""Synthetic twitch recordings: model force plus Gaussian noise, written as CSV or Aurora ``.ddf``.

:func:`synthetic_twitch` samples the model twitch (:func:`twitchfit.model.closed_form.force`) on a regular grid
with a pre-stimulus segment, an offset, a scale and seeded Gaussian noise. :func:`write_trace_csv`
writes such a frame with a fixed number format, so a file is reproduced byte for byte.
:func:`write_ddf` writes a force record in the text layout of Aurora Scientific's DMC software,
which :func:`twitchfit.inputs.traces.read_ddf` reads back. These helpers make test data and the shipped
example ``data/synthetic_frog_tibialis_10C.csv``. They are not used to fit anything.

Times are in ms and rates in 1/ms.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .closed_form import force as model_force
from .parameters import PAPER_PARAMETERS, PARAMETER_NAMES, ModelParameters

#: Default seed of :func:`synthetic_twitch` (the year of the paper, 2004-01-01).
DEFAULT_SEED = 20040101

#: Number format of :func:`write_trace_csv`: ten significant digits, far below any noise level used.
CSV_FLOAT_FORMAT = "%.10g"


def _finite(name, value, minimum=None, strictly=False):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError("must be a number", field=name, value=value) from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ParameterError("must be a finite number", field=name, value=value)
    if minimum is not None and (number <= minimum if strictly else number < minimum):
        relation = ">" if strictly else ">="
        raise ParameterError(f"must be {relation} {minimum}", field=name, value=value)
    return number


def _samples(name, duration_ms, sample_rate_hz):
    count = duration_ms * sample_rate_hz / 1000.0
    whole = round(count)
    if abs(count - whole) > 1e-9 * max(1.0, count):
        raise ParameterError("must be a whole number of sampling intervals "
                             f"({1000.0 / sample_rate_hz!r} ms)", field=name, value=duration_ms)
    return int(whole)


def _parameter_dict(parameters):
    if isinstance(parameters, ModelParameters):
        return parameters.as_dict()
    if isinstance(parameters, Mapping):
        unknown = sorted(set(parameters) - set(PARAMETER_NAMES))
        if unknown:
            raise ParameterError(f"unknown model parameter (expected {', '.join(PARAMETER_NAMES)})",
                                 field=unknown[0], value=parameters[unknown[0]])
        return {name: float(value) for name, value in parameters.items()}
    raise ParameterError("must be a ModelParameters or a mapping of parameter names to values",
                         field="parameters", value=parameters)


def synthetic_twitch(parameters=PAPER_PARAMETERS, sample_rate_hz=1000.0, duration_ms=400.0,
                     pre_stimulus_ms=20.0, onset_ms=0.0, scale=1.0, baseline=0.0, noise_sd=0.01,
                     seed=DEFAULT_SEED) -> pd.DataFrame:
    """Sample a model twitch with baseline and Gaussian noise, as an instrument would record it.

    The force at record time ``t`` is ``F(t - stimulus - onset) * scale + baseline + noise``, where
    ``F`` is the exact model force (zero before its start) and the noise is independent, normal,
    with mean 0 and SD ``noise_sd``, drawn from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    parameters : ModelParameters or mapping
        Model parameters (rates in 1/ms); a mapping may omit ``p0`` (then 1).
    sample_rate_hz : float, Hz
        Sampling rate.
    duration_ms : float, ms
        Length of the record after the stimulus, a whole number of sampling intervals.
    pre_stimulus_ms : float, ms
        Length of the record before the stimulus, a whole number of sampling intervals (the stimulus
        falls on a sample).
    onset_ms : float, ms
        Delay from the stimulus to the start of the model twitch, >= 0 (need not fall on a sample).
    scale : float
        Factor on the model force (e.g. ``1 / f_peak`` for a peak of 1).
    baseline : float
        Constant added to every sample (a passive force).
    noise_sd : float
        SD of the Gaussian noise, >= 0 (0 gives the noiseless trace and draws nothing).
    seed : int or numpy.random.Generator
        Seed of the noise (recorded in ``attrs``), or a generator to draw from.

    Returns
    -------
    pandas.DataFrame
        Columns ``time_ms`` (record clock, 0 at the first sample; the stimulus is at
        ``pre_stimulus_ms``), ``force`` and ``stimulus`` (1 at the stimulus sample, else 0), with
        ``1 + (pre_stimulus_ms + duration_ms) * sample_rate_hz / 1000`` rows. ``attrs`` records
        every argument (the parameters as a dict, the seed as an int or ``"Generator"``).

    Raises
    ------
    ParameterError
        If a parameter or argument is not a finite number in its allowed range, or the durations are
        not whole numbers of sampling intervals.
    """
    rates = _parameter_dict(parameters)
    sample_rate_hz = _finite("sample_rate_hz", sample_rate_hz, 0.0, strictly=True)
    duration_ms = _finite("duration_ms", duration_ms, 0.0, strictly=True)
    pre_stimulus_ms = _finite("pre_stimulus_ms", pre_stimulus_ms, 0.0)
    onset_ms = _finite("onset_ms", onset_ms, 0.0)
    scale = _finite("scale", scale)
    baseline = _finite("baseline", baseline)
    noise_sd = _finite("noise_sd", noise_sd, 0.0)
    if isinstance(seed, np.random.Generator):
        generator, seed_record = seed, "Generator"
    elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        generator, seed_record = np.random.default_rng(int(seed)), int(seed)
    else:
        raise ParameterError("must be a non-negative integer or a numpy.random.Generator",
                             field="seed", value=seed)
    before = _samples("pre_stimulus_ms", pre_stimulus_ms, sample_rate_hz)
    after = _samples("duration_ms", duration_ms, sample_rate_hz)
    interval_ms = 1000.0 / sample_rate_hz
    time_ms = np.arange(before + after + 1) * interval_ms
    stimulus_ms = before * interval_ms
    values = model_force(time_ms - stimulus_ms - onset_ms, **rates) * scale + baseline
    if noise_sd > 0.0:
        values = values + generator.normal(0.0, noise_sd, size=time_ms.shape[0])
    marker = np.zeros(time_ms.shape[0], dtype=np.int64)
    marker[before] = 1
    frame = pd.DataFrame({"time_ms": time_ms, "force": values, "stimulus": marker})
    frame.attrs.update({
        "parameters": dict(rates), "sample_rate_hz": sample_rate_hz, "duration_ms": duration_ms,
        "pre_stimulus_ms": pre_stimulus_ms, "stimulus_ms": stimulus_ms, "onset_ms": onset_ms,
        "scale": scale, "baseline": baseline, "noise_sd": noise_sd, "seed": seed_record,
    })
    return frame


def write_trace_csv(frame: pd.DataFrame, path) -> Path:
    """Write a frame from :func:`synthetic_twitch` as CSV with a fixed number format.

    Floats are written with :data:`CSV_FLOAT_FORMAT` and ``\\n`` line ends, without the index, so
    the same frame always gives the same bytes.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    frame.to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
    return path


def _format_number(value) -> str:
    """DMC writes six decimals; use more only where six would change the value."""
    text = f"{value:.6f}"
    return text if float(text) == value else f"{value:.17g}"


def _array(name, values, length=None):
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError("must be an array of numbers", field=name, value=None) from None
    if array.ndim != 1 or array.shape[0] == 0:
        raise ParameterError("must be a non-empty 1-D array", field=name, value=array.shape)
    if length is not None and array.shape[0] != length:
        raise ParameterError(f"must have {length} samples like force, got {array.shape[0]}",
                             field=name, value=array.shape[0])
    if not np.isfinite(array).all():
        raise ParameterError("must hold finite numbers only", field=name,
                             value=float(array[~np.isfinite(array)][0]))
    return array


def write_ddf(path, force, stimulus, *, sample_rate_hz, units="mN", scale=500.0, offset=0.0,
              position=None, position_units="mm", position_scale=1.0, position_offset=0.0,
              decimals=6, comments="") -> Path:
    """Write a force record as an Aurora Scientific DMC text data file (``.ddf``).

    The layout follows DMC v5.3 exports: header lines, a ``Calibration Data:`` table over the
    channels ``AI0`` (position), ``AI1`` (force), ``AO0`` and ``AO1`` (the length and force
    commands, written as 0 V, with the same units as the inputs, as DMC does), ``Test Comments:``, a
    ``Protocol Array:`` with one ``Stimulus-Twitch`` line per stimulus, and ``Test Data in Volts:``
    with columns ``Sample AI0 AI1 AO0 AO1 Stim``. Volts are ``physical / scale + offset``, the
    inverse of :func:`twitchfit.inputs.traces.read_ddf`'s ``(volts - offset) * scale``. Sample ``k`` is at
    time ``k / sample_rate_hz``.

    Parameters
    ----------
    path : str or path-like
        File to write (its folder must exist).
    force : array_like, shape (n,)
        Force in ``units``.
    stimulus : array_like, shape (n,)
        Stimulus marker, 0 or 1 per sample (written as integers).
    sample_rate_hz : float, Hz
        Sampling rate, written as ``Sample Frequency (Hz)``.
    units : str
        Unit of the force channel.
    scale : float, units per volt
        Calibration scale of the force channel (nonzero).
    offset : float, V
        Calibration offset of the force channel.
    position : array_like, shape (n,), optional
        Position in ``position_units`` (default: zeros).
    position_units, position_scale, position_offset
        Unit and calibration of the position channel.
    decimals : int
        Decimals of the volts (DMC writes 6). A value is then off by at most
        ``0.5 * 10**-decimals * |scale|`` in physical units.
    comments : str
        Text for the ``Test Comments:`` section.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ParameterError
        If an array is empty, not 1-D, of the wrong length or not finite, the marker holds values
        other than 0 and 1, or a calibration value or the rate is not a finite number (or a scale
        is 0).
    """
    force = _array("force", force)
    count = force.shape[0]
    marker = _array("stimulus", stimulus, count)
    if not np.isin(marker, (0.0, 1.0)).all():
        raise ParameterError("must hold 0 or 1 per sample", field="stimulus",
                             value=float(marker[~np.isin(marker, (0.0, 1.0))][0]))
    position = np.zeros(count) if position is None else _array("position", position, count)
    sample_rate_hz = _finite("sample_rate_hz", sample_rate_hz, 0.0, strictly=True)
    for name, value in (("scale", scale), ("position_scale", position_scale)):
        if _finite(name, value) == 0.0:
            raise ParameterError("must be nonzero", field=name, value=value)
    scale, position_scale = float(scale), float(position_scale)
    offset = _finite("offset", offset)
    position_offset = _finite("position_offset", position_offset)
    if isinstance(decimals, bool) or not isinstance(decimals, (int, np.integer)) or decimals < 0:
        raise ParameterError("must be a non-negative integer", field="decimals", value=decimals)

    force_volts = force / scale + offset
    position_volts = position / position_scale + position_offset
    whole_rate = sample_rate_hz == int(sample_rate_hz)
    rate_text = f"{int(sample_rate_hz)}" if whole_rate else repr(sample_rate_hz)
    lines = [
        "DMCv5.3 Data File",
        f"Sample Frequency (Hz): {rate_text}",
        "Reference Area: NaN sq. mm",
        "Reference Force: NaN mN",
        "Reference Length: NaN mm",
        "Calibration Data:",
        "Channel\tAI0\tAI1\tAO0\tAO1",
        f"Units\t{position_units}\t{units}\t{position_units}\t{units}",
        "Scale (units/V)\t" + "\t".join(_format_number(v) for v in
                                         (position_scale, scale, position_scale, scale)),
        "Offset (volts)\t" + "\t".join(_format_number(v) for v in
                                        (position_offset, offset, 0.0, 0.0)),
        "TADs\t" + "\t".join(["0.000000"] * 4),
        "Test Comments:",
        *str(comments).splitlines(),
        "",
        "Protocol Array:",
        "",
    ]
    on = marker != 0
    edges = np.flatnonzero(on & ~np.concatenate(([False], on[:-1])))
    for edge in edges:
        width = int(np.argmin(on[edge:])) if not on[edge:].all() else int(count - edge)
        lines.append(f"0.000000\tStimulus-Twitch\tStimulator\t{edge / sample_rate_hz:g},"
                     f"{width * 1000.0 / sample_rate_hz:g}\t")
    last = edges[-1] if edges.size else 0
    lines += [f"{(count - last) / sample_rate_hz:.6f}\tStop\t\t\t", "", "", "Test Data in Volts:",
              "", "Sample\tAI0\tAI1\tAO0\tAO1\tStim"]
    zero = f"{0.0:.{decimals}f}"
    for index in range(count):
        lines.append(f"{index}\t{position_volts[index]:.{decimals}f}"
                     f"\t{force_volts[index]:.{decimals}f}\t{zero}\t{zero}\t{int(marker[index])}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
