"""The objective of a fit pooling several recordings: each target's rates from its recording's.

:class:`PooledProblem` is a :class:`~twitchfit.fit.problem.Problem` whose targets each carry a
recording id (:class:`twitchfit.inputs.spec_pooling.PoolingSpec`). The pooled rates of a target
are its recording's; every other parameter (amplitude, onset, baseline, noise) is shared:

- partial pooling (non-centred): the declared rate ``k`` is the population value (the median of
  the log-normal between recordings), ``spread_k`` the sd of ``log k`` between recordings, and
  ``offset_k_<recording>`` standard-normal offsets, so that
  ``k_<recording> = k * exp(spread_k * offset_k_<recording>)``. Sampling the offsets instead of
  the recordings' rates themselves removes the funnel between a small spread and rates close
  together (Papaspiliopoulos, Roberts and Skold 2007);
- no pooling: ``k_<recording>`` are parameters of their own (each with the declared rate's bounds
  and prior); the rate ``k`` reported is their geometric mean;
- complete pooling: one set of rates for every recording (exactly the likelihood of a spec
  without ``[pooling]``).

The rates' order constraint holds for every recording's rates. :func:`pooled_parameters` builds
the parameter set of a mode from the spec's. Which parameters are rates is the model's
(:func:`twitchfit.model.temperature.rate_names`); nothing here names one. Not for temperatures
(:mod:`twitchfit.fit.conditions`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import SpecError
from ..inputs.priors import NormalPrior, TruncNormalPrior
from ..inputs.spec_types import ParameterSpec
from .per_target import PerTargetParameters
from .problem import Problem

#: Bounds of a spread (sd of log k between recordings): up to a factor e^3 = 20 per sd.
SPREAD_BOUNDS = (1e-3, 3.0)
#: Bounds of a standard-normal offset (beyond them the prior mass is below 2e-9).
OFFSET_BOUNDS = (-6.0, 6.0)
#: Initial value of each spread.
SPREAD_START = 0.1


def spread_name(rate: str) -> str:
    """The parameter holding the spread of ``rate`` between recordings (partial pooling)."""
    return f"spread_{rate}"


def offset_name(rate: str, recording: str) -> str:
    """The standard-normal offset of ``rate`` in ``recording`` (partial pooling)."""
    return f"offset_{rate}_{recording}"


def recording_rate_name(rate: str, recording: str) -> str:
    """The rate of one recording: a parameter (no pooling) or a derived quantity (partial)."""
    return f"{rate}_{recording}"


def pooled_parameters(parameters: dict, pooling) -> dict:
    """The parameter set of a pooled fit from the spec's (name to ParameterSpec).

    Parameters
    ----------
    parameters : dict of str to ParameterSpec
        The spec's parameters; each pooled rate declared and varied.
    pooling : twitchfit.inputs.spec_pooling.PoolingSpec

    Returns
    -------
    dict of str to ParameterSpec
        Partial pooling adds ``spread_<rate>`` (half-normal prior of scale
        ``pooling.spread_prior_sd``, log units) and ``offset_<rate>_<recording>`` (standard
        normal); no pooling replaces each pooled rate by ``<rate>_<recording>`` copies; complete
        pooling returns ``parameters``.

    Raises
    ------
    SpecError
        A name the mode adds is already a parameter.
    """
    if pooling.mode == "complete":
        return dict(parameters)
    out = {}
    for name, parameter in parameters.items():
        if name not in pooling.rates:
            out[name] = parameter
        elif pooling.mode == "none":
            for recording in pooling.recordings:
                copy = recording_rate_name(name, recording)
                out[copy] = replace(parameter, name=copy)
        else:
            out[name] = parameter
    if pooling.mode == "partial":
        low, high = SPREAD_BOUNDS
        for rate in pooling.rates:
            name = spread_name(rate)
            out[name] = ParameterSpec(
                name, SPREAD_START, low, high, True,
                TruncNormalPrior(0.0, pooling.spread_prior_sd, 0.0, high), unit="",
                log_scale=True)
        for rate in pooling.rates:
            for recording in pooling.recordings:
                name = offset_name(rate, recording)
                out[name] = ParameterSpec(name, 0.0, *OFFSET_BOUNDS, True, NormalPrior(0.0, 1.0),
                                          unit="", log_scale=False)
    n_rates, n_recordings = len(pooling.rates), len(pooling.recordings)
    added = (n_rates * (n_recordings - 1) if pooling.mode == "none"
             else n_rates * (1 + n_recordings))
    if len(out) != len(parameters) + added:
        raise SpecError(f"a recording id makes a parameter name the spec already uses "
                        f"(recordings {', '.join(pooling.recordings)})", field="pooling",
                        value=pooling.mode)
    return out


@dataclass(frozen=True)
class PooledProblem(PerTargetParameters, Problem):
    """A :class:`Problem` with a recording per target (see the module docstring).

    Attributes
    ----------
    pooling : twitchfit.inputs.spec_pooling.PoolingSpec
        Mode, pooled rates and recordings.
    target_recordings : dict of str to str
        Recording id of each target, by its label (``targets[0]`` ...).
    """

    pooling: object = None
    target_recordings: dict = None

    def __post_init__(self):
        super().__post_init__()
        self._index["raw_keys"] = set(self._index["fixed"]) | set(self._index["column"])
        pairs = list(zip(self.order[:-1], self.order[1:]))
        self._index["recording_order"] = [(a, b) for a, b in pairs
                                          if a in self.pooling.rates or b in self.pooling.rates]

    # -- recordings --------------------------------------------------------------------------------
    def recording_rates(self, full: dict, recording: str) -> dict:
        """The pooled rates of ``recording`` (arrays (m,) or floats, 1/ms)."""
        mode = self.pooling.mode
        out = {}
        for rate in self.pooling.rates:
            if mode == "partial":
                out[rate] = full[rate] * np.exp(full[spread_name(rate)]
                                                * full[offset_name(rate, recording)])
            elif mode == "none":
                out[rate] = full[recording_rate_name(rate, recording)]
            else:
                out[rate] = full[rate]
        return out

    def with_rates(self, full: dict, rates: dict) -> dict:
        """``full`` with the pooled rates replaced by ``rates``, completed by the model."""
        raw = {name: value for name, value in full.items() if name in self._index["raw_keys"]}
        raw.update(rates)
        return self.model.complete(raw)

    def recording_parameters(self, full: dict, recording: str) -> dict:
        """All parameters of one recording."""
        return self.with_rates(full, self.recording_rates(full, recording))

    def target_parameters(self, full: dict, label: str) -> dict:
        """The parameters of the target ``label``'s recording; ``full`` for anything else."""
        if label not in self.target_recordings or self.pooling.mode == "complete":
            return full
        return self.recording_parameters(full, self.target_recordings[label])

    def full_parameters(self, theta) -> dict:
        """:meth:`Problem.full_parameters`; with no pooling each pooled rate is the geometric
        mean of the recordings' (there is no population value)."""
        full = super().full_parameters(theta)
        if self.pooling.mode != "none":
            return full
        means = {rate: np.exp(np.mean([np.log(full[recording_rate_name(rate, recording)])
                                       for recording in self.pooling.recordings], axis=0))
                 for rate in self.pooling.rates}
        return self.with_rates(full, means)

    # -- prior: the order holds for every recording ------------------------------------------------
    def _recordings_in_order(self, theta) -> np.ndarray:
        theta = np.atleast_2d(theta)
        ok = np.ones(theta.shape[0], dtype=bool)
        if not self._index["recording_order"] or self.pooling.mode == "complete":
            return ok
        full = self.full_parameters(theta)
        for recording in self.pooling.recordings:
            rates = {**full, **self.recording_rates(full, recording)}
            for faster, slower in self._index["recording_order"]:
                ok &= np.asarray(rates[faster] >= rates[slower])
        return ok

    def inside(self, theta) -> np.ndarray:
        """:meth:`Problem.inside`, and every recording's rates in the order constraint."""
        return super().inside(theta) & self._recordings_in_order(theta)

    def log_posterior(self, u) -> np.ndarray:
        """:meth:`Problem.log_posterior`; -inf where a recording's rates break the order."""
        out = super().log_posterior(u)
        if self._index["recording_order"] and self.pooling.mode != "complete":
            out[~self._recordings_in_order(self.to_natural(np.atleast_2d(u)))] = -np.inf
        return out

    @property
    def figure_parameters(self) -> tuple[str, ...]:
        """The varied parameters without the standard-normal offsets (their recordings' rates
        are in the summary): a corner plot of 21 parameters is 47 inches wide."""
        offsets = {offset_name(rate, recording) for rate in self.pooling.rates
                   for recording in self.pooling.recordings}
        return tuple(name for name in self.varied_names if name not in offsets)

    # -- derived -----------------------------------------------------------------------------------
    @property
    def extra_derived_units(self) -> dict:
        """Units of each recording's rates (partial pooling: derived; 1/ms)."""
        if self.pooling.mode != "partial":
            return {}
        return {recording_rate_name(rate, recording): "1/ms"
                for rate in self.pooling.rates for recording in self.pooling.recordings}

    def derived(self, theta) -> dict[str, np.ndarray]:
        """The features at the population rates and, for partial pooling, each recording's
        rates; arrays (m,)."""
        out = super().derived(theta)
        if self.pooling.mode != "partial":
            return out
        full = self.full_parameters(theta)
        m = np.atleast_2d(theta).shape[0]
        for recording in self.pooling.recordings:
            for rate, value in self.recording_rates(full, recording).items():
                out[recording_rate_name(rate, recording)] = np.broadcast_to(value, (m,)).copy()
        return out
