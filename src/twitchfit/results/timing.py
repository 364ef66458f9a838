"""The set-point times of a fitted twitch: the noise-robust companion of model-free timing.

:func:`model_timing` takes a fit of a recording (a result folder with ``posterior.nc``) and gives,
for every posterior draw, the times at which the model's own twitch passes the same set points as
:func:`twitchfit.inputs.traces.timing.isometric_timing` reads off the samples: X % of the rise from
the force at the stimulus to the peak, the first crossing on the way up, the last on the way down.
The model's force is the baseline (its value at the stimulus) plus gain times the twitch shape, so
a set point is where the shape reaches X % of its peak, and neither gain, scale nor baseline enters.
Times are continuous (root-found to 1e-9 ms), counted from the fit's stimulus (its time zero), and
summarised by the posterior median and the central 90 % interval.

Single twitches only: a trace fit models one twitch after the stimulus, so the command refuses
``--result`` for a pulse train.

This module reads a result folder and computes; it prints nothing (the command is
:mod:`twitchfit.cli.timing`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..inputs.traces.timing import set_point_label
from ..model.registry import get_model
from .report.figures import read_posterior_draws
from .summary import read_summary

#: At most this many posterior draws (evenly spaced over the kept draws) enter the intervals.
MAX_DRAWS = 2000
#: The central interval reported, as its lower and upper quantile.
INTERVAL = (0.05, 0.95)
#: Bisection stops when the bracket is narrower than this, ms.
TIME_TOLERANCE_MS = 1e-9
#: Draws evaluated together in one call of the model (the work per call grows as its square).
_CHUNK = 64


@dataclass(frozen=True)
class ModelSetPoint:
    """The posterior of one set-point time.

    Attributes
    ----------
    name : str
        ``rising_10``, ``relaxing_50``, or ``peak``.
    percent : float or None
        X (None for the peak).
    median, q05, q95 : float, ms
        Posterior median and 90 % interval of the time after the stimulus.
    """

    name: str
    percent: float | None
    median: float
    q05: float
    q95: float

    def summary(self) -> dict:
        """Plain-JSON form."""
        return {"name": self.name, "percent": self.percent, "median_ms": self.median,
                "q05_ms": self.q05, "q95_ms": self.q95}


@dataclass(frozen=True)
class ModelTiming:
    """Set-point times of a fit's posterior twitches.

    Attributes
    ----------
    result_dir : str
        The result folder.
    fit_name : str
        The fit (spec) name.
    target : int
        Index of the trace target fitted to the file.
    stimulus_ms : float, ms
        The fit's stimulus on the record's clock (time zero of every time here).
    n_draws : int
        Posterior draws used.
    points : tuple of ModelSetPoint
        ``peak`` (time to peak), then the rising and relaxing set points in the order asked for.
    """

    result_dir: str
    fit_name: str
    target: int
    stimulus_ms: float
    n_draws: int
    points: tuple

    def summary(self) -> dict:
        """Plain-JSON form."""
        return {"result": self.result_dir, "fit": self.fit_name, "target": self.target,
                "stimulus_ms": self.stimulus_ms, "n_draws": self.n_draws,
                "interval": list(INTERVAL), "points": [p.summary() for p in self.points]}


def _subset(values: dict, index) -> dict:
    return {name: (value[index] if isinstance(value, np.ndarray) and value.ndim == 1 else value)
            for name, value in values.items()}


def shape_at(model, values: dict, onset: np.ndarray, time: np.ndarray) -> np.ndarray:
    """The force shape of draw i at its own time ``time[i]``, shape (m,).

    Parameters
    ----------
    model : TwitchModel
    values : dict
        Parameters, arrays (m,) or floats (after :meth:`~TwitchModel.complete`).
    onset : ndarray, shape (m,), ms
    time : ndarray, shape (m,), ms after the stimulus
    """
    m = time.shape[0]
    out = np.empty(m)
    for start in range(0, m, _CHUNK):
        index = np.arange(start, min(start + _CHUNK, m))
        block = model.shape_matrix(time[index], _subset(values, index), onset[index])
        out[index] = np.diagonal(block)
    return out


def _bisect(model, values, onset, level, low, high) -> np.ndarray:
    """Where the shape crosses ``level`` in [low, high] (shape - level changes sign there)."""
    low, high = low.copy(), high.copy()
    f_low = shape_at(model, values, onset, low) - level
    for _ in range(200):
        if np.all(high - low <= TIME_TOLERANCE_MS):
            break
        middle = 0.5 * (low + high)
        f_middle = shape_at(model, values, onset, middle) - level
        same = np.sign(f_middle) == np.sign(f_low)
        low = np.where(same, middle, low)
        f_low = np.where(same, f_middle, f_low)
        high = np.where(same, high, middle)
    return 0.5 * (low + high)


def set_point_times(model, values: dict, rising, relaxing) -> dict:
    """Set-point times of every parameter set, ms after the stimulus.

    Parameters
    ----------
    model : TwitchModel
    values : dict
        Every model and nuisance parameter (``onset`` included), arrays (m,) or floats.
    rising, relaxing : sequence of float
        Set points, percent of the peak of the shape (the model's force at the stimulus is its
        baseline, so this is workloopR's X % of ``force_peak - force_stim``).

    Returns
    -------
    dict of str to ndarray, shape (m,)
        ``peak`` (onset plus the shape's t_c), ``rising_X`` and ``relaxing_X``.
    """
    values = model.complete(dict(values))
    m = max((np.size(v) for v in values.values()), default=1)
    values = {name: (np.broadcast_to(np.asarray(v, dtype=float), (m,)).copy()
                     if np.ndim(v) else v) for name, v in values.items()}
    onset = np.broadcast_to(np.asarray(values.get("onset", 0.0), dtype=float), (m,)).copy()
    shape = model.shape_features(values)
    peak_time = onset + np.asarray(shape["t_c"], dtype=float)
    peak = np.asarray(shape["f_peak"], dtype=float)
    out = {"peak": peak_time}
    for percent in rising:
        out[f"rising_{set_point_label(percent)}"] = _bisect(model, values, onset,
                                                            percent / 100.0 * peak, onset,
                                                            peak_time)
    if relaxing:
        # A bracket after the peak: double the distance until the shape is below the lowest level.
        lowest = min(relaxing) / 100.0 * peak
        step = np.asarray(shape["t_half"], dtype=float)
        high = peak_time + step
        for _ in range(60):
            below = shape_at(model, values, onset, high) < lowest
            if below.all():
                break
            step = np.where(below, step, 2.0 * step)
            high = peak_time + step
        for percent in relaxing:
            out[f"relaxing_{set_point_label(percent)}"] = _bisect(
                model, values, onset, percent / 100.0 * peak, peak_time, high)
    return out


def model_timing(result_dir, sha256: str, file_label: str, rising, relaxing, channel=None,
                 max_draws: int = MAX_DRAWS) -> ModelTiming:
    """The posterior of the set-point times of the fit in ``result_dir`` of the file ``sha256``.

    Parameters
    ----------
    result_dir : path
        A result folder (``summary.json`` and ``posterior.nc``).
    sha256 : str
        SHA-256 of the recording's bytes: a force trace target of the fit must have been fitted to
        it.
    file_label : str
        The recording, named by errors.
    rising, relaxing : sequence of float
        Set points, percent (checked by the caller).
    channel : str, optional
        The channel (``.ddf``) or column (CSV) read; the target must have fitted that one.
    max_draws : int
        At most this many posterior draws, evenly spaced.

    Returns
    -------
    ModelTiming

    Raises
    ------
    DataError
        If the folder has no summary or posterior, no force trace target of the fit has this
        file's SHA-256 (and channel), or the fit's model is unknown.
    """
    folder = str(Path(result_dir))
    summary = read_summary(result_dir)
    traces = [(i, t) for i, t in enumerate(summary.targets) if t.get("kind") == "trace"]
    same_file = [(i, t) for i, t in traces if (t.get("data") or {}).get("sha256") == sha256]
    if not same_file:
        fitted = [(t.get("data") or {}).get("sha256", "")[:12] for _, t in traces]
        raise DataError(f"the fit {summary.name!r} was not fitted to {file_label} (sha256 "
                        f"{sha256[:12]}...); its trace targets have sha256 "
                        f"{', '.join(s + '...' for s in fitted) or 'none (no trace target)'}",
                        file=folder, field="targets[].data.sha256", value=sha256[:12])
    matches = [(i, t) for i, t in same_file
               if t["data"].get("signal_kind", "force") == "force"
               and (channel is None or t["data"].get("channel", channel) == channel)]
    if not matches:
        fitted = [f"{t['data'].get('signal_kind')} {t['data'].get('channel')}"
                  for _, t in same_file]
        raise DataError(f"the fit {summary.name!r} fitted {', '.join(fitted)} of {file_label}, "
                        f"not its force channel {channel}", file=folder,
                        field="targets[].data.channel", value=channel)
    index, target = matches[0]
    data = target["data"]
    try:
        model = get_model(summary.model)
    except KeyError:
        raise DataError("unknown model (not registered in this session)", file=folder,
                        field="model", value=summary.model) from None
    varied = [name for name, entry in summary.parameters.items() if entry.vary]
    draws = read_posterior_draws(result_dir, varied)
    missing = [name for name in varied if name not in draws]
    if missing:
        raise DataError("posterior.nc lacks varied parameters", file=folder, field="posterior",
                        value=missing)
    count = len(next(iter(draws.values()))) if draws else 0
    if count == 0:
        raise DataError("posterior.nc holds no draws", file=folder, field="posterior", value=0)
    keep = np.unique(np.linspace(0, count - 1, min(count, int(max_draws))).round().astype(int))
    values = dict(model.defaults())
    values.update({name: entry.value for name, entry in summary.parameters.items()
                   if not entry.vary})
    values.update({name: draws[name][keep] for name in varied})
    values.setdefault("onset", 0.0)
    times = set_point_times(model, values, rising, relaxing)
    points = []
    percents = {"peak": None}
    percents.update({f"rising_{set_point_label(p)}": p for p in rising})
    percents.update({f"relaxing_{set_point_label(p)}": p for p in relaxing})
    for name, percent in percents.items():
        q05, median, q95 = np.quantile(times[name], [INTERVAL[0], 0.5, INTERVAL[1]])
        points.append(ModelSetPoint(name, percent, float(median), float(q05), float(q95)))
    return ModelTiming(result_dir=folder, fit_name=summary.name, target=index,
                       stimulus_ms=float(data.get("stimulus_ms", 0.0)), n_draws=int(keep.size),
                       points=tuple(points))
