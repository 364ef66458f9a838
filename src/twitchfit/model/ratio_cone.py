"""Reachability and time scaling for a model whose reachable (t_c, t_half) set is a cone of ratios.

Where scaling every time constant of a model by ``s`` scales its twitch times by ``s`` (the
nonlinear models with their calcium scale scaled too), the reachable set in the (t_c, t_half)
plane is the cone ``minimum <= t_half / t_c <= maximum``. The bounds are computed on a grid of
parameter sets (:func:`twitchfit.model.pulse_integration.ratio_range`), so they are the grid's
extremes, a slight under-estimate of the model's. A pair outside is projected on the nearer
boundary ray in units of the stated spreads (relative units where none are given). The same
scaling gives such a model a reference shape at any contraction time (:func:`time_scaled`).
"""
from __future__ import annotations

import math

from .base import Reachability


def cone_reachability(model, bounds, t_c, t_half, t_c_sd=None, t_half_sd=None) -> Reachability:
    """Whether ``(t_c, t_half)`` (ms, t_c from the model's start) lies in the ratio cone ``bounds``.

    Parameters
    ----------
    model : TwitchModel
        For the wording (its ``short_title``).
    bounds : (float, float)
        Smallest and largest reachable ``t_half / t_c``.
    t_c, t_half : float, ms
    t_c_sd, t_half_sd : float, optional, ms

    Returns
    -------
    Reachability
        ``distance_sd`` is in the stated spreads (inf when none are given and the pair lies
        outside).
    """
    low, high = bounds
    ratio = t_half / t_c
    if low <= ratio <= high:
        summary = {"feasible": True, "ratio": ratio, "minimum_ratio": low, "maximum_ratio": high,
                   "closest_t_c": t_c, "closest_t_half": t_half, "distance_sd": 0.0}
        return Reachability(True, summary, f"reachable by the {model.short_title} (t_1/2 / t_c = "
                            f"{ratio:.4g}, within {low:.4g} to {high:.4g})", 0.0)
    edge = low if ratio < low else high
    spread_c = t_c_sd if t_c_sd else t_c
    spread_h = t_half_sd if t_half_sd else t_half
    x = (t_c / spread_c ** 2 + edge * t_half / spread_h ** 2) / (1.0 / spread_c ** 2
                                                               + edge ** 2 / spread_h ** 2)
    distance = math.hypot((x - t_c) / spread_c, (edge * x - t_half) / spread_h)
    distance_sd = distance if (t_c_sd and t_half_sd) else math.inf
    summary = {"feasible": False, "ratio": ratio, "minimum_ratio": low, "maximum_ratio": high,
               "closest_t_c": x, "closest_t_half": edge * x,
               "distance_sd": distance_sd if math.isfinite(distance_sd) else None}
    side = "below" if ratio < low else "above"
    return Reachability(False, summary, f"t_1/2 / t_c = {ratio:.4g} lies {side} the "
                        f"{model.short_title}'s reachable {low:.4g} to {high:.4g}; the closest "
                        f"reachable twitch has t_c {x:.4g} ms, t_1/2 {edge * x:.4g} ms",
                        distance_sd)


def time_scaled(model, reference: dict, powers: dict, t_c: float, t_half=None) -> dict:
    """``reference`` (shape parameters) with its time scale stretched to ``t_c`` (ms).

    Scaling time by ``s`` maps a twitch of a cone model onto another of the same model when each
    parameter is multiplied by ``s ** powers[name]`` (-1 for a rate, 1 for a time constant or a
    calcium amount in ms, 0 for a dimensionless shape parameter); the twitch times are then ``s``
    times the reference's. With ``t_half`` too, ``s`` is the one factor that matches the product
    ``t_c t_half`` (the ratio is the shape's and cannot change).

    Parameters
    ----------
    model : TwitchModel
        For the reference's features (:meth:`~twitchfit.model.base.TwitchModel.shape_features`).
    reference : dict of str to float
    powers : dict of str to int
        The power of the time scale in each parameter of ``reference``.
    t_c : float, ms
    t_half : float, optional, ms

    Returns
    -------
    dict of str to float
    """
    features = model.shape_features(reference)
    scale = t_c / float(features["t_c"][0])
    if t_half is not None:
        scale = math.sqrt(scale * t_half / float(features["t_half"][0]))
    return {name: value * scale ** powers[name] for name, value in reference.items()}

