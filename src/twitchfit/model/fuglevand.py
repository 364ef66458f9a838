"""Fuglevand, Winter & Patla's (1993) motor-unit twitch ``F = P (t/T) exp(1 - t/T)``.

The standard twitch of motor-unit-pool simulations (a critically damped second-order system):
contraction time ``T`` (ms) and peak force ``P``. Closed form: ``t_c = T``, ``f_peak = P`` (the
shape peaks at 1), ``impulse = e P T`` (``e T`` per unit gain), ``t_half = u(1) T`` with ``u(1) =
1.6783`` (:func:`.gamma_shape.half_relaxation_ratio`: it is ``t^1 exp(-t / T)``). So it reaches one
ratio ``t_half / t_c`` only: a ray in the (t_c, t_half) plane (:mod:`.cone`). Mathematics only.
"""
from __future__ import annotations

import math

import numpy as np

from .base import ParameterInfo, TwitchModel
from .cone import ratio_reachability
from .gamma_shape import half_relaxation_ratio

#: ``t_half / t_c`` of every Fuglevand twitch, 1.67835.
RATIO = half_relaxation_ratio(1.0)


class Fuglevand(TwitchModel):
    """``F = peak_force (t / contraction_time) exp(1 - t / contraction_time)``."""

    name = "fuglevand"
    title = ("the motor-unit twitch of Fuglevand, Winter & Patla (1993), F = P (t/T) "
             "exp(1 - t/T), a critically damped second-order system")
    short_title = "Fuglevand twitch"
    equations = "F(t) = peak_force (t / T) exp(1 \u2212 t / T), T = contraction_time, ms"
    parameters = (
        ParameterInfo("contraction_time", "ms", "time from the start of the twitch to its peak"),
        ParameterInfo("peak_force", "force units", "peak force"),
    )
    symmetric = {"force": frozenset()}
    boundary_description = f"t_1/2 = {RATIO:.4f} t_c exactly"

    def gain(self, values: dict, signal: str = "force"):
        return values["peak_force"]

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        onset = np.atleast_1d(np.asarray(onset, dtype=float))
        period = np.broadcast_to(np.asarray(values["contraction_time"], float), onset.shape)
        x = np.clip(np.asarray(time, float)[None, :] - onset[:, None], 0.0, None) / period[:, None]
        return x * np.exp(1.0 - x)

    def shape_features(self, values: dict) -> dict:
        period = np.atleast_1d(np.asarray(values["contraction_time"], dtype=float))
        return {"t_c": period, "t_half": RATIO * period, "f_peak": np.ones_like(period),
                "impulse": math.e * period}

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None):
        """Reachable only on the ray ``t_half = RATIO t_c``."""
        return ratio_reachability(t_c, t_half, RATIO, RATIO, t_c_sd, t_half_sd,
                                  model_words="the Fuglevand twitch",
                                  boundary_words="its only ratio")

    def reachable_boundary(self):
        return (RATIO, RATIO)

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The contraction time that matches both times as well as it can (their geometric
        mean fit), ms."""
        if t_half is None:
            return {"contraction_time": t_c}
        return {"contraction_time": math.sqrt(t_c * t_half / RATIO)}

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        return {"peak_force": f_peak}
