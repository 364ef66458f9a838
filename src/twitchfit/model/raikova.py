"""Raikova & Aladjov's (2002) motor-unit twitch ``F = p t^m exp(-k t)`` as a :class:`TwitchModel`.

A baseline of the motor-unit-pool literature: the power ``m`` (dimensionless) sets the shape, the
rate ``k`` (1/ms) the time scale. The force scale is the peak force ``peak_force = p (m / k)^m
exp(-m)`` rather than ``p`` itself (``p = peak_force (e k / m)^m``): ``p`` spans hundreds of
decades as m varies (the unit shape ``t^m exp(-k t)`` overflows for m ~ 100) and is strongly
correlated with m and k, while the peak force is what a trace determines. So ``F = peak_force
((t / t_c) exp(1 - t / t_c))^m`` with ``t_c = m / k``. Everything is closed form
(:mod:`.gamma_shape`): ``t_half = u(m) t_c`` with ``u`` the root of ``log1p(u) - u + log(2) / m =
0``, ``f_peak = 1`` per unit gain, ``impulse = Gamma(m + 1) exp(m) / (k m^m)``. The
ratio ``t_half / t_c = u(m)`` falls from infinity (m -> 0) to 0 (m -> infinity) and takes every
value once: every (t_c, t_half) pair is reachable, by exactly one (m, k)
(:meth:`Raikova.shape_for`); m = 1 is Fuglevand's twitch (:mod:`.fuglevand`), m = n - 1 a chain
of n equal stages.
Mathematics only.
"""
from __future__ import annotations

import numpy as np
from scipy.special import gammaln

from .base import ParameterInfo, Reachability, TwitchModel
from .gamma_shape import half_relaxation_ratio, power_for_ratio


class Raikova(TwitchModel):
    """``F = p t^power exp(-rate t)`` (Raikova & Aladjov 2002), scaled by its peak force."""

    name = "raikova"
    title = "the motor-unit twitch of Raikova & Aladjov (2002), F = p t^m exp(-k t)"
    short_title = "Raikova twitch"
    equations = ("F(t) = p t^power exp(\u2212rate t) = peak_force ((t / t_c) exp(1 \u2212 t / t_c))"
                 "^power, t_c = power / rate, time in ms")
    parameters = (
        ParameterInfo("power", "1", "power m of the rise (the shape: t_half / t_c falls as m "
                                    "grows)"),
        ParameterInfo("rate", "1/ms", "decay rate k (t_c = power / rate)"),
        ParameterInfo("peak_force", "force units",
                      "peak force (Raikova's p = peak_force (e rate / power)^power)"),
    )
    symmetric = {"force": frozenset()}
    boundary_description = "every ratio, one power m each"

    def gain(self, values: dict, signal: str = "force"):
        return values["peak_force"]

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        onset = np.atleast_1d(np.asarray(onset, dtype=float))
        power = np.broadcast_to(np.asarray(values["power"], dtype=float), onset.shape)[:, None]
        rate = np.broadcast_to(np.asarray(values["rate"], dtype=float), onset.shape)[:, None]
        s = np.asarray(time, dtype=float)[None, :] - onset[:, None]
        positive = s > 0.0
        x = np.where(positive, s, 1.0) * (rate / power)  # t / t_c
        return np.where(positive, np.exp(power * (np.log(x) + 1.0 - x)), 0.0)

    def shape_features(self, values: dict) -> dict:
        power, rate = np.broadcast_arrays(np.atleast_1d(np.asarray(values["power"], float)),
                                          np.atleast_1d(np.asarray(values["rate"], float)))
        t_c = power / rate
        return {"t_c": t_c, "t_half": np.atleast_1d(half_relaxation_ratio(power)) * t_c,
                "f_peak": np.ones_like(t_c),
                "impulse": np.exp(gammaln(power + 1.0) + power - power * np.log(power)) / rate}

    def shape_for(self, t_c: float, t_half: float) -> dict:
        """The one ``power`` and ``rate`` whose twitch has these times (ms)."""
        power = power_for_ratio(t_half / t_c)
        return {"power": power, "rate": power / t_c}

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None) -> Reachability:
        """Every pair is reachable; the summary gives the power m that reaches it."""
        shape = self.shape_for(t_c, t_half)
        summary = {"feasible": True, "ratio": t_half / t_c, "minimum_ratio": None,
                   "maximum_ratio": None, "ratio_shortfall": 0.0, "closest_t_c": t_c,
                   "closest_t_half": t_half, "distance_sd": 0.0, "power_needed": shape["power"]}
        return Reachability(True, summary, f"reachable by the Raikova twitch: t_half/t_c = "
                            f"{t_half / t_c:.4g} with power m = {shape['power']:.4g}", 0.0)

    def ratio_lines(self) -> dict:
        """The ratio of a few powers (m = 1 is Fuglevand's, 2 the cascade's equal-rate twitch)."""
        return {f"m = {power:g}": half_relaxation_ratio(power) for power in (0.5, 1, 2, 5, 20)}

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The twitch with these times; without ``t_half``, power 2 (the cascade's equal-rate
        shape)."""
        if t_half is None:
            return {"power": 2.0, "rate": 2.0 / t_c}
        return self.shape_for(t_c, t_half)

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        return {"peak_force": f_peak}
