"""Stimulus trains and the force-frequency curve of any twitch model.

A train is a sorted sequence of stimulus times in ms after the first (the first is 0). The force
after it is :meth:`twitchfit.model.base.TwitchModel.train_matrix` (superposition for a linear
model, integration through the train for a nonlinear one); this module builds regular trains and
reads the peak force of each, nothing else.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError


def regular_train(frequency_hz: float, duration_ms: float) -> np.ndarray:
    """Stimulus times ``0, 1000/f, 2000/f, ...`` strictly before ``duration_ms`` (ms).

    Raises
    ------
    ParameterError
        If the frequency or the duration is not a finite positive number.
    """
    for name, value in (("frequency", frequency_hz), ("duration", duration_ms)):
        if not (np.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} must be a finite positive number", field=name,
                                 value=value)
    interval = 1000.0 / frequency_hz
    return np.arange(0.0, duration_ms - 0.5 * interval * 1e-9, interval)


def check_stimuli(stimuli, field: str = "stimuli") -> np.ndarray:
    """Stimulus times as a float array, shifted so the first is 0 (ms).

    Raises
    ------
    ParameterError
        If they are empty, not finite or not strictly increasing.
    """
    times = np.atleast_1d(np.asarray(stimuli, dtype=float))
    if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
        raise ParameterError("stimulus times must be a non-empty list of finite numbers (ms)",
                             field=field, value=stimuli)
    if np.any(np.diff(times) <= 0.0):
        raise ParameterError("stimulus times must increase strictly", field=field,
                             value=[float(t) for t in times])
    return times - times[0]


@dataclass(frozen=True)
class ForceFrequency:
    """Peak force of a regular train at each frequency.

    Attributes
    ----------
    frequencies_hz : tuple of float
    peak_force : tuple of float
        Largest force during the train and ``tail_ms`` after it, model units (gain included).
    twitch_peak : float
        Peak force of a single twitch, model units.
    duration_ms : float
        Length of each train.
    """

    frequencies_hz: tuple
    peak_force: tuple
    twitch_peak: float
    duration_ms: float

    def summary(self) -> dict:
        """Plain JSON: the fields, and the peak over the twitch peak per frequency."""
        return {"frequencies_hz": list(self.frequencies_hz), "peak_force": list(self.peak_force),
                "twitch_peak": self.twitch_peak, "duration_ms": self.duration_ms,
                "tetanus_twitch_ratio": [p / self.twitch_peak for p in self.peak_force]}


def force_frequency(model, values: dict, frequencies_hz, duration_ms: float = 500.0,
                    tail_ms: float = 200.0, step_ms: float = 0.1) -> ForceFrequency:
    """The force-frequency curve: peak force of a ``duration_ms`` train at each frequency.

    Parameters
    ----------
    model : TwitchModel
    values : dict
        One parameter set (floats), completed by ``model.complete``.
    frequencies_hz : sequence of float
    duration_ms, tail_ms, step_ms : float, ms
        Train length, time followed after it, and the sampling step the peak is read on.

    Returns
    -------
    ForceFrequency
    """
    time = np.arange(0.0, duration_ms + tail_ms + 0.5 * step_ms, step_ms)
    onset = np.zeros(1)
    gain = float(np.ravel(model.gain(values))[0])
    twitch = gain * float(np.max(model.train_matrix(time, values, onset, [0.0])[0]))
    peaks = []
    for frequency in frequencies_hz:
        train = regular_train(float(frequency), duration_ms)
        peaks.append(gain * float(np.max(model.train_matrix(time, values, onset, train)[0])))
    return ForceFrequency(tuple(float(f) for f in frequencies_hz), tuple(peaks), twitch,
                          float(duration_ms))
