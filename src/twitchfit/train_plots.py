"""Figures of pulse trains: the force through a train, and the force-frequency curve.

Drawn from numbers computed elsewhere (:mod:`twitchfit.model.trains`); not attached to pyplot.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def train_figure(model, values, time, force, stimuli, curve=None) -> Figure:
    """The force after a train (stimuli marked), and beside it the force-frequency curve.

    Parameters
    ----------
    model : TwitchModel
    values : dict
        The parameter set (floats).
    time, force : ndarray, shape (n,)
        ms and model units.
    stimuli : ndarray, shape (s,), ms
    curve : twitchfit.model.trains.ForceFrequency, optional
        With it, a second panel: the peak force of each train over the twitch's, and the force of
        each train against time on the first.

    Returns
    -------
    matplotlib.figure.Figure
    """
    columns = 2 if curve is not None else 1
    figure = Figure(figsize=(5.0 * columns, 3.6))
    ax = figure.add_subplot(1, columns, 1)
    if curve is not None:
        from .model.trains import regular_train

        onset = np.zeros(1)
        gain = float(np.ravel(model.gain(values))[0])
        span = np.arange(0.0, curve.duration_ms + 200.0, 0.5)
        for frequency in curve.frequencies_hz:
            train = regular_train(frequency, curve.duration_ms)
            ax.plot(span, gain * model.train_matrix(span, values, onset, train)[0], lw=1.0,
                    label=f"{frequency:g} Hz")
        ax.legend(fontsize=7, frameon=False, title="train", title_fontsize=7)
    else:
        ax.plot(time, force, color="tab:blue", lw=1.2, label=model.name)
        ax.plot(stimuli, np.zeros_like(stimuli), "|", color="black", ms=10, label="stimuli")
        ax.legend(fontsize=7, frameon=False)
    ax.set_xlabel("time after the first stimulus (ms)")
    ax.set_ylabel("force (model units)")
    ax.set_title(f"{model.short_title}: {'trains' if curve is not None else 'response'}",
                 fontsize=9)
    if curve is not None:
        right = figure.add_subplot(1, 2, 2)
        ratio = np.array(curve.peak_force) / curve.twitch_peak
        right.semilogx(curve.frequencies_hz, ratio, "o-", color="tab:red")
        right.set_xlabel("stimulation frequency (Hz)")
        right.set_ylabel("peak force / twitch peak")
        right.set_title(f"force-frequency ({curve.duration_ms:g} ms trains)", fontsize=9)
        right.axhline(1.0, color="0.6", lw=0.6)
    figure.tight_layout()
    return figure
