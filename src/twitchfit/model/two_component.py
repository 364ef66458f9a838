"""A fast and a slow twitch summed (mixed fibre types) as a :class:`TwitchModel`.

``F = amplitude_fast F3(k1, k2, k3_fast) + amplitude_slow F3(k1, k2, k3_slow)``, with ``F3`` the
biomimetic cascade's unit force ``t^2 e[-k1 t, -k2 t, -k3 t]`` (:mod:`.closed_form`).

**Shared calcium stage.** Both components share the release (k1) and removal (k2) of calcium and
differ in their force relaxation rate: one stimulus releases calcium in every fibre, and the
fibre types' twitches differ most in how fast force relaxes (their cross-bridge and myosin
isoforms). Separate calcium stages would add two rates that twitch times or one force trace cannot
tell apart from the shared ones, and would leave a 3! x 3! x 2 permutation symmetry that no single
order constraint removes; shared, the force is symmetric only in (k1, k2) and in swapping the
components with their amplitudes (label switching), and the one order ``k1 >= k2 >= k3_fast >=
k3_slow`` (the paper's, extended: fast before slow) removes both.

Features. The sum of two unimodal twitches can have two peaks: the global peak is bracketed on a
log-spaced scan of :data:`SCAN_POINTS` times and refined by safeguarded Newton on ``F'`` (with
``F''`` from the cascade's states); the half point is the first crossing of ``F_peak / 2`` after it
on the same scan, refined likewise. ``impulse = sum amplitude_i / (k1 k2 k3_i)``. Reachable ratios:
those of the cascade (``>= 1.07796``, either amplitude -> 0); a mixture is broader than its
components, so not below; checked by sampling in ``tests/test_linear_models.py``. Mathematics
only.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .base import ModelDefinitionError, ParameterInfo, TwitchModel
from .closed_form import shape_matrix as cascade_shape_matrix
from .closed_form import state_at
from .cone import ratio_reachability
from .feasibility import MINIMUM_RATIO
from .roots import MAX_ITERATIONS, newton_step
from .uniform_grid import shape_matrix_uniform as cascade_shape_matrix_uniform

#: Points of the scan that brackets the global peak and the half point.
SCAN_POINTS = 96
RATES = ("k1", "k2", "k3_fast", "k3_slow")


@numba.njit(cache=True, inline="always")
def _derivatives(t, k1, k2, k3_fast, k3_slow, weight):
    """``F, F', F''`` of ``(1 - weight) F3(k3_fast) + weight F3(k3_slow)`` at ``t > 0``."""
    p, c, fast = state_at(t, k1, 1.0, k2, 1.0, k3_fast, 1.0)
    slow = state_at(t, k1, 1.0, k2, 1.0, k3_slow, 1.0)[2]
    calcium_slope = p - k2 * c
    fast_slope = c - k3_fast * fast
    slow_slope = c - k3_slow * slow
    value = (1.0 - weight) * fast + weight * slow
    slope = (1.0 - weight) * fast_slope + weight * slow_slope
    curvature = ((1.0 - weight) * (calcium_slope - k3_fast * fast_slope)
                 + weight * (calcium_slope - k3_slow * slow_slope))
    return value, slope, curvature


@numba.njit(cache=True)
def _features_kernel(k1, k2, k3_fast, k3_slow, weight, t_c, t_half, f_peak):
    times = np.empty(SCAN_POINTS)
    values = np.empty(SCAN_POINTS)
    for m in range(k1.shape[0]):
        a, b, f, s, w = k1[m], k2[m], k3_fast[m], k3_slow[m], weight[m]
        fastest = max(max(a, b), max(f, s))
        slowest = min(min(a, b), min(f, s))
        start, stop = 0.05 / fastest, 40.0 / slowest
        ratio = (stop / start) ** (1.0 / (SCAN_POINTS - 1))
        best = 0
        for i in range(SCAN_POINTS):
            times[i] = start * ratio ** i
            values[i] = _derivatives(times[i], a, b, f, s, w)[0]
            if values[i] > values[best]:
                best = i
        low = times[max(best - 1, 0)] if best > 0 else 0.5 * start
        high = times[min(best + 1, SCAN_POINTS - 1)]
        x = times[best]
        for _ in range(MAX_ITERATIONS):
            _, slope, curvature = _derivatives(x, a, b, f, s, w)
            x, low, high, done = newton_step(x, slope, curvature, low, high)
            if done:
                break
        peak = x
        height = _derivatives(peak, a, b, f, s, w)[0]
        half = 0.5 * height
        j = best + 1
        while j < SCAN_POINTS - 1 and values[j] >= half:
            j += 1
        low, high = max(peak, times[j - 1]), times[j]
        if values[j - 1] < half:
            low = peak
        x = 0.5 * (low + high)
        for _ in range(MAX_ITERATIONS):
            value, slope, _ = _derivatives(x, a, b, f, s, w)
            x, low, high, done = newton_step(x, value - half, slope, low, high)
            if done:
                break
        t_c[m] = peak
        t_half[m] = x - peak
        f_peak[m] = height


