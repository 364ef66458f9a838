"""A linear chain of n first-order stages (n = 2 to 8) as :class:`TwitchModel` s ``chain_<n>``.

``x_1' = -k_1 x_1, x_1(0) = 1; x_i' = x_(i-1) - k_i x_i``; the force is ``amplitude x_n``. The
paper's cascade is the chain of three (``amplitude = p0 k1* k2*``), and the force is ``amplitude
t^(n-1) e[-k_1 t, ..., -k_n t]``, a divided difference of exp (:mod:`.divided_differences`),
exact at equal and nearly equal rates and symmetric in the rates: a spec imposes their order
(``rate_1 >= rate_2 >= ...``). Its length is in its name (``model = "chain_4"``): a spec declares
exactly ``rate_1`` to ``rate_n``.

Features. The force is the density of a sum of n exponential waiting times, log-concave and
unimodal; ``t_c`` is the single root of ``log x_(n-1) - log x_n - log k_n`` (``F'/F``, decreasing)
and ``t_c + t_half`` the single root after the peak of ``log F - log(F_peak / 2)`` (concave
decreasing), both by safeguarded Newton (:mod:`.roots`); ``impulse = amplitude / prod k_i``.
Reachable ratios: ``t_half / t_c >= `` the ratio of ``t^(n-1) exp(-k t)`` (all rates equal,
:mod:`.gamma_shape`; 1.0780 for n = 3, as the cascade), unbounded above; the minimum at equal rates
is checked by sampling in ``tests/test_linear_models.py``.

On an even grid the state advances by the chain's exact transition matrix (entries
``h^(i-j) e[-k_j h .. -k_i h]``), re-anchored on the closed form every
:data:`ANCHOR_EVERY` samples, as for the cascade (:mod:`.uniform_grid`).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .base import ModelDefinitionError, ParameterInfo, TwitchModel
from .cone import ratio_reachability
from .divided_differences import MAX_POINTS, chain_stage, log_chain_stage, workspace
from .gamma_shape import half_relaxation_ratio
from .roots import MAX_ITERATIONS, newton_step

#: Shortest and longest chain.
LENGTHS = range(2, MAX_POINTS + 1)
_LN2 = math.log(2.0)
#: Samples between re-anchorings on the closed form: an 8-stage state sums up to 36 products a
#: step, so a quarter of the cascade's interval keeps the recurrence within 1e-12 of the closed
#: form.
ANCHOR_EVERY = 128


@numba.njit(cache=True)
def _shape_kernel(time, rates, onset, out):
    n = rates.shape[1]
    work = workspace()
    for m in range(rates.shape[0]):
        for i in range(time.shape[0]):
            out[m, i] = chain_stage(rates[m], n, time[i] - onset[m], work)


@numba.njit(cache=True)
def _peak_function(t, rates, n, work):
    """``log x_(n-1) - log x_n - log k_n`` (F'/F = 0 at the peak) and its derivative in t, from
    the logarithms of the states (no underflow far out on the tail)."""
    log_last = log_chain_stage(rates, n, t, work)
    log_before = log_chain_stage(rates, n - 1, t, work)
    value = log_before - log_last - math.log(rates[n - 1])
    slope_last = math.exp(log_before - log_last) - rates[n - 1]
    if n > 2:
        slope_before = math.exp(log_chain_stage(rates, n - 2, t, work) - log_before) - rates[n - 2]
    else:
        slope_before = -rates[0]
    return value, slope_before - slope_last


@numba.njit(cache=True)
def _half_function(t, rates, n, log_half_peak, work):
    """``log F(t) - log(F_peak / 2)`` and its derivative."""
    log_last = log_chain_stage(rates, n, t, work)
    return (log_last - log_half_peak,
            math.exp(log_chain_stage(rates, n - 1, t, work) - log_last) - rates[n - 1])


@numba.njit(cache=True)
def _features_kernel(rates, t_c, t_half, f_peak, impulse):
    n = rates.shape[1]
    work = workspace()
    for m in range(rates.shape[0]):
        k = rates[m]
        mean, slowest, product = 0.0, k[0], 1.0
        for i in range(n):
            mean += 1.0 / k[i]
            slowest = min(slowest, k[i])
            product *= k[i]
        # the peak: F'/F decreases through 0; bracket it, then Newton
        low, high = 1e-3 * mean, mean
        while _peak_function(low, k, n, work)[0] <= 0.0:
            low *= 0.5
        while _peak_function(high, k, n, work)[0] >= 0.0:
            high *= 2.0
        x = 0.5 * (low + high)
        for _ in range(MAX_ITERATIONS):
            value, slope = _peak_function(x, k, n, work)
            x, low, high, done = newton_step(x, value, slope, low, high)
            if done:
                break
        peak = x
        log_peak = log_chain_stage(k, n, peak, work)
        log_half_peak = log_peak - _LN2
        # the half point: log F falls no faster than the slowest rate, so not before ln 2 / slowest
        low = peak + _LN2 / slowest
        high = peak + 2.0 * _LN2 / slowest
        while _half_function(high, k, n, log_half_peak, work)[0] >= 0.0:
            high = peak + 2.0 * (high - peak)
        x = 0.5 * (low + high)
        for _ in range(MAX_ITERATIONS):
            value, slope = _half_function(x, k, n, log_half_peak, work)
            x, low, high, done = newton_step(x, value, slope, low, high)
            if done:
                break
        t_c[m] = peak
        t_half[m] = x - peak
        f_peak[m] = math.exp(log_peak)
        impulse[m] = 1.0 / product


@numba.njit(cache=True)
def _uniform_kernel(time, step, rates, onset, out):
    # out (n_time, walkers); state x (walkers, n) advanced by the lower-triangular transition
    # matrix, re-anchored on the closed form at the first sample after the onset and every
    # ANCHOR_EVERY samples after it.
    walkers, n = rates.shape
    work = workspace()
    transition = np.zeros((walkers, n, n))
    for m in range(walkers):
        for i in range(n):
            for j in range(i + 1):
                transition[m, i, j] = chain_stage(rates[m, j:i + 1], i - j + 1, step, work)
    state = np.zeros(n)
    for m in range(walkers):
        state[:] = 0.0
        since = -1
        for s in range(time.shape[0]):
            t = time[s] - onset[m]
            if t <= 0.0:
                out[s, m] = 0.0
                continue
            if since < 0 or since >= ANCHOR_EVERY:
                for i in range(n):
                    state[i] = chain_stage(rates[m], i + 1, t, work)
                since = 0
            else:
                for i in range(n - 1, -1, -1):
                    total = 0.0
                    for j in range(i + 1):
                        total += transition[m, i, j] * state[j]
                    state[i] = total
            since += 1
            out[s, m] = state[n - 1]


class Chain(TwitchModel):
    """A linear chain of ``length`` stages; subclasses :class:`Chain2` ... :class:`Chain8` fix
    the length."""

    length = 3
    signals = ("force",)
    mechanics = False
    boundary_description = "all rates equal"

    def __init__(self):
        n = self.length
        self.name = f"chain_{n}"
        self.short_title = f"linear chain of {n} stages"
        self.title = (f"a linear chain of {n} first-order stages (x_1 released at the stimulus, "
                      "each stage feeding the next; the paper's cascade is the chain of 3)")
        self.equations = (f"x1\u2032 = \u2212rate_1 x1, x1(0) = 1; xi\u2032 = x(i\u22121) \u2212 "
                          f"rate_i xi (i = 2..{n}); F = amplitude x{n}, time in ms")
        self.rate_names = tuple(f"rate_{i}" for i in range(1, n + 1))
        self.parameters = tuple(
            ParameterInfo(name, "1/ms", f"rate of stage {i} of {n} (release, transfer or decay)")
            for i, name in enumerate(self.rate_names, start=1)) + (
            ParameterInfo("amplitude", f"1/ms^{n - 1}",
                          "overall force scale (product of the stages' gains)"),)
        self.symmetric = {"force": frozenset(self.rate_names)}
        self.default_order = self.rate_names
        self.order_names = self.rate_names

    def check_declared(self, declared: dict, signals: set) -> None:
        for name in (*self.rate_names, "amplitude"):
            if name not in declared:
                raise ModelDefinitionError(f"parameter {name} must be declared "
                                           f"([parameters.{name}]; a {self.name} has "
                                           f"{self.length} rates)", f"parameters.{name}")

    def rates(self, values: dict, walkers: int) -> np.ndarray:
        """The rates as a C-contiguous array (walkers, n), 1/ms."""
        return np.ascontiguousarray(np.stack(
            [np.broadcast_to(np.asarray(values[name], dtype=float), (walkers,))
             for name in self.rate_names], axis=1))

    def gain(self, values: dict, signal: str = "force"):
        return values["amplitude"]

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        onset = np.ascontiguousarray(np.atleast_1d(onset), dtype=float)
        time = np.ascontiguousarray(time, dtype=float)
        out = np.empty((onset.shape[0], time.shape[0]))
        _shape_kernel(time, self.rates(values, onset.shape[0]), onset, out)
        return out

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        """The exact solution advanced by the chain's transition matrix (module docstring)."""
        onset = np.ascontiguousarray(np.atleast_1d(onset), dtype=float)
        time = np.ascontiguousarray(time, dtype=float)
        if out is None:
            out = np.empty((time.shape[0], onset.shape[0]))
        _uniform_kernel(time, float(step), self.rates(values, onset.shape[0]), onset, out)
        return out.T

    def shape_features(self, values: dict) -> dict:
        walkers = max([np.size(values[name]) for name in self.rate_names])
        rates = self.rates(values, walkers)
        out = {name: np.empty(walkers) for name in ("t_c", "t_half", "f_peak", "impulse")}
        _features_kernel(rates, out["t_c"], out["t_half"], out["f_peak"], out["impulse"])
        return out

    def minimum_ratio(self) -> float:
        """Smallest ``t_half / t_c``: all rates equal, ``t^(n-1) exp(-k t)``."""
        return half_relaxation_ratio(self.length - 1.0)

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None):
        """Reachable exactly when ``t_half / t_c >=`` :meth:`minimum_ratio`."""
        return ratio_reachability(t_c, t_half, self.minimum_ratio(), None, t_c_sd, t_half_sd,
                                  model_words=f"the {self.short_title}",
                                  boundary_words="all rates equal")

    def reachable_boundary(self):
        return (self.minimum_ratio(), None)

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """Equal rates ``(n - 1) / t_c`` (the chain's peak at ``t_c``), 1/ms, spread apart to
        reach ``t_half`` where it is above the equal-rate ratio: one rate slowed by the factor
        that matches it (found by bisection on the exact features)."""
        n = self.length
        equal = (n - 1.0) / t_c
        values = {name: equal for name in self.rate_names}
        if t_half is None or t_half / t_c <= self.minimum_ratio() * (1 + 1e-9):
            return values
        from scipy.optimize import brentq

        def ratio_for(spread):
            trial = {name: equal for name in self.rate_names}
            trial[self.rate_names[-1]] = equal / spread
            shape = self.shape_features(trial)
            return float(shape["t_half"][0] / shape["t_c"][0])

        target = t_half / t_c
        high = 2.0
        while ratio_for(high) < target and high < 1e6:
            high *= 2.0
        spread = brentq(lambda s: ratio_for(s) - target, 1.0, high, xtol=1e-10)
        values[self.rate_names[-1]] = equal / spread
        scale = float(self.shape_features(values)["t_c"][0]) / t_c
        return {name: value * scale for name, value in values.items()}

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """The amplitude whose twitch with these rates peaks at ``f_peak``."""
        return {"amplitude": f_peak / float(self.shape_features(values)["f_peak"][0])}


def _length_class(n):
    return type(f"Chain{n}", (Chain,), {"length": n, "__doc__": f"A linear chain of {n} stages."})


Chain2, Chain3, Chain4, Chain5, Chain6, Chain7, Chain8 = (_length_class(n) for n in LENGTHS)
