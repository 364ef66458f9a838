"""Synthetic twitch recordings: the model force plus Gaussian noise, as an instrument records it.

:func:`synthetic_twitch` samples the model twitch (:func:`twitchfit.model.closed_form.force`) on a
regular grid with a pre-stimulus segment, an offset, a scale and seeded Gaussian noise. The writers
of such records live with their readers: :func:`twitchfit.inputs.traces.write_trace_csv` (CSV) and
:func:`twitchfit.inputs.traces.write_ddf` (Aurora Scientific ``.ddf``). These make test data and
the shipped example ``data/synthetic_frog_tibialis_10C.csv``; nothing here is used to fit.

Times are in ms and rates in 1/ms.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..checks import check_number, is_integer
from ..errors import ParameterError
from .closed_form import force as model_force
from .parameters import PAPER_PARAMETERS, PARAMETER_NAMES, ModelParameters

#: Default seed of :func:`synthetic_twitch` (the year of the paper, 2004-01-01).
DEFAULT_SEED = 20040101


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
        return {name: check_number(value, name, error=ParameterError)
                for name, value in parameters.items()}
    raise ParameterError("must be a ModelParameters or a mapping of parameter names to values",
                         field="parameters", value=parameters)


def _model_parameters(model, parameters):
    """The model object and its complete parameter values (floats) for :func:`synthetic_twitch`."""
    from .registry import get_model, model_names

    if isinstance(model, str):
        if model not in model_names():
            raise ParameterError(f"unknown model (expected one of {', '.join(model_names())})",
                                 field="model", value=model)
        model = get_model(model)
    if not isinstance(parameters, Mapping):
        raise ParameterError("must be a mapping of the model's parameter names to values",
                             field="parameters", value=parameters)
    values = {**model.defaults()}
    for name, value in parameters.items():
        if model.info(name) is None:
            raise ParameterError(f"unknown parameter of model {model.name} (expected "
                                 f"{', '.join(model.parameter_names)})", field=name, value=value)
        values[name] = check_number(value, name, error=ParameterError)
    return model, model.complete(values)


def synthetic_twitch(parameters=PAPER_PARAMETERS, sample_rate_hz=1000.0, duration_ms=400.0,
                     pre_stimulus_ms=20.0, onset_ms=0.0, scale=1.0, baseline=0.0, noise_sd=0.01,
                     seed=DEFAULT_SEED, noise_ar1=0.0, model=None) -> pd.DataFrame:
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
        SD of the Gaussian noise, >= 0 (0 gives the noiseless trace and draws nothing); for AR(1)
        noise the SD of its innovations (the noise's own SD is ``noise_sd / sqrt(1 -
        noise_ar1^2)``).
    seed : int or numpy.random.Generator
        Seed of the noise (recorded in ``attrs``), or a generator to draw from.
    noise_ar1 : float
        Lag-1 coefficient of stationary AR(1) noise per sample, ``-1 < noise_ar1 < 1``; 0 (the
        default) gives independent noise, drawn exactly as without it.
    model : str or TwitchModel, optional
        Another registered model (e.g. ``"raikova"``): ``parameters`` is then a mapping of its
        parameters and the force is its ``gain * shape`` (:mod:`twitchfit.model.base`).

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
    if model is None:
        rates = _parameter_dict(parameters)

        def force_at(time):
            return model_force(time, **rates)
    else:
        model, rates = _model_parameters(model, parameters)

        def force_at(time):
            values = {name: np.array([value]) for name, value in rates.items()}
            return model.gain(rates) * model.shape_matrix(time, values, np.zeros(1))[0]
    sample_rate_hz = check_number(sample_rate_hz, "sample_rate_hz", positive=True,
                                  error=ParameterError)
    duration_ms = check_number(duration_ms, "duration_ms", positive=True, error=ParameterError)
    pre_stimulus_ms = check_number(pre_stimulus_ms, "pre_stimulus_ms", non_negative=True,
                                   error=ParameterError)
    onset_ms = check_number(onset_ms, "onset_ms", non_negative=True, error=ParameterError)
    scale = check_number(scale, "scale", error=ParameterError)
    baseline = check_number(baseline, "baseline", error=ParameterError)
    noise_sd = check_number(noise_sd, "noise_sd", non_negative=True, error=ParameterError)
    noise_ar1 = check_number(noise_ar1, "noise_ar1", error=ParameterError)
    if not -1.0 < noise_ar1 < 1.0:
        raise ParameterError("must lie strictly between -1 and 1 (stationary AR(1) noise)",
                             field="noise_ar1", value=noise_ar1)
    if isinstance(seed, np.random.Generator):
        generator, seed_record = seed, "Generator"
    elif is_integer(seed) and seed >= 0:
        generator, seed_record = np.random.default_rng(int(seed)), int(seed)
    else:
        raise ParameterError("must be a non-negative integer or a numpy.random.Generator",
                             field="seed", value=seed)
    before = _samples("pre_stimulus_ms", pre_stimulus_ms, sample_rate_hz)
    after = _samples("duration_ms", duration_ms, sample_rate_hz)
    interval_ms = 1000.0 / sample_rate_hz
    time_ms = np.arange(before + after + 1) * interval_ms
    stimulus_ms = before * interval_ms
    values = force_at(time_ms - stimulus_ms - onset_ms) * scale + baseline
    if noise_sd > 0.0 and noise_ar1 == 0.0:
        values = values + generator.normal(0.0, noise_sd, size=time_ms.shape[0])
    elif noise_sd > 0.0:
        from scipy.signal import lfilter

        innovations = generator.normal(0.0, noise_sd, size=time_ms.shape[0])
        innovations[0] /= math.sqrt(1.0 - noise_ar1 ** 2)  # start in the stationary distribution
        values = values + lfilter([1.0], [1.0, -noise_ar1], innovations)
    marker = np.zeros(time_ms.shape[0], dtype=np.int64)
    marker[before] = 1
    frame = pd.DataFrame({"time_ms": time_ms, "force": values, "stimulus": marker})
    frame.attrs.update({
        "parameters": dict(rates), "sample_rate_hz": sample_rate_hz, "duration_ms": duration_ms,
        "pre_stimulus_ms": pre_stimulus_ms, "stimulus_ms": stimulus_ms, "onset_ms": onset_ms,
        "scale": scale, "baseline": baseline, "noise_sd": noise_sd, "seed": seed_record,
    })
    if noise_ar1 != 0.0:
        frame.attrs["noise_ar1"] = noise_ar1
    return frame


#: Default make-up of :func:`instrument_noise`: shares of the noise variance and time constants.
INSTRUMENT_NOISE = {"slow_share": 0.55, "slow_tau_ms": 47.5, "fast_share": 0.25,
                    "fast_tau_ms": 0.083, "mains_share": 0.05, "mains_hz": 50.0,
                    "harmonics": 3}


def instrument_noise(n: int, sample_rate_hz: float, sd: float, rng: np.random.Generator,
                     **make_up) -> np.ndarray:
    """Correlated noise of a lever-system recording: two AR(1) components, mains lines, white noise.

    The sum of independent stationary parts, with shares of the variance ``sd^2``: a slow AR(1)
    (time constant ``slow_tau_ms``, coefficient ``exp(-dt / tau)`` per sample), a fast AR(1)
    (``fast_tau_ms``), mains lines at ``mains_hz`` and its first ``harmonics`` multiples (equal
    amplitudes, independent uniform phases) and white noise (the rest). The defaults
    (:data:`INSTRUMENT_NOISE`) give, at 10 kHz, a lag-1 autocorrelation of about 0.67 and about
    0.5 at 5 ms, as the pre-stimulus segment of an Aurora recording (issue 10).

    Parameters
    ----------
    n : int
        Number of samples.
    sample_rate_hz : float, Hz
    sd : float
        Marginal sd of the noise, signal units.
    rng : numpy.random.Generator
    **make_up
        Overrides of :data:`INSTRUMENT_NOISE`.

    Returns
    -------
    ndarray, shape (n,), signal units
    """
    from scipy.signal import lfilter

    parts = {**INSTRUMENT_NOISE, **make_up}
    dt_ms = 1000.0 / sample_rate_hz
    out = np.zeros(n)
    for name in ("slow", "fast"):
        phi = math.exp(-dt_ms / parts[f"{name}_tau_ms"])
        innovations = rng.standard_normal(n) * math.sqrt(1.0 - phi * phi)
        innovations[0] = rng.standard_normal()
        out += math.sqrt(parts[f"{name}_share"]) * sd * lfilter([1.0], [1.0, -phi], innovations)
    time_s = np.arange(n) / sample_rate_hz
    amplitude = sd * math.sqrt(2.0 * parts["mains_share"] / parts["harmonics"])
    for harmonic in range(1, parts["harmonics"] + 1):
        phase = rng.uniform(0.0, 2.0 * math.pi)
        out += amplitude * np.sin(2.0 * math.pi * harmonic * parts["mains_hz"] * time_s + phase)
    white = 1.0 - parts["slow_share"] - parts["fast_share"] - parts["mains_share"]
    return out + math.sqrt(white) * sd * rng.standard_normal(n)