class TwoComponent(TwitchModel):
    """A fast and a slow biomimetic twitch with a shared calcium stage, summed."""

    name = "two_component"
    title = ("a fast and a slow twitch summed (mixed fibre types): two biomimetic cascades with "
             "a shared calcium stage and their own force relaxation rates and amplitudes")
    short_title = "two-component twitch"
    equations = ("F = amplitude_fast F3(k1, k2, k3_fast) + amplitude_slow F3(k1, k2, k3_slow), "
                 "F3(k1, k2, k3) = t\u00b2 e[\u2212k1 t, \u2212k2 t, \u2212k3 t] (the cascade's "
                 "unit force), time in ms")
    parameters = (
        ParameterInfo("k1", "1/ms", "decay rate of the shared SR calcium permeability"),
        ParameterInfo("k2", "1/ms", "shared calcium removal rate"),
        ParameterInfo("k3_fast", "1/ms", "force relaxation rate of the fast component"),
        ParameterInfo("k3_slow", "1/ms", "force relaxation rate of the slow component"),
        ParameterInfo("amplitude_fast", "1/ms^2", "force scale of the fast component"),
        ParameterInfo("amplitude_slow", "1/ms^2", "force scale of the slow component"),
    )
    symmetric = {"force": frozenset({"k1", "k2"})}
    default_order = RATES
    order_names = RATES
    boundary_description = "one component, equal rates"

    def check_declared(self, declared: dict, signals: set) -> None:
        for info in self.parameters:
            if info.name not in declared:
                raise ModelDefinitionError(f"parameter {info.name} must be declared "
                                           f"([parameters.{info.name}])",
                                           f"parameters.{info.name}")

    def gain(self, values: dict, signal: str = "force"):
        return values["amplitude_fast"] + values["amplitude_slow"]

    def _arrays(self, values, walkers):
        arrays = [np.ascontiguousarray(np.broadcast_to(np.asarray(values[name], float),
                                                       (walkers,))) for name in RATES]
        fast, slow = (np.broadcast_to(np.asarray(values[name], float), (walkers,))
                      for name in ("amplitude_fast", "amplitude_slow"))
        return arrays, np.ascontiguousarray(slow / (fast + slow))

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        onset = np.atleast_1d(np.asarray(onset, dtype=float))
        (k1, k2, fast, slow), weight = self._arrays(values, onset.shape[0])
        return ((1.0 - weight)[:, None] * cascade_shape_matrix(time, k1, k2, fast, onset)
                + weight[:, None] * cascade_shape_matrix(time, k1, k2, slow, onset))

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        """Each component by the cascade's transition-matrix recurrence (:mod:`.uniform_grid`)."""
        onset = np.atleast_1d(np.asarray(onset, dtype=float))
        (k1, k2, fast, slow), weight = self._arrays(values, onset.shape[0])
        return ((1.0 - weight)[:, None]
                * cascade_shape_matrix_uniform(time, step, k1, k2, fast, onset)
                + weight[:, None] * cascade_shape_matrix_uniform(time, step, k1, k2, slow, onset))

    def shape_features(self, values: dict) -> dict:
        walkers = max(np.size(values[name]) for name in (*RATES, "amplitude_fast",
                                                         "amplitude_slow"))
        (k1, k2, fast, slow), weight = self._arrays(values, walkers)
        out = {name: np.empty(walkers) for name in ("t_c", "t_half", "f_peak")}
        _features_kernel(k1, k2, fast, slow, weight, out["t_c"], out["t_half"], out["f_peak"])
        out["impulse"] = ((1.0 - weight) / (k1 * k2 * fast) + weight / (k1 * k2 * slow))
        return out

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None):
        """Reachable when ``t_half / t_c >= 1.07796``, as the cascade (module docstring)."""
        return ratio_reachability(t_c, t_half, MINIMUM_RATIO, None, t_c_sd, t_half_sd,
                                  model_words="the two-component twitch",
                                  boundary_words="one component with three equal rates")

    def reachable_boundary(self):
        return (MINIMUM_RATIO, None)

    reference_words = "the paper's rates with a slow component (k3 / 3, equal amplitudes) stretched"

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The paper's rates, its k3 as the fast component's and a slow component relaxing three
        times slower (equal amplitudes, :meth:`gain_for_peak`), all scaled by the one factor
        that gives ``t_c`` (or, with ``t_half``, the product ``t_c t_half``)."""
        from .parameters import PAPER_PARAMETERS

        paper = PAPER_PARAMETERS
        rates = {"k1": paper.k1, "k2": paper.k2, "k3_fast": paper.k3, "k3_slow": paper.k3 / 3.0}
        shape = self.shape_features({**{k: np.array([v]) for k, v in rates.items()},
                                     "amplitude_fast": 1.0, "amplitude_slow": 1.0})
        factor = float(shape["t_c"][0]) / t_c
        if t_half is not None:
            factor = math.sqrt(factor * float(shape["t_half"][0]) / t_half)
        return {name: value * factor for name, value in rates.items()}

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """Equal amplitudes whose sum peaks at ``f_peak``."""
        values = {**values, "amplitude_fast": 1.0, "amplitude_slow": 1.0}
        total = f_peak / float(self.shape_features(values)["f_peak"][0])
        return {"amplitude_fast": 0.5 * total, "amplitude_slow": 0.5 * total}
