"""Starter fit specs: a commented TOML spec that fits as it is, from a recording or twitch times.

``twitchfit init`` (:mod:`twitchfit.cli.init`) writes what these functions return. Every number is
chosen from the data's own scale or the literature, and every choice is written as a TOML comment
beside it, so the user can see and change it:

- :func:`trace_starter`: a CSV or ``.ddf`` force recording. The window runs from the stimulus to
  where the smoothed force has fallen back below :data:`END_FRACTION` of its peak above the
  pre-stimulus level, plus :data:`WINDOW_MARGIN` of that duration, clipped to the record. The rate
  priors are log-normal (sigma(log) :data:`RATE_SIGMA`) around the paper's twitch shape stretched to
  the recording's model-free time to peak and half-relaxation time
  (:func:`twitchfit.inputs.traces.timing.trace_timing`,
  :meth:`twitchfit.model.base.TwitchModel.reference_values` of the spec's model); the force
  scale's around the value that gives the recorded peak (``gain_for_peak``); the noise sd's
  around the pre-stimulus sd; the baseline's normal around 0 (the pre-stimulus mean is
  subtracted); the latency ``onset`` truncated normal on ``[0, t_peak / 3]``. ``noise = "auto"``,
  the model's order constraint.
- :func:`times_starter`: a contraction and half-relaxation time with spreads (features target).
- :func:`literature_starter`: a Table 1 row, with its prior class's priors
  (:mod:`twitchfit.inputs.literature_priors`, as ``fits/make_table1_specs.py``).

Times in ms, rates in 1/ms, forces in the recording's unit. Returns text; writes no file.
"""
from __future__ import annotations

import json
import math
import os
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..model.registry import get_model
from .literature import get_literature_row
from .literature_priors import ASSUMED_RELATIVE_SPREAD, RATE_MAX, RATE_MIN, literature_priors
from .prior_classes import LATENCY_FRACTION_OF_T_C
from .starter_columns import guess_csv_columns
from .traces import preprocess, read_trace
from .traces.preprocess import robust_noise_sd
from .traces.timing import trace_timing

#: The window ends where the smoothed force is back below this fraction of the peak above baseline.
END_FRACTION = 0.05
#: ... plus this fraction of the time from the stimulus to that point.
WINDOW_MARGIN = 0.25
#: sigma(log) of the rate, amplitude and noise priors: a factor e per sd, weakly informative.
RATE_SIGMA = 1.0
#: Bounds of the amplitude and noise sd: their starting value divided and multiplied by this.
SCALE_RANGE = 100.0
#: The latency prior for times without a literature class: truncated normal with mean and sd these
#: fractions of t_c, on [0, t_c / 3].
ONSET_MU_FRACTION, ONSET_SIGMA_FRACTION = 1.0 / 12.0, 1.0 / 24.0
#: The smoothing window for the window's end: this fraction of the time to peak (at least 1 sample).
SMOOTH_FRACTION = 0.05


@dataclass(frozen=True)
class Starter:
    """A starter spec.

    Attributes
    ----------
    text : str
        The TOML text, with comments.
    notes : tuple of str
        What was guessed or assumed, one sentence each (also in the text as comments).
    """

    text: str
    notes: tuple


def _number(value: float) -> str:
    """A TOML number with 6 significant digits (always a float)."""
    text = f"{float(value):.6g}"
    return text if any(mark in text for mark in ".en") else f"{text}.0"


def _string(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)


