"""The objective of a fit pooling several recordings: each target's rates from its recording's.

:class:`PooledProblem` is a :class:`~twitchfit.fit.problem.Problem` whose targets each carry a
recording id (:class:`twitchfit.inputs.spec_pooling.PoolingSpec`). The pooled rates of a target
are its recording's; every other parameter (amplitude, onset, baseline, noise) is shared:

- partial pooling: the declared rate ``k`` is the population value (the median of the
  log-normal between recordings), ``spread_k`` the sd of ``log k`` between recordings, and
  ``log k_<recording> ~ Normal(log k, spread_k)``. Centred (the default), the recordings' rates
  ``k_<recording>`` are parameters and that density is their prior (:meth:`PooledProblem.
  population_log_density`); non-centred, standard-normal offsets ``offset_k_<recording>`` are,
  and ``k_<recording> = k * exp(spread_k * offset_k_<recording>)``. The two are the same model
  (the densities differ by the Jacobian ``spread_k`` per recording and rate of
  ``d log k_r / d offset``); each reports the other's quantities as derived. Non-centred removes
  the funnel between a small spread and rates close together when the data say little about
  each recording (Papaspiliopoulos, Roberts and Skold 2007); where each recording pins its
  rates far tighter than the spread, the offsets are tied to the spread along curved ridges
  and the centred form is the one that mixes (README, "Pooling recordings");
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

import math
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
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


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
        ``pooling.spread_prior_sd``, log units) and, centred, ``<rate>_<recording>`` (the
        declared rate's bounds and unit; no prior of their own, the population's density is
        added by :class:`PooledProblem`) or, non-centred, ``offset_<rate>_<recording>``
        (standard normal); no pooling replaces each pooled rate by ``<rate>_<recording>``
        copies; complete pooling returns ``parameters``.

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
                if pooling.centred:
                    name = recording_rate_name(rate, recording)
                    out[name] = replace(parameters[rate], name=name, prior=None,
                                        prior_defaulted=False)
                else:
                    name = offset_name(rate, recording)
                    out[name] = ParameterSpec(name, 0.0, *OFFSET_BOUNDS, True,
                                              NormalPrior(0.0, 1.0), unit="", log_scale=False)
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
        column = self._index["column"]
        self._index["population"] = [
            (column[rate], column[spread_name(rate)], column[recording_rate_name(rate, recording)])
            for rate in self.pooling.rates for recording in self.pooling.recordings
        ] if self.pooling.centred else []

    # -- recordings --------------------------------------------------------------------------------
    def recording_rates(self, full: dict, recording: str) -> dict:
        """The pooled rates of ``recording`` (arrays (m,) or floats, 1/ms)."""
        mode = self.pooling.mode
        out = {}
        for rate in self.pooling.rates:
            if mode == "none" or self.pooling.centred:
                out[rate] = full[recording_rate_name(rate, recording)]
            elif mode == "partial":
                out[rate] = full[rate] * np.exp(full[spread_name(rate)]
                                                * full[offset_name(rate, recording)])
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

    def sampling_centre(self, u) -> np.ndarray:
        """Where the sampler starts, from the least-squares optimum ``u`` (fitting coordinates):
        partial pooling puts each population value at the geometric mean of the recordings'
        rates at ``u``, each spread at their sd of ``log k`` (within :data:`SPREAD_BOUNDS`) and,
        non-centred, the offsets where they give those rates; other modes return ``u``.

        The data determine the recordings' rates and neither the population values nor the
        spreads, so least squares leaves those where its steps took them (a spread of 0.001
        with rates 10 % apart, the posterior density e^-10^7 times its mode's).
        """
        u = np.array(u, dtype=float)
        if self.pooling.mode != "partial":
            return u
        column = self._index["column"]
        full = self.full_parameters(self.to_natural(u)[None, :])
        logs = {recording: {rate: float(np.log(value[0])) for rate, value
                            in self.recording_rates(full, recording).items()}
                for recording in self.pooling.recordings}
        for rate in self.pooling.rates:
            values = np.array([logs[recording][rate] for recording in self.pooling.recordings])
            spread = float(np.clip(np.std(values, ddof=1), *SPREAD_BOUNDS))
            u[column[rate]] = float(np.mean(values))
            u[column[spread_name(rate)]] = math.log(spread)
            if not self.pooling.centred:
                for recording, value in zip(self.pooling.recordings, values):
                    u[column[offset_name(rate, recording)]] = (value - u[column[rate]]) / spread
        return u

    def sampling_centre_note(self) -> str | None:
        """Partial pooling: the least-squares column's population values and spreads are the
        two-stage estimates :meth:`sampling_centre` computes."""
        if self.pooling.mode != "partial":
            return None
        return ("partial pooling: least squares fits each recording's rates; its population "
                "values and spreads are the recordings' geometric mean and sd of log rate "
                "(two-stage estimates, where the sampler starts), not least-squares estimates")

    # -- prior: centred, the recordings' rates around the population -------------------------------
    def population_log_density(self, theta) -> np.ndarray:
        """Centred partial pooling: the log density of the recordings' rates given the population,
        shape (m,); zero otherwise.

        ``sum over rates and recordings of log LogNormal(k_r; median k, sigma spread_k)`` (density
        in ``k_r``, 1/(1/ms)): ``-log k_r - log spread_k - log sqrt(2 pi) - z^2 / 2`` with
        ``z = (log k_r - log k) / spread_k``, for natural values ``theta`` (m, ndim) with positive
        rates and spreads.
        """
        with np.errstate(divide="ignore", invalid="ignore"):  # columns of onset, baseline unused
            log_theta = np.log(np.atleast_2d(np.asarray(theta, dtype=float)))
        return self._population_terms(log_theta)

    def _population_terms(self, log_theta) -> np.ndarray:
        """:meth:`population_log_density` from the logarithm of the natural values (m, ndim)."""
        total = np.zeros(log_theta.shape[0])
        for rate, spread, recording in self._index["population"]:
            z = (log_theta[:, recording] - log_theta[:, rate]) / np.exp(log_theta[:, spread])
            total -= log_theta[:, recording] + log_theta[:, spread] + _LOG_SQRT_2PI + 0.5 * z * z
        return total

    def log_prior(self, theta) -> np.ndarray:
        """:meth:`Problem.log_prior` and, centred, :meth:`population_log_density`."""
        out = super().log_prior(theta)
        if self._index["population"]:
            good = np.isfinite(out)
            out[good] += self.population_log_density(np.atleast_2d(theta)[good])
        return out

    def log_posterior(self, u) -> np.ndarray:
        """:meth:`Problem.log_posterior` with :meth:`population_log_density` (centred); -inf where
        a recording's rates break the order."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        out = super().log_posterior(u)
        if self._index["recording_order"] and self.pooling.mode != "complete":
            out[~self._recordings_in_order(self.to_natural(u))] = -np.inf
        if self._index["population"]:  # the rates and spreads are sampled in their logarithm
            good = np.isfinite(out)
            out[good] += self._population_terms(u[good])
        return out

    def draw_prior(self, rng, size: int) -> np.ndarray:
        """Candidates from the prior before bounds and order, shape (size, ndim) (natural values):
        each parameter from its own prior, in order; centred, each recording's rate
        ``k exp(spread_k z)`` from the population drawn before it (z standard normal)."""
        population = {recording: (rate, spread)
                      for rate, spread, recording in self._index["population"]}
        out = np.empty((size, self.ndim))
        for j, parameter in enumerate(self.varied):
            if j in population:
                rate, spread = population[j]
                out[:, j] = out[:, rate] * np.exp(out[:, spread] * rng.standard_normal(size))
            else:
                out[:, j] = parameter.prior.sample(rng, size=size)
        return out

    @property
    def figure_parameters(self) -> tuple[str, ...]:
        """The varied parameters without the recordings' offsets or rates (both are in the
        summary): a corner plot of 21 parameters is 47 inches wide."""
        hidden = {name for rate in self.pooling.rates for recording in self.pooling.recordings
                  for name in (offset_name(rate, recording), recording_rate_name(rate, recording))}
        if self.pooling.mode == "none":
            return self.varied_names
        return tuple(name for name in self.varied_names if name not in hidden)

    # -- derived -----------------------------------------------------------------------------------
    def _other_form(self) -> dict:
        """Partial pooling: the names the other parameterisation samples, with their units
        (non-centred: each recording's rates, 1/ms; centred: the offsets, dimensionless)."""
        if self.pooling.mode != "partial":
            return {}
        name, unit = ((offset_name, "") if self.pooling.centred else (recording_rate_name, "1/ms"))
        return {name(rate, recording): unit
                for rate in self.pooling.rates for recording in self.pooling.recordings}

    @property
    def extra_derived_units(self) -> dict:
        """Units of what partial pooling derives (:meth:`derived`)."""
        return self._other_form()

    def derived(self, theta) -> dict[str, np.ndarray]:
        """The features at the population rates and, for partial pooling, what the other
        parameterisation samples: non-centred each recording's rates, centred each offset
        ``(log k_r - log k) / spread_k``; arrays (m,)."""
        out = super().derived(theta)
        if self.pooling.mode != "partial":
            return out
        full = self.full_parameters(theta)
        m = np.atleast_2d(theta).shape[0]
        for recording in self.pooling.recordings:
            for rate, value in self.recording_rates(full, recording).items():
                if self.pooling.centred:
                    name = offset_name(rate, recording)
                    value = np.log(value / full[rate]) / full[spread_name(rate)]
                else:
                    name = recording_rate_name(rate, recording)
                out[name] = np.broadcast_to(value, (m,)).copy()
        return out
