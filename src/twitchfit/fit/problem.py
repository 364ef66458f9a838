"""Residuals, log-likelihood and the vectorised log-posterior of one fit.

A :class:`Problem` holds what a fit needs, already checked: the parameters (value, bounds, vary,
prior), the targets (feature times with spreads; prepared traces), the order constraint and the
mechanics constants. It evaluates everything for many parameter sets at once (an emcee ensemble),
with the exact model.

Coordinates. Positive parameters (rates, amplitude, scale, noise_sd, and any parameter whose lower
bound is positive) are sampled and least-squares fitted in their logarithm, ``u = log(theta)``; the
others (onset, baseline) as they are. Priors are stated on ``theta``; the log-posterior in ``u``
adds the log-Jacobian ``sum(log theta)`` so that the prior is the one the spec states. Everything
reported is in ``theta``.

Model. The :class:`~twitchfit.model.base.TwitchModel` named by the spec predicts
``gain * shape(t)``; the fitted signal is ``gain * scale * shape(t - onset) + baseline`` (for the
paper's cascade the gain of the force is ``amplitude = p0 k1_star k2_star``, or the ``amplitude``
parameter where a spec names it). t_c is reported from the stimulus, i.e. including the onset
latency.

Noise. Features targets: independent Gaussian with the stated spreads. Traces: the trace's noise
model (:attr:`TraceData.noise`, chosen when the data were read): ``white``, independent Gaussian of
sd ``noise_sd``; ``ar1``, stationary AR(1) noise with innovation sd ``noise_sd`` and lag-1
coefficient ``noise_ar1`` (:mod:`twitchfit.fit.noise`), whose exact likelihood is evaluated in O(n)
through the whitened residuals; ``ar``, stationary AR(p) noise with innovation sd ``noise_sd`` and
fixed coefficients :attr:`TraceData.ar_coefficients` (estimated from the pre-stimulus segment,
:mod:`twitchfit.fit.autoregressive`), exact likelihood in O(n p) likewise. The weighted residuals
least squares minimises are the whitened residuals over ``noise_sd``, so their sum of squares is
``-2 log L`` up to terms in the noise parameters alone.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import SpecError
from ..inputs.spec import ParameterSpec
from ..model.base import TwitchModel
from ..model.registry import get_model
from ..model.uniform_grid import uniform_step
from ..model.vocabulary import FEATURE_UNITS, NUISANCE_PARAMETERS
from .autoregressive import ARProcess
from .compiled_posterior import AR1, NO_TRACE, NUISANCES, WHITE, CompiledPosterior
from .ensemble_prior import EnsemblePrior
from .features_likelihood import add_features_target
from .heterogeneity import HETEROGENEITY, total_spreads
from .noise import ar1_pointwise_log_likelihood, simulate_ar1, whiten
from .trace_likelihood import per_set, whitened_sum_of_squares

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class TraceData:
    """A prepared trace target: time in ms after the stimulus, baseline-subtracted signal.

    Attributes
    ----------
    time_ms : ndarray, shape (n,), ms
        Evenly spaced sample times after the stimulus.
    signal : ndarray, shape (n,), signal units
    noise_sd : float or None
        Stated noise sd (innovation sd for AR(1) noise), signal units; None: the ``noise_sd``
        parameter.
    kind : str
        ``"force"`` or ``"calcium"``.
    label : str
        The target's name in outputs, e.g. ``"targets[0]"``.
    noise : str
        The noise model: ``"white"``, ``"ar1"`` (coefficient: the ``noise_ar1`` parameter) or
        ``"ar"`` (AR(p) with the fixed ``ar_coefficients``).
    ar_coefficients : tuple of float
        ``a_1 .. a_p`` of AR(p) noise, per sample of ``time_ms`` (dimensionless); empty otherwise.
    stimuli : tuple of float, ms
        A pulse train's stimulus times after the first (0 first): the model's response to all of
        them is fitted (:meth:`~twitchfit.model.base.TwitchModel.train_matrix`); empty or ``(0,)``
        for a single twitch.
    """

    time_ms: np.ndarray
    signal: np.ndarray
    noise_sd: float | None
    kind: str = "force"
    label: str = "trace"
    noise: str = "white"
    ar_coefficients: tuple = ()
    stimuli: tuple = ()

    @property
    def is_train(self) -> bool:
        """More than one stimulus."""
        return len(self.stimuli) > 1

    def ar_process(self) -> ARProcess | None:
        """The AR(p) process of an ``"ar"`` trace, else None."""
        return ARProcess(tuple(self.ar_coefficients)) if self.noise == "ar" else None


@dataclass(frozen=True)
class Problem:
    """Everything the objective needs for one fit (see the module docstring).

    Attributes
    ----------
    parameters : tuple of twitchfit.inputs.spec.ParameterSpec
        Every parameter that enters the model, varied or fixed.
    features : tuple of twitchfit.inputs.spec.FeaturesTarget
    traces : tuple of TraceData
    order : tuple of str
        Rate names that must be non-increasing, e.g. ``("k1", "k2", "k3")`` for k1 >= k2 >= k3.
    mechanics : dict or None
        ``{"stiffness": k, "dforce_dcalcium": dF/dC}`` for the viscoelastic constants.
    model : TwitchModel or str
        The twitch model, or its registered name.
    """

    parameters: tuple
    features: tuple = ()
    traces: tuple = ()
    order: tuple = ()
    mechanics: dict | None = None
    model: TwitchModel | str = "biomimetic"
    _index: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    #: True where targets are predicted at conditions of their own (:meth:`features_per_target`).
    multi_condition = False
    #: Declared parameters fitted as copies per condition (:mod:`twitchfit.fit.per_condition`).
    copied_parameters = frozenset()

    def __post_init__(self):
        # A prior narrower than [min, max] narrows the bounds: there the posterior is zero.
        if isinstance(self.model, str):
            object.__setattr__(self, "model", get_model(self.model))
        object.__setattr__(self, "parameters", tuple(_within_prior(p) for p in self.parameters))
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise SpecError("parameter declared twice", field="parameters", value=names)
        declared = set(names) | self.copied_parameters  # a parameter with copies is declared
        if (self.traces and any(t.noise_sd is None for t in self.traces)
                and "noise_sd" not in declared):
            raise SpecError("a trace without noise_sd needs a noise_sd parameter",
                            field="parameters", value=None)
        for trace in self.traces:
            if trace.noise not in ("white", "ar1", "ar"):
                raise SpecError("a trace's noise model must be 'white', 'ar1' or 'ar' (auto is "
                                "resolved when the data are read)", field=f"{trace.label}.noise",
                                value=trace.noise)
            if trace.noise == "ar":
                try:
                    trace.ar_process()
                except ValueError as error:
                    raise SpecError(str(error), field=f"{trace.label}.noise",
                                    value=list(trace.ar_coefficients)) from None
        if HETEROGENEITY in declared and not self.features:
            raise SpecError("heterogeneity widens features targets: declare it only with one",
                            field=f"parameters.{HETEROGENEITY}", value=None)
        if any(t.noise == "ar1" for t in self.traces) and "noise_ar1" not in declared:
            raise SpecError("a trace with AR(1) noise needs a noise_ar1 parameter",
                            field="parameters", value=None)
        varied = [p for p in self.parameters if p.vary]
        if varied and all(p.name == "noise_sd" for p in varied):
            raise SpecError("only noise_sd varies: vary at least one model parameter",
                            field="parameters.noise_sd.vary", value=True)
        fixed = dict(self.model.defaults())
        fixed.update({p.name: p.default for p in NUISANCE_PARAMETERS if p.default is not None})
        fixed.update({p.name: p.value for p in self.parameters if not p.vary})
        for p in varied:
            fixed.pop(p.name, None)
        priors = [(j, getattr(p.prior, "_log_pdf_array", p.prior.log_pdf))
                  for j, p in enumerate(varied) if p.prior is not None]
        column = {p.name: j for j, p in enumerate(varied)}
        pairs = list(zip(self.order[:-1], self.order[1:]))
        self._index.update({
            "declared": frozenset(declared),
            "column": column,
            "order_columns": [(column[a], column[b]) for a, b in pairs
                              if a in column and b in column],
            "order_fixed": [(a, b) for a, b in pairs if a not in column or b not in column],
            "ar": [trace.ar_process() for trace in self.traces],
            "steps": [uniform_step(trace.time_ms) for trace in self.traces],
            "buffers": {},
            "features": [(t.values(), t.spreads(), float(np.sum(np.log(t.spreads()))))
                         for t in self.features],
            "fixed": fixed,
            "lower": np.array([p.min for p in varied], dtype=float),
            "upper": np.array([p.max for p in varied], dtype=float),
            "log_mask": np.array([p.log_scale for p in varied], dtype=bool),
            "initial": np.array([p.value for p in varied], dtype=float),
            "priors": priors,
        })
        self._index["ensemble_prior"] = EnsemblePrior.build(
            varied, self._index["order_columns"], self._index["order_fixed"])

    # -- parameter bookkeeping -------------------------------------------------------------------
    @property
    def varied(self) -> tuple:
        """The varied parameters, in declaration order."""
        return tuple(p for p in self.parameters if p.vary)

    @property
    def varied_names(self) -> tuple[str, ...]:
        """Names of the varied parameters."""
        return tuple(p.name for p in self.varied)

    @property
    def figure_parameters(self) -> tuple[str, ...]:
        """The varied parameters the corner and chain figures draw (here all of them)."""
        return self.varied_names

    @property
    def ndim(self) -> int:
        """Number of varied parameters."""
        return len(self._index["column"])

    def sampling_centre(self, u) -> np.ndarray:
        """Where the sampler starts, from the least-squares optimum ``u`` (fitting coordinates):
        ``u`` itself (a pooled problem moves the population values least squares does not see,
        :meth:`twitchfit.fit.pooling.PooledProblem.sampling_centre`)."""
        return u

    def sampling_centre_note(self) -> str | None:
        """What :meth:`sampling_centre` puts in the least-squares column, for the fit's warnings
        (None: it changes nothing)."""
        return None

    def initial_coordinates(self) -> np.ndarray:
        """The spec's initial values of the varied parameters, in fitting coordinates."""
        return self.to_coordinates(self._index["initial"])

    def to_natural(self, u) -> np.ndarray:
        """Fitting coordinates, shape (..., ndim), to natural values of the same shape."""
        u = np.asarray(u, dtype=float)
        mask = self._index["log_mask"]
        return np.where(mask, np.exp(np.where(mask, u, 0.0)), u)

    def to_coordinates(self, theta) -> np.ndarray:
        """Natural values of the varied parameters, shape (..., ndim), to fitting coordinates."""
        theta = np.asarray(theta, dtype=float)
        mask = self._index["log_mask"]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(mask, np.log(np.where(mask, theta, 1.0)), theta)

    def full_parameters(self, theta) -> dict:
        """All model and nuisance parameters from natural values (m, ndim).

        Varied parameters are arrays of shape (m,), fixed ones floats; what the model computes from
        them (e.g. the cascade's ``amplitude = p0 k1_star k2_star``) is added by
        :meth:`~twitchfit.model.base.TwitchModel.complete`.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        values = dict(self._index["fixed"])
        for name, j in self._index["column"].items():
            values[name] = theta[:, j]
        return self.model.complete(values)

    # -- prior -------------------------------------------------------------------------------------
    def inside(self, theta) -> np.ndarray:
        """Boolean (m,): inside the bounds and satisfying the order constraint."""
        theta = np.atleast_2d(theta)
        ok = np.all((theta >= self._index["lower"]) & (theta <= self._index["upper"]), axis=1)
        for faster, slower in self._index["order_columns"]:
            ok &= theta[:, faster] >= theta[:, slower]
        if self._index["order_fixed"]:
            full = self.full_parameters(theta)
            for faster, slower in self._index["order_fixed"]:
                ok &= full[faster] >= full[slower]
        return ok

    def log_prior(self, theta) -> np.ndarray:
        """Log prior density of natural values (m, ndim); -inf outside bounds or constraints."""
        theta = np.atleast_2d(theta)
        inside = self.inside(theta)
        safe = np.where(inside[:, None], theta, self._index["initial"])
        total = np.zeros(theta.shape[0])
        for j, log_pdf in self._index["priors"]:
            total += log_pdf(safe[:, j])
        return np.where(inside, total, -np.inf)

    # -- model predictions -----------------------------------------------------------------------
    def predicted_features(self, full) -> dict[str, np.ndarray]:
        """t_c (from the stimulus, incl. onset), t_half, f_peak (signal units), impulse; arrays
        (m,)."""
        shape = self.model.shape_features(full)
        gain = self.model.gain(full, "force") * full["scale"]
        return {"t_c": shape["t_c"] + full["onset"], "t_half": shape["t_half"],
                "f_peak": shape["f_peak"] * gain, "impulse": shape["impulse"] * gain}

    def features_per_target(self, full) -> list[dict]:
        """:meth:`predicted_features` for each features target, in order: one computation shared
        by all here; a multi-condition problem (:mod:`twitchfit.fit.conditions`) predicts each
        target at its own condition."""
        predicted = self.predicted_features(full)
        return [predicted] * len(self.features)

    @property
    def extra_derived_units(self) -> dict:
        """Units of derived quantities beyond the features and the model's own (none here)."""
        return {}

    def predicted_trace(self, full, trace: TraceData, step=None) -> np.ndarray:
        """Model signal at the trace's times, shape (m, n).

        With ``step`` (the spacing of an evenly spaced trace, ms) the shape comes from
        :meth:`~twitchfit.model.base.TwitchModel.shape_matrix_uniform`, as in
        :meth:`log_likelihood`; otherwise from the closed form at every sample.
        """
        m = _ensemble_size(full)
        onset = np.broadcast_to(full["onset"], (m,))
        if trace.is_train:
            shape = self.model.train_matrix(trace.time_ms, full, onset, trace.stimuli,
                                            signal=trace.kind)
        elif step is None:
            shape = self.model.shape_matrix(trace.time_ms, full, onset, signal=trace.kind)
        else:
            shape = self.model.shape_matrix_uniform(trace.time_ms, step, full, onset,
                                                    signal=trace.kind)
        gain = np.broadcast_to(self.model.gain(full, trace.kind) * full["scale"], (m,))
        baseline = np.broadcast_to(full["baseline"], (m,))
        return gain[:, None] * shape + baseline[:, None]

    # -- residuals and likelihood ------------------------------------------------------------------
    def trace_noise(self, full, trace: TraceData, noise_sd=None, m=None):
        """The noise parameters of one trace: innovation sd and AR(1) coefficient, each (m,).

        Parameters
        ----------
        full : dict
            From :meth:`full_parameters`.
        trace : TraceData
        noise_sd : float, optional
            Overrides the fitted noise level (least squares holds it fixed).
        m : int, optional
            The number of parameter sets, where the caller knows it.

        Returns
        -------
        sigma : ndarray, shape (m,), signal units
            The stated ``noise_sd``, else ``noise_sd`` (the argument), else the parameter.
        phi : ndarray, shape (m,)
            ``noise_ar1`` for an AR(1) trace, zeros for white noise.
        """
        m = _ensemble_size(full) if m is None else m
        if trace.noise_sd is not None:
            sigma = np.full(m, trace.noise_sd)
        elif noise_sd is not None:
            sigma = np.full(m, noise_sd)
        else:
            sigma = full["noise_sd"]
            sigma = sigma if np.shape(sigma) == (m,) else np.broadcast_to(sigma, (m,))
        phi = (np.broadcast_to(np.asarray(full["noise_ar1"], dtype=float), (m,))
               if trace.noise == "ar1" else np.zeros(m))
        return sigma, phi

    def trace_residuals(self, theta, whitened: bool = True) -> dict[str, np.ndarray]:
        """Residuals ``data - model`` of every trace, signal units, for natural values (m, ndim).

        Parameters
        ----------
        theta : array_like, shape (m, ndim) or (ndim,)
        whitened : bool
            Whiten the residuals of AR(1) traces (:func:`twitchfit.fit.noise.whiten`) and AR(p)
            traces (:meth:`twitchfit.fit.autoregressive.ARProcess.whiten`): what the noise model
            says are independent, identically distributed innovations.

        Returns
        -------
        dict of str to ndarray, shape (m, n_k)
            Keyed by the trace's label.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        full = self.full_parameters(theta)
        out = {}
        for trace, process in zip(self.traces, self._index["ar"]):
            e = trace.signal - self.predicted_trace(full, trace)
            if whitened and trace.noise == "ar1":
                e = whiten(e, self.trace_noise(full, trace)[1])
            elif whitened and process is not None:
                e = process.whiten(e)
            out[trace.label] = e
        return out

    def _standardised(self, theta, noise_sd=None, skip_traces=(), uniform=False,
                      skip_features=False):
        """Standardised residuals ``(model - data) / sigma`` of every target, for natural values
        (m, ndim).

        Returns a list of ``(z, log_sigma)`` with ``z`` of shape (m, n_k) and ``log_sigma`` the sum
        of ``log sigma`` over the target's points, shape (m,), such that the target's
        log-likelihood is ``-1/2 sum z^2 - log_sigma - n_k/2 log(2 pi)``. For an AR(1) trace ``z``
        are the whitened residuals over the innovation sd and ``log_sigma`` includes ``-1/2 log(1 -
        phi^2)``; for an AR(p) trace likewise, with ``1/2 sum log v_k`` of its first p samples.
        ``noise_sd`` overrides the fitted noise level of traces that fit it (least squares holds
        it fixed). Traces whose indices are in ``skip_traces`` are left out, and the features
        targets with ``skip_features``; with ``uniform``,
        evenly spaced traces are predicted as in :meth:`log_likelihood` (the recurrence), so that
        the pointwise terms sum to it.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        full = self.full_parameters(theta)
        m = theta.shape[0]
        parts = []
        if self.features and not skip_features:
            for target, (values, spreads, log_sigma), predicted in zip(
                    self.features, self._index["features"], self.features_per_target(full)):
                columns = [predicted["t_c"], predicted["t_half"]]
                if target.f_peak is not None:
                    columns.append(predicted["f_peak"])
                mean = np.stack(columns, axis=1)
                sd = self._features_sd(full, spreads, mean)
                if sd is None:
                    z = (mean - values) / spreads
                    parts.append((z, np.full(m, log_sigma)))
                else:
                    parts.append(((mean - values) / sd, np.sum(np.log(sd), axis=1)))
        for index, (trace, process) in enumerate(zip(self.traces, self._index["ar"])):
            if index in skip_traces:
                continue
            sigma, phi = self.trace_noise(full, trace, noise_sd)
            step = self._index["steps"][index] if uniform else None
            e = self.predicted_trace(full, trace, step) - trace.signal
            if process is not None:
                z = process.whiten(e) / sigma[:, None]
                parts.append((z, trace.signal.size * np.log(sigma)
                              + process.log_determinant_term(trace.signal.size)))
            elif trace.noise == "ar1":
                z = whiten(e, phi) / sigma[:, None]
                parts.append((z, trace.signal.size * np.log(sigma) - 0.5 * np.log1p(-phi * phi)))
            else:
                z = e / sigma[:, None]
                parts.append((z, trace.signal.size * np.log(sigma)))
        return parts

    def residuals(self, theta, noise_sd=None) -> np.ndarray:
        """Weighted residuals ``(model - data) / spread`` for one parameter set (natural values,
        ndim)."""
        compiled = self.compiled_log_posterior()
        if compiled is not None and not self.traces:  # one compiled call, the same numbers
            return compiled.features_residuals(theta)
        parts = self._standardised(np.asarray(theta, dtype=float)[None, :], noise_sd)
        return np.concatenate([z[0] for z, _ in parts]) if parts else np.zeros(0)

    def n_data(self) -> int:
        """Number of residuals."""
        return sum(len(t.values()) for t in self.features) + sum(t.signal.size for t in self.traces)

    def log_likelihood(self, theta) -> np.ndarray:
        """Gaussian log-likelihood of all targets for natural values (m, ndim); shape (m,).

        Evenly spaced traces (every recording's) take the fast path of
        :meth:`_uniform_trace_log_likelihood`; the result equals that of the whitened residuals
        of :meth:`_standardised` to about 1e-13 relative.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        total = np.zeros(theta.shape[0])
        uniform = [i for i, step in enumerate(self._index["steps"]) if step is not None]
        full = self.full_parameters(theta) if self.features or uniform else None
        if len(uniform) < len(self.traces):
            for z, log_sigma in self._standardised(theta, skip_traces=uniform, skip_features=True):
                total += -0.5 * np.sum(z * z, axis=1) - log_sigma - 0.5 * z.shape[1] * _LOG_2PI
        if self.features:
            total += self._features_log_likelihood(full, theta.shape[0])
        for index in uniform:
            total += self._uniform_trace_log_likelihood(full, index, theta.shape[0])
        return total

    def _features_log_likelihood(self, full, m=None) -> np.ndarray:
        """The log-likelihood of the features targets, shape (m,): the terms of
        :meth:`_standardised`, added column by column instead of stacked."""
        m = _ensemble_size(full) if m is None else m
        total = np.zeros(m)
        if HETEROGENEITY in full:  # a parameter-dependent sd: the terms of _standardised
            for (values, spreads, _), predicted in zip(self._index["features"],
                                                        self.features_per_target(full)):
                mean = np.stack([per_set(predicted[name], m)
                                 for name in ("t_c", "t_half", "f_peak")[:len(values)]], axis=1)
                sd = self._features_sd(full, spreads, mean)
                z = (mean - values) / sd
                total += (-0.5 * np.sum(z * z, axis=1) - np.sum(np.log(sd), axis=1)
                          - 0.5 * len(values) * _LOG_2PI)
            return total
        for (values, spreads, log_sigma), predicted in zip(self._index["features"],
                                                           self.features_per_target(full)):
            columns = {name: per_set(predicted[name], m)
                       for name in ("t_c", "t_half", "f_peak")[:len(values)]}
            add_features_target(total, columns, values, spreads, log_sigma,
                                0.5 * len(values) * _LOG_2PI)  # compiled, the same sums
        return total

    def _features_mean(self, full, index: int, m: int) -> np.ndarray:
        """The predicted t_c, t_half[, f_peak] of features target ``index``, shape (m, k)."""
        predicted = self.features_per_target(full)[index]
        count = len(self._index["features"][index][0])
        return np.stack([per_set(predicted[name], m)
                         for name in ("t_c", "t_half", "f_peak")[:count]], axis=1)

    def _features_sd(self, full, spreads, mean):
        """The sd of a features target's values, shape (m, k), with between-study heterogeneity
        (:func:`twitchfit.fit.heterogeneity.total_spreads`); None where it is not declared (the
        spreads themselves)."""
        if HETEROGENEITY not in full:
            return None
        return total_spreads(spreads, mean, full[HETEROGENEITY])

    def _uniform_trace_log_likelihood(self, full, index: int, m: int) -> np.ndarray:
        """The log-likelihood of the evenly spaced trace ``index``, shape (m,).

        The model's shape comes from
        :meth:`~twitchfit.model.base.TwitchModel.shape_matrix_uniform` (for the cascade, the
        exact solution advanced by its transition matrix, :mod:`twitchfit.model.uniform_grid`)
        into a buffer kept between calls; residuals, whitening and their sum of squares are one
        compiled pass (:mod:`twitchfit.fit.trace_likelihood`).
        """
        trace, process = self.traces[index], self._index["ar"][index]
        n = trace.signal.size
        onset = per_set(full["onset"], m)
        gain = self.model.gain(full, trace.kind) * full["scale"]
        sigma, phi = self.trace_noise(full, trace, m=m)
        baseline = full["baseline"]
        log_sigma = n * np.log(sigma)
        if trace.noise == "ar1":
            log_sigma = log_sigma - 0.5 * np.log1p(-phi * phi)
        elif process is not None:
            log_sigma = log_sigma + process.log_determinant_term(n)
        squares = None
        if process is None and not trace.is_train:  # the shape is never stored (cascade)
            squares = self.model.sum_of_squares_uniform(
                trace.time_ms, self._index["steps"][index], full, onset, per_set(gain, m),
                per_set(baseline, m), np.ascontiguousarray(trace.signal, dtype=np.float64),
                phi=per_set(phi, m) if trace.noise == "ar1" else None, signal=trace.kind)
        if squares is None:
            squares = self._stored_shape_sum_of_squares(full, index, m, onset, gain, baseline,
                                                        phi)
        return -0.5 * squares / (sigma * sigma) - log_sigma - 0.5 * n * _LOG_2PI

    def _stored_shape_sum_of_squares(self, full, index, m, onset, gain, baseline, phi):
        """The whitened sums of squares of trace ``index`` from its shape stored in a buffer
        kept between calls (:func:`twitchfit.fit.trace_likelihood.whitened_sum_of_squares`)."""
        trace, process = self.traces[index], self._index["ar"][index]
        n = trace.signal.size
        buffer = self._index["buffers"].get(index)
        if buffer is None or buffer.size < n * m:
            buffer = self._index["buffers"][index] = np.empty(n * m)
        if trace.is_train:
            shape = self.model.train_matrix(trace.time_ms, full, onset, trace.stimuli,
                                            signal=trace.kind)
        else:
            shape = self.model.shape_matrix_uniform(trace.time_ms, self._index["steps"][index],
                                                    full, onset, signal=trace.kind,
                                                    out=buffer[:n * m].reshape(n, m))
        if process is not None:
            return whitened_sum_of_squares(shape, gain, baseline, trace.signal, process=process)
        if trace.noise == "ar1":
            return whitened_sum_of_squares(shape, gain, baseline, trace.signal, phi=phi)
        return whitened_sum_of_squares(shape, gain, baseline, trace.signal)

    def log_posterior(self, u) -> np.ndarray:
        """Log posterior in fitting coordinates ``u`` (m, ndim), for emcee with ``vectorize=True``.

        Includes the log-Jacobian of the log transform, so the prior is the one stated on the
        natural values. Returns -inf outside bounds and constraints without evaluating the model
        there.
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        compiled = self._index["ensemble_prior"]
        if compiled is not None:  # one compiled pass (fit/ensemble_prior.py), the same numbers
            theta, out, jacobian = compiled.evaluate(u)
        else:
            theta = self.to_natural(u)
            out = self.log_prior(theta)
            jacobian = np.sum(u[:, self._index["log_mask"]], axis=1)
        good = np.isfinite(out)
        if good.all():  # the same sums, without copying the ensemble
            out += jacobian + self.log_likelihood(theta)
        elif good.any():
            out[good] += jacobian[good] + self.log_likelihood(theta[good])
        out[~np.isfinite(out)] = -np.inf
        return out

    def compiled_log_posterior(self) -> CompiledPosterior | None:
        """The compiled form of :meth:`log_posterior`
        (:class:`twitchfit.fit.compiled_posterior.CompiledPosterior`), or None where there is
        none; built on the first call and kept (least squares asks for it at every residual).

        It exists for a fit of a model with compiled kernels
        (:attr:`~twitchfit.model.base.TwitchModel.compiled_shape`: the biomimetic cascade) to
        features targets and at most one evenly spaced single-twitch force trace with white or
        AR(1) noise (no heterogeneity, no conditions of their own), with a compiled prior, whose
        rates are varied within positive finite bounds or fixed, and whose gain and other
        quantities (:data:`~twitchfit.fit.compiled_posterior.NUISANCES`) are varied or fixed
        (not computed from varied parameters, as the cascade's amplitude is from a varied
        k1_star).
        """
        if "compiled" not in self._index:
            self._index["compiled"] = self._build_compiled_log_posterior()
        return self._index["compiled"]

    def _build_compiled_log_posterior(self) -> CompiledPosterior | None:
        """:meth:`compiled_log_posterior`, built from the problem's tables."""
        uniform = [step is not None for step in self._index["steps"]]
        rates, gain = self.model.compiled_shape, self.model.compiled_gain
        if (type(self) is not Problem or not rates or not (self.features or self.traces)
                or len(self.traces) > 1 or not all(uniform)
                or HETEROGENEITY in self._index["declared"]
                or self._index["ensemble_prior"] is None):
            return None
        trace = self.traces[0] if self.traces else None
        if trace is not None and (trace.kind != "force" or trace.is_train
                                  or trace.noise not in ("white", "ar1")):
            return None
        column = self._index["column"]
        full = self.full_parameters(self._index["initial"][None, :])
        stated_sd = trace is not None and trace.noise_sd is not None
        if stated_sd:
            full["noise_sd"] = float(trace.noise_sd)
        used = {*rates, gain, "onset", "scale"}
        if trace is not None:
            used |= {"baseline", "noise_sd"} | ({"noise_ar1"} if trace.noise == "ar1" else set())
        sources, fixed = [], []
        for name in (*rates, gain, *NUISANCES):
            j = None if (name == "noise_sd" and stated_sd) else column.get(name)
            if j is not None:
                if name in rates and not (self._index["lower"][j] > 0.0
                                          and np.isfinite(self._index["upper"][j])):
                    return None
                sources.append(j)
                fixed.append(0.0)
            elif name not in used:
                sources.append(-1)
                fixed.append(0.0)
            elif full.get(name) is not None and np.ndim(full[name]) == 0:
                sources.append(-1)
                fixed.append(float(full[name]))
            else:  # computed from varied parameters (the amplitude from a varied k1_star)
                return None
        values = np.zeros((len(self.features), 3))
        spreads = np.ones((len(self.features), 3))
        counts, log_sigmas, constants = [], [], []
        for row, (target_values, target_spreads, log_sigma) in enumerate(self._index["features"]):
            count = len(target_values)
            values[row, :count] = target_values
            spreads[row, :count] = target_spreads
            counts.append(count)
            log_sigmas.append(log_sigma)
            constants.append(0.5 * count * _LOG_2PI)
        prior = self._index["ensemble_prior"]
        if trace is None:
            time, step, data, noise, constant = None, 1.0, None, NO_TRACE, 0.0
        else:
            time = np.ascontiguousarray(trace.time_ms, dtype=np.float64)
            step = float(self._index["steps"][0])
            data = np.ascontiguousarray(trace.signal, dtype=np.float64)
            noise = AR1 if trace.noise == "ar1" else WHITE
            constant = 0.5 * trace.signal.size * _LOG_2PI
        return CompiledPosterior(prior.table, prior.order, np.array(sources, dtype=np.int64),
                                 np.array(fixed), values, spreads,
                                 np.array(counts, dtype=np.int64).reshape(-1),
                                 np.array(log_sigmas, dtype=float).reshape(-1),
                                 np.array(constants, dtype=float).reshape(-1), time, step, data,
                                 noise, constant)

    # -- derived quantities ----------------------------------------------------------------------
    def derived(self, theta) -> dict[str, np.ndarray]:
        """Derived quantities per parameter set (natural values, (m, ndim)): features and mechanics.

        Every entry is an array of shape (m,), also where it depends only on fixed parameters.
        """
        full = self.full_parameters(theta)
        m = np.atleast_2d(theta).shape[0]
        out = self.predicted_features(full)
        out.update(self.model.derived(full, self.mechanics))
        return {name: np.broadcast_to(np.asarray(values, dtype=float), (m,)).copy()
                for name, values in out.items()}

    # -- pointwise likelihood and predictions ------------------------------------------------------
    def _target_keys(self) -> list[str]:
        """One key per target, in the order of :meth:`_standardised`: the label, made unique."""
        keys = []
        for index, target in enumerate((*self.features, *self.traces)):
            keys.append(target.label if target.label not in keys else f"{target.label}#{index}")
        return keys

    def pointwise_log_likelihood(self, theta) -> dict[str, np.ndarray]:
        """The Gaussian log-likelihood of every data point, for natural values (m, ndim).

        Returns
        -------
        dict of str to ndarray, each shape (m, n_k)
            Per target (keyed by its label: features targets first, then traces): the log density of
            each of its ``n_k`` data points (a features target's t_c, t_half[, f_peak]; a trace's
            samples). They sum to :meth:`log_likelihood`. For an AR(1) trace these are the
            conditional densities: the first sample's stationary density, then each sample's given
            the one before (:func:`twitchfit.fit.noise.ar1_pointwise_log_likelihood`); for an
            AR(p) trace each sample's given all before it
            (:meth:`twitchfit.fit.autoregressive.ARProcess.pointwise_log_likelihood`).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        n_features = len(self.features)
        out = {}
        parts = self._standardised(theta, uniform=True)
        full = None
        for index, (key, (z, log_sigma)) in enumerate(zip(self._target_keys(), parts)):
            trace = self.traces[index - n_features] if index >= n_features else None
            if trace is not None and trace.noise in ("ar1", "ar"):
                full = self.full_parameters(theta) if full is None else full
                sigma, phi = self.trace_noise(full, trace)
                step = self._index["steps"][index - n_features]
                residuals = trace.signal - self.predicted_trace(full, trace, step)
                process = self._index["ar"][index - n_features]
                out[key] = (process.pointwise_log_likelihood(residuals, sigma)
                            if process is not None
                            else ar1_pointwise_log_likelihood(residuals, sigma, phi))
                continue
            if index < n_features and HETEROGENEITY in self._index["declared"]:
                full = self.full_parameters(theta) if full is None else full
                sd = self._features_sd(full, self._index["features"][index][1],
                                       self._features_mean(full, index, theta.shape[0]))
                log_sigma_points = np.log(sd)
            elif index < n_features:
                log_sigma_points = np.log(self._index["features"][index][1])[None, :]
            else:
                log_sigma_points = (log_sigma / z.shape[1])[:, None]
            out[key] = -0.5 * z * z - log_sigma_points - 0.5 * _LOG_2PI
        return out

    def predictions(self, theta) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The model's prediction of every data point and the noise sd around it (natural values
        (m, ndim)).

        Returns
        -------
        dict of str to (ndarray, ndarray), each shape (m, n_k)
            Keyed like :meth:`pointwise_log_likelihood`: the predicted values (features: t_c and
            t_half in ms, f_peak in signal units; traces: the signal) and the standard deviation of
            the likelihood's Gaussian noise at each point (the target's spreads, or the trace's
            noise sd; for an AR(1) or AR(p) trace the innovation sd, so draw its noise with
            :meth:`simulate` rather than independently).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        full = self.full_parameters(theta)
        m = theta.shape[0]
        keys = iter(self._target_keys())
        out = {}
        if self.features:
            for target, predicted in zip(self.features, self.features_per_target(full)):
                names = ["t_c", "t_half"] + (["f_peak"] if target.f_peak is not None else [])
                mean = np.stack([np.broadcast_to(predicted[name], (m,)) for name in names], axis=1)
                sd = self._features_sd(full, target.spreads(), mean)
                out[next(keys)] = (mean, np.broadcast_to(target.spreads(), mean.shape)
                                   if sd is None else sd)
        for trace in self.traces:
            mean = self.predicted_trace(full, trace)
            sigma = (np.full(m, trace.noise_sd) if trace.noise_sd is not None
                     else np.broadcast_to(full["noise_sd"], (m,)))
            out[next(keys)] = (mean, np.broadcast_to(sigma[:, None], mean.shape))
        return out

    def simulate(self, theta, rng) -> dict[str, np.ndarray]:
        """Data sets simulated from the likelihood at each parameter set (natural values (m, ndim)).

        Parameters
        ----------
        theta : array_like, shape (m, ndim)
        rng : numpy.random.Generator
            One ``standard_normal`` array of shape (m, n_k) is drawn per target, in the order of
            :meth:`predictions`.

        Returns
        -------
        dict of str to ndarray, each shape (m, n_k)
            Keyed like :meth:`predictions`: the prediction plus noise of the target's model
            (independent Gaussian; for an AR(1) trace stationary AR(1) noise,
            :func:`twitchfit.fit.noise.simulate_ar1`; for an AR(p) trace stationary AR(p) noise,
            :meth:`twitchfit.fit.autoregressive.ARProcess.simulate`).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        n_features = len(self.features)
        full = None
        out = {}
        for index, (key, (mean, sd)) in enumerate(self.predictions(theta).items()):
            draws = rng.standard_normal(mean.shape)
            trace = self.traces[index - n_features] if index >= n_features else None
            if trace is not None and trace.noise == "ar":
                out[key] = mean + self._index["ar"][index - n_features].simulate(draws, sd[:, 0])
            elif trace is not None and trace.noise == "ar1":
                full = self.full_parameters(theta) if full is None else full
                out[key] = mean + simulate_ar1(draws, sd[:, 0], self.trace_noise(full, trace)[1])
            else:
                out[key] = mean + sd * draws
        return out


def _ensemble_size(full) -> int:
    """Number of parameter sets in a ``full_parameters`` dict (the length of its array entries)."""
    for value in full.values():
        if np.ndim(value):
            return int(np.shape(value)[0])
    return 1


def _within_prior(parameter: ParameterSpec) -> ParameterSpec:
    """The parameter with its bounds narrowed to its prior's support (unchanged if already
    inside)."""
    if parameter.prior is None or not parameter.vary:
        return parameter
    low, high = parameter.prior.support
    lower, upper = max(parameter.min, low), min(parameter.max, high)
    if (lower, upper) == (parameter.min, parameter.max):
        return parameter
    return replace(parameter, min=lower, max=upper)


#: Units of the twitch features (force in the trace's unit where one was fitted).
DERIVED_UNITS = dict(FEATURE_UNITS)