def _safe_name(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or "my_twitch"
    return name[:200]


def _comment(text: str, indent: str = "# ") -> str:
    """``text`` as TOML comment lines of at most 99 characters."""
    return textwrap.fill(text, 99, initial_indent=indent, subsequent_indent=indent) + "\n"


def _parameter(name, value, low, high, prior, comment) -> str:
    return (f"\n[parameters.{name}]\n{_comment(comment)}value = {_number(value)}\n"
            f"min = {_number(low)}\nmax = {_number(high)}\nprior = {prior}\n")


def _lognormal(median: float, sigma: float) -> str:
    return f'{{ dist = "lognormal", median = {_number(median)}, sigma = {sigma:g} }}'


def _rates(rates: dict, sigma: float, low: float, high: float, why: str, model: str) -> str:
    """The shape parameters: log-normal priors; a rate (1/ms) within ``[low, high]``, any other
    parameter within a factor :data:`SCALE_RANGE` of its median; a model's
    :attr:`~twitchfit.model.base.TwitchModel.dimensionless_priors` its own spread and bounds."""
    text = ""
    instance = get_model(model)
    for name, value in rates.items():
        unit = instance.info(name).unit
        bounds = (low, high) if unit == "1/ms" else (value / SCALE_RANGE, value * SCALE_RANGE)
        spread, reason = sigma, why
        if name in instance.dimensionless_priors:
            spread, *bounds = instance.dimensionless_priors[name]
            reason = f"{why} (not a time scale: its own spread)"
        text += _parameter(name, value, *bounds, _lognormal(value, spread),
                           f"{reason}; log-normal, sigma(log) {spread:g} (a factor "
                           f"{math.exp(spread):.3g} per sd), {unit}")
    return text


def _reference(model: str, t_c: float, t_half: float | None = None) -> dict:
    return get_model(model).reference_values(t_c, t_half)


def _force_unit(model_unit: str, unit: str) -> str:
    """A force-scale parameter's unit in the recording's force unit (``1/ms^2`` -> ``mN/ms^2``)."""
    if model_unit.startswith("1/"):
        return unit + model_unit[1:]
    return model_unit.replace("force units", unit)


def _words(model: str) -> str:
    return get_model(model).reference_words


def _onset(start, mu, sigma, upper, why, lower=0.0) -> str:
    prior = (f'{{ dist = "truncnormal", mu = {_number(mu)}, sigma = {_number(sigma)}, '
             f"lower = {_number(lower)}, upper = {_number(upper)} }}")
    return _parameter("onset", start, lower, upper, prior,
                      f"electromechanical latency, ms, from the stimulus to the model's start: "
                      f"{why}")


def _head(name, title, model, description, notes) -> str:
    comments = "".join(_comment(note, "#   ") for note in notes)
    return (f"# Starter spec written by `twitchfit init`. Every value is a choice you may change;"
            f"\n# the full key list is docs/spec.md. What init guessed:\n{comments}"
            f"name = {_string(name)}          # the output folder's name\n"
            f"title = {_string(title)}\nmodel = {_string(model)}\n"
            f'description = """\n{description}\n"""\n')


def _tail(model: str, nwalkers: int = 32) -> str:
    order = get_model(model).default_order
    constraints = "" if len(order) < 2 else (
        f"\n[constraints]\n# the paper's order (release fastest, force decay slowest): removes "
        f"the\n# permutation copies of every mode of the force shape\norder = "
        f"{json.dumps(list(order))}\n")
    return (constraints + "\n[least_squares]\nmethod = \"least_squares\"\n"
            "n_starts = 8                  # seeded "
            "multi-start inside the bounds\nseed = 1\n"
            f"\n[mcmc]\nnwalkers = {nwalkers}\nmax_steps = 30000\nseed = 1234\n"
            "min_tau_multiple = 50          # converged: chain > 50 autocorrelation times ...\n"
            "tau_rtol = 0.01                # ... and tau stable to 1 %\ncheck_every = 500\n")


def _relative(path: Path, spec_folder: Path) -> str:
    return Path(os.path.relpath(path.resolve(), spec_folder.resolve())).as_posix()


def trace_starter(path, out, model="biomimetic", name=None, time_column=None,
                  signal_column=None, stimulus_column=None) -> Starter:
    """A starter spec fitting one recorded twitch.

    Parameters
    ----------
    path : str or path-like
        The recording, ``.csv`` or ``.ddf``.
    out : str or path-like
        Where the spec will be written (the trace path in it is relative to its folder).
    model : str
        A registered model.
    name : str, optional
        The spec's name; default: the file's stem.
    time_column, signal_column, stimulus_column : str, optional
        CSV columns (or the ``.ddf`` channel as ``signal_column``), where the guess is not wanted.

    Returns
    -------
    Starter

    Raises
    ------
    DataError
        If the file cannot be read, has no stimulus, holds a pulse train or no twitch.
    """
    path = Path(path)
    file_format = path.suffix.lower().lstrip(".")
    notes = []
    if file_format == "csv":
        options, notes = guess_csv_columns(path, time_column, signal_column, stimulus_column)
    elif file_format == "ddf":
        options = {"channel": signal_column, "stimulus_column": stimulus_column or "Stim"}
    else:
        raise DataError("init reads .csv or .ddf recordings (by the suffix)", file=str(path),
                        field="--trace", value=str(path))
    trace = read_trace(path, file_format, **options)
    if file_format == "ddf":
        notes.append(f"force channel: {trace.channel} ({trace.unit}), the .ddf's force channel; "
                     "clock from its Sample Frequency")
    timing = trace_timing(trace)
    preprocess(trace)  # the fit's no-twitch rule (a pure-noise record is refused), checked now
    if timing.pulse_train:
        raise DataError(f"{timing.n_stimuli} stimuli: init writes a spec for a single twitch",
                        file=trace.source, field="stimulus", value=timing.n_stimuli)
    time, force = trace.time_ms, trace.signal
    stimulus = timing.time_stim_ms
    before = force[time < stimulus]
    if before.size >= 3:
        level, noise = float(np.mean(before)), float(np.std(before, ddof=1))
        noise_note = f"sd of the {before.size} pre-stimulus samples"
    else:
        level, noise = float(timing.force_stim), robust_noise_sd(force)
        noise_note = "from sample-to-sample differences (fewer than 3 pre-stimulus samples)"
    interval = timing.sample_interval_ms
    t_peak = timing.time_to_peak_ms
    width = max(1, round(SMOOTH_FRACTION * t_peak / interval))
    smooth = np.convolve(force, np.ones(width) / width, mode="same")
    after = np.flatnonzero(time >= stimulus)
    peak_index = after[np.argmax(smooth[after])]
    height = float(smooth[peak_index] - level)
    if not height > 0 or not (noise or 0) > 0:
        raise DataError("no twitch: the force does not rise above its pre-stimulus level",
                        file=trace.source, field="signal", value=height)
    relax = [point for point in timing.relaxing if point.percent == 50.0]
    if not relax:
        raise DataError("no half-relaxation: the force never falls to half its peak",
                        file=trace.source, field="signal", value=None)
    t_half = relax[0].time_ms - timing.time_peak_ms
    low = np.flatnonzero((smooth < level + END_FRACTION * height) & (np.arange(time.size)
                                                                      > peak_index))
    record_end = float(time[-1] - stimulus)
    if low.size:
        fall = float(time[low[0]] - stimulus)
        end = min(fall * (1.0 + WINDOW_MARGIN), record_end)
        window_note = (f"window [0, {end:.4g}] ms after the stimulus: the smoothed force is back "
                       f"below {END_FRACTION:.0%} of its peak at {fall:.4g} ms, plus "
                       f"{WINDOW_MARGIN:.0%}" + (", clipped to the record" if end == record_end
                                                 else ""))
    else:
        end = record_end
        window_note = (f"window [0, {end:.4g}] ms: the force never falls back below "
                       f"{END_FRACTION:.0%} of its peak, so to the record's end")
    notes += [f"stimulus at {stimulus:g} ms; time to peak {t_peak:.4g} ms, half-relaxation "
              f"{t_half:.4g} ms after the peak (model-free, workloopR definitions)", window_note,
              f"noise sd {noise:.3g} ({noise_note}); peak {height:.4g} above the pre-stimulus "
              "level"]
    rates = _reference(model, t_peak, t_half)
    gains = get_model(model).gain_for_peak(rates, height)
    onset_max = LATENCY_FRACTION_OF_T_C * t_peak
    spec_folder = Path(out).parent
    target = {"kind": "trace", "path": _relative(path, spec_folder), "format": file_format}
    target.update({key: value for key, value in options.items()
                   if value is not None and file_format == "csv"})
    if file_format == "ddf" and signal_column is not None:
        target["channel"] = signal_column
    target_lines = "".join(f"{key} = {_string(value)}\n" for key, value in target.items())
    unit = trace.unit if trace.unit != "unspecified" else "signal units"
    name = name or _safe_name(path.stem)
    text = _head(name, f"{path.name}: one twitch", model,
                 f"Starter spec for {path.name}, written by twitchfit init from the recording's "
                 "own scale; edit it, then run twitchfit fit.", notes)
    text += f'''
[[targets]]
# {path.name}: path relative to this spec's folder
{target_lines}signal = "force"
window = [0.0, {_number(end)}]   # ms after the stimulus (see above)
noise = "auto"           # white, AR(1) or AR(p), chosen from the pre-stimulus segment
# no noise_sd: the noise level is fitted ([parameters.noise_sd])
'''
    rate_values = [value for key, value in rates.items()
                   if get_model(model).info(key).unit == "1/ms"] or [1.0]
    text += _rates(rates, RATE_SIGMA, min(rate_values) / SCALE_RANGE,
                   max(rate_values) * SCALE_RANGE,
                   f"median: {_words(model)} to t_c {t_peak:.4g} ms, t_half {t_half:.4g} ms",
                   model)
    for gain_name, gain in gains.items():
        gain_unit = _force_unit(get_model(model).info(gain_name).unit, unit)
        text += _parameter(gain_name, gain, gain / SCALE_RANGE, gain * SCALE_RANGE,
                           _lognormal(gain, RATE_SIGMA),
                           f"force scale, {gain_unit}"
                           f": the value whose twitch peaks at {height:.4g} {unit}; log-normal, "
                           f"sigma(log) {RATE_SIGMA:g}")
    text += _parameter("baseline", 0.0, -10 * noise, 10 * noise,
                       f'{{ dist = "normal", mu = 0.0, sigma = {_number(2 * noise)} }}',
                       f"in {unit}: the offset left after the pre-stimulus mean is subtracted: "
                       "normal, sd twice the noise sd")
    text += _onset(0.1 * onset_max, 0.0, t_peak / 10.0, onset_max,
                   f"truncated normal from 0, sd t_peak / 10, at most t_peak / 3 = "
                   f"{onset_max:.4g} ms (a longer latency is implausible), at least minus one "
                   f"sampling interval ({interval:g} ms: the marker's sample may be that much "
                   "after the true stimulus, so no latency is not on a bound)", lower=-interval)
    text += _parameter("noise_sd", noise, noise / SCALE_RANGE, noise * SCALE_RANGE,
                       _lognormal(noise, RATE_SIGMA),
                       f"in {unit}: the sd of the noise (of its innovations for AR noise, which is "
                       f"smaller): log-normal around the {noise_note}")
    return Starter(text + _tail(model), tuple(notes))


def _fixed_amplitude(rates: dict, model: str) -> str:
    return "".join(
        f"\n[parameters.{name}]\n# the force scale: the times do not depend on it, so it is "
        f"fixed (at the value\n# whose twitch peaks at 1)\nvalue = {_number(value)}\n"
        "vary = false\n" for name, value in get_model(model).gain_for_peak(rates, 1.0).items())


def times_starter(t_c, t_half, sd=None, model="biomimetic", name=None) -> Starter:
    """A starter spec fitting a contraction and half-relaxation time.

    Parameters
    ----------
    t_c, t_half : float, ms
        Contraction time (stimulus to peak) and half-relaxation time (peak to half), > 0.
    sd : (float, float), optional, ms
        Their spreads, > 0; default :data:`ASSUMED_RELATIVE_SPREAD` of each.
    model : str
    name : str, optional
        Default ``twitch_<t_c>_<t_half>``.

    Returns
    -------
    Starter

    Raises
    ------
    DataError
        If a time or spread is not a finite positive number (field ``--times`` or ``--sd``).
    """
    for option, values in (("--times", (t_c, t_half)), ("--sd", sd or (1.0, 1.0))):
        for value in values:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DataError(f"times and spreads must be finite numbers > 0 (ms), got "
                                f"{value!r}", field=option, value=value)
    notes = []
    if sd is None:
        sd = (ASSUMED_RELATIVE_SPREAD * t_c, ASSUMED_RELATIVE_SPREAD * t_half)
        notes.append(f"spreads assumed {ASSUMED_RELATIVE_SPREAD:.0%} of each time (none given: "
                     "--sd)")
    mu, sigma = ONSET_MU_FRACTION * t_c, ONSET_SIGMA_FRACTION * t_c
    onset_max = LATENCY_FRACTION_OF_T_C * t_c
    notes.append(f"latency prior: truncated normal {mu:.3g} +- {sigma:.3g} ms on [0, "
                 f"{onset_max:.4g}] (t_c / 12, t_c / 24, at most t_c / 3)")
    rates = _reference(model, t_c - mu, t_half)
    name = name or _safe_name(f"twitch_{t_c:g}_{t_half:g}")
    text = _head(name, f"A twitch with t_c {t_c:g} ms, t_half {t_half:g} ms", model,
                 "Starter spec written by twitchfit init from two twitch times.", notes)
    text += f'''
[[targets]]
kind = "features"        # twitch times, ms
t_c = {_number(t_c)}            # contraction time, stimulus to peak
t_c_sd = {_number(sd[0])}
t_half = {_number(t_half)}         # half-relaxation time, peak to half of peak
t_half_sd = {_number(sd[1])}
'''
    text += _rates(rates, RATE_SIGMA, RATE_MIN, RATE_MAX,
                   f"median: {_words(model)} to t_c {t_c - mu:.4g} ms (t_c less "
                   f"the latency's prior mean), t_half {t_half:.4g} ms", model)
    text += _onset(min(mu, 0.5 * onset_max), mu, sigma, onset_max,
                   "its prior mean is part of t_c")
    return Starter(text + _fixed_amplitude(rates, model) + _tail(model), tuple(notes))


def literature_starter(row_id, model="biomimetic", name=None) -> Starter:
    """A starter spec fitting a Table 1 row, with its prior class's priors.

    Parameters
    ----------
    row_id : str
        A literature row id (``twitchfit literature``).
    model : str
    name : str, optional
        Default ``table1_<id>``.

    Returns
    -------
    Starter

    Raises
    ------
    DataError
        If the id is unknown (naming the nearest ids) or the row has no single prior class.
    """
    row = get_literature_row(row_id)
    priors = literature_priors(row, model=get_model(model))
    item = priors.prior_class
    notes = [f"prior class {item.name} ({item.description}; data/table1_prior_classes.csv)"]
    notes += [f"{quantity}_sd assumed {ASSUMED_RELATIVE_SPREAD:.0%} (Table 1 reports none)"
              for quantity in priors.assumed_sd]
    if not bool(row["feasible"]):
        notes.append(f"t_half / t_c = {row['ratio']:.4f}: the cascade reaches it only with a "
                     f"latency of {row['latency_needed_ms']:.3g} ms")
    name = name or f"table1_{row_id}"
    text = _head(name, f"{row['muscle']}, {row['species']} (Table 1)", model,
                 f"Table 1 row {row_id}; priors of class {item.name}. Sources: {item.sources}",
                 notes)
    spreads = "".join(f"{quantity}_sd = {_number(value)}   # assumed {ASSUMED_RELATIVE_SPREAD:.0%}"
                      "\n" for quantity, value in priors.assumed_sd.items())
    text += f'''
[condition]
muscle = {_string(str(row["muscle"]))}
species = {_string(str(row["species"]))}
temperature_c = {_number(float(row["temp_mid_c"]))}
literature = {_string(row_id)}

[[targets]]
kind = "features"
literature = {_string(row_id)}
# Table 1: t_c {row["t_c_ms"]:g} ms, t_half {row["t_half_ms"]:g} ms
{spreads}'''
    rates = priors.rate_medians
    words = "the paper's rates scaled" if model == "biomimetic" else _words(model)
    text += _rates(rates, priors.rate_sigma, RATE_MIN, RATE_MAX,
                   f"median: {words} to the class's typical cascade t_c "
                   f"{item.typical_cascade_t_c_ms:.4g} ms (class-level values, not this row's)",
                   model)
    text += _onset(priors.onset_start_ms, priors.onset_mu_ms, priors.onset_sigma_ms,
                   priors.onset_max_ms, "the class's prior, at most t_c / 3")
    return Starter(text + _fixed_amplitude(rates, model) + _tail(model), tuple(notes))
