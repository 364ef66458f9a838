"""Posterior predictions of a pooled fit for one recording, or for a new one, from its folder.

:func:`predict_pooled` reads a result folder written from a spec with ``[pooling]``
(``summary.json`` and ``posterior.nc``) and returns the distribution of the pooled rates and of
the twitch times (:class:`PooledPrediction`):

- for a recording (``recording = "twitch_1"``): that recording's own rates in every posterior
  draw (partial pooling: its ``k_r``, sampled (centred) or ``k exp(spread_k offset_k_r)``
  (non-centred); no pooling: its own parameters; complete pooling: the shared rates);
- without one, a new recording drawn from the population: for partial pooling every draw's
  ``k exp(spread_k z)`` with ``z`` a fresh standard-normal draw (seeded, recorded); complete
  pooling: the shared rates; no pooling has no population (an error says so).

These are the model's twitch times (no measurement noise; t_c from the stimulus, including the
onset latency). Not for temperature fits (:mod:`twitchfit.results.prediction`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError

#: Seed of the standard-normal draws of a new recording.
DEFAULT_SEED = 20261215
#: The condition key naming a recording.
RECORDING_KEY = "recording"


@dataclass(frozen=True)
class PooledPrediction:
    """The posterior distribution of one recording's (or a new recording's) rates and times.

    Attributes
    ----------
    name : str
        The fit's name.
    mode : str
        The fit's pooling mode.
    recording : str or None
        The recording; None for a new recording drawn from the population.
    rates : dict of str to dict
        Per pooled rate (1/ms): ``mean``, ``sd``, ``median``, ``q05``, ``q95``, ``n``,
        ``n_non_finite``.
    t_c, t_half : dict
        The same statistics of the twitch times (ms; t_c from the stimulus).
    n_draws : int
    seed : int or None
        Seed of the new recording's offsets (None for a fitted recording).
    """

    name: str
    mode: str
    recording: str | None
    rates: dict
    t_c: dict
    t_half: dict
    n_draws: int
    seed: int | None

    def summary(self) -> dict:
        """Plain JSON: top-level ``t_c`` and ``t_half`` objects, ``rates``, the recording."""
        return {"name": self.name, "pooling": self.mode, "recording": self.recording,
                "population": self.recording is None, "t_c": self.t_c, "t_half": self.t_half,
                "rates": self.rates, "n_draws": self.n_draws, "seed": self.seed,
                "units": {"t_c": "ms", "t_half": "ms", "rates": "1/ms"}}


def parse_condition(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` of ``--condition``; ValueError naming what is wrong."""
    key, equals, value = text.partition("=")
    if not equals or not key.strip() or not value.strip():
        raise ValueError(f"must be KEY=VALUE, e.g. {RECORDING_KEY}=twitch_1, got {text!r}")
    if key.strip() != RECORDING_KEY:
        raise ValueError(f"the only condition of a pooled fit is {RECORDING_KEY}, got "
                         f"{key.strip()!r}")
    return key.strip(), value.strip()


def predict_pooled(result_dir, recording: str | None = None, seed: int = DEFAULT_SEED):
    """The posterior rates and twitch times of one recording of a pooled fit, or of a new one.

    Parameters
    ----------
    result_dir : path
        A result folder of a fit of a spec with ``[pooling]``.
    recording : str, optional
        One of the fit's recordings; None: a new recording drawn from the population.
    seed : int
        Seed of the new recording's standard-normal offsets.

    Returns
    -------
    PooledPrediction

    Raises
    ------
    DataError
        The folder's fit is not pooled, has no posterior, does not know ``recording``, or (no
        pooling) has no population (one line naming the folder and the field).
    """
    from ..fit.pooling import offset_name, recording_rate_name, spread_name
    from ..fit.sampling import describe_distribution
    from ..inputs.spec_pooling import PoolingSpec
    from ..model.registry import get_model
    from .prediction import posterior_values, require_posterior
    from .summary import read_summary

    folder = str(Path(result_dir))
    summary = read_summary(result_dir)
    spec = summary.provenance.spec or {}
    if not isinstance(spec.get("pooling"), dict):
        what = ("a temperature fit: give --temperature T" if isinstance(spec.get("temperature"),
                                                                        dict)
                else "this fit has neither [pooling] nor [temperature]: nothing to predict at")
        raise DataError(what, file=folder, field="summary.json: provenance.spec.pooling",
                        value=None)
    require_posterior(summary, result_dir)
    pooling = PoolingSpec.from_summary(spec["pooling"])
    if recording is not None and recording not in pooling.recordings:
        raise DataError(f"no recording {recording!r} in this fit (its recordings: "
                        f"{', '.join(pooling.recordings)})", file=folder,
                        field="--condition recording", value=recording)
    if recording is None and pooling.mode == "none":
        raise DataError("a fit without pooling has no population; give --condition "
                        f"recording=ID (one of {', '.join(pooling.recordings)})", file=folder,
                        field="--condition", value=None)
    model = get_model(summary.model)
    values = posterior_values(result_dir, summary, model)
    n = max(int(np.size(value)) for value in values.values())
    used_seed = None
    if pooling.mode == "partial" and (recording is None or not pooling.centred):
        if recording is None:
            used_seed = int(seed)
            offsets = np.random.default_rng(used_seed).standard_normal((len(pooling.rates), n))
        else:
            offsets = [values[offset_name(rate, recording)] for rate in pooling.rates]
        for rate, offset in zip(pooling.rates, offsets):
            values[rate] = values[rate] * np.exp(values[spread_name(rate)] * offset)
    elif pooling.mode == "none" or pooling.centred:  # the recording's rates are parameters
        for rate in pooling.rates:
            values[rate] = values[recording_rate_name(rate, recording)]
    full = model.complete(values)
    with np.errstate(all="ignore"):
        shape = model.shape_features(full)
    t_c = np.broadcast_to(shape["t_c"] + full.get("onset", 0.0), (n,))
    rates = {rate: describe_distribution(np.broadcast_to(np.asarray(full[rate], dtype=float),
                                                         (n,)))
             for rate in pooling.rates}
    return PooledPrediction(summary.name, pooling.mode, recording, rates,
                            describe_distribution(t_c),
                            describe_distribution(np.broadcast_to(shape["t_half"], (n,))), n,
                            used_seed)
