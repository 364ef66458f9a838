"""Reachability of a twitch whose shape family is closed under time scaling: a cone of ratios.

For every linear model here (:mod:`.chain`, :mod:`.two_component`, :mod:`.raikova`,
:mod:`.fuglevand`), scaling all rates by ``s`` (or all times by ``1/s``) scales ``t_c`` and
``t_half`` together, so what a model reaches in the (t_c, t_half) plane is the set of pairs whose
ratio ``t_half / t_c`` lies in the model's ratio range ``[minimum, maximum]`` (either end may be
open). The closest reachable pair to an unreachable one lies on the nearer boundary ray: the
orthogonal projection in units of the reported spreads where they are given (as
:func:`twitchfit.model.feasibility.feasibility` does for the cascade), else the pair moved along
the hyperbola ``t_c t_half = const`` (both times off by the same factor). Pure arithmetic.
"""
from __future__ import annotations

import math

from .base import Reachability


def _closest_on_ray(t_c, t_half, ratio, t_c_sd, t_half_sd):
    """The point of the ray ``t_half = ratio t_c`` closest to the pair, and its distance in
    spreads (NaN without spreads)."""
    if t_c_sd is None or t_half_sd is None:
        factor = math.sqrt(ratio / (t_half / t_c))
        closest = t_c / factor
        return closest, ratio * closest, math.nan
    u, v = t_c / t_c_sd, t_half / t_half_sd
    slope = ratio * t_c_sd / t_half_sd
    s = (u + slope * v) / (1.0 + slope * slope)
    return s * t_c_sd, ratio * s * t_c_sd, math.hypot(u - s, v - slope * s)


def ratio_reachability(t_c, t_half, minimum, maximum, t_c_sd=None, t_half_sd=None, *,
                       model_words="the model", boundary_words="its boundary") -> Reachability:
    """Whether ``t_half / t_c`` lies in ``[minimum, maximum]``, and the closest pair that does.

    Parameters
    ----------
    t_c, t_half : float, ms
        Contraction time (from the model's start) and half-relaxation time, > 0.
    minimum, maximum : float or None
        The model's ratio range (None: open at that end).
    t_c_sd, t_half_sd : float, optional, ms
        Reported spreads (both or neither).
    model_words, boundary_words : str
        For the description: the model's name and what its boundary is (e.g. "equal rates").

    Returns
    -------
    Reachability
        Its summary has the keys of the cascade's (``feasible``, ``ratio``, ``minimum_ratio``,
        ``maximum_ratio``, ``ratio_shortfall``, ``closest_t_c``, ``closest_t_half``,
        ``distance_sd``; NaN as None).
    """
    ratio = t_half / t_c
    low = -math.inf if minimum is None else minimum
    high = math.inf if maximum is None else maximum
    # a range of one ratio (a single ray) is reached within rounding
    feasible = low * (1 - 1e-12) <= ratio <= high * (1 + 1e-12)
    if feasible:
        closest_c, closest_h, distance = t_c, t_half, 0.0
        shortfall = 0.0
        text = f"reachable by {model_words}: t_half/t_c = {ratio:.4g}"
    else:
        edge = low if ratio < low else high
        closest_c, closest_h, distance = _closest_on_ray(t_c, t_half, edge, t_c_sd, t_half_sd)
        shortfall = edge / ratio - 1.0
        side = "below its minimum" if ratio < low else "above its maximum"
        text = (f"not reachable by {model_words}: t_half/t_c = {ratio:.4g} is {side} "
                f"{edge:.4f} ({boundary_words}); closest reachable twitch t_c = "
                f"{closest_c:.4g} ms, t_half = {closest_h:.4g} ms")
        if math.isfinite(distance):
            text += f", {distance:.2f} reported spreads away"

    def plain(value):
        return None if value is None or not math.isfinite(value) else float(value)

    summary = {"feasible": bool(feasible), "ratio": ratio, "minimum_ratio": minimum,
               "maximum_ratio": maximum, "ratio_shortfall": shortfall,
               "closest_t_c": plain(closest_c), "closest_t_half": plain(closest_h),
               "distance_sd": plain(distance)}
    return Reachability(bool(feasible), summary, text,
                        distance if math.isfinite(distance) else (0.0 if feasible else math.inf))
