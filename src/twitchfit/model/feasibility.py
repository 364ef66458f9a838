"""Which (t_c, t_half) pairs the linear three-stage cascade can produce, and how far off the others
are.

Derivation (tested in ``tests/test_feasibility.py``):

1. Scaling all three rates by ``s`` scales time by ``1/s``: the reachable set in the (t_c, t_half)
   plane is a cone, described completely by the ratio ``t_half / t_c``. (k1_star, k2_star and p0
   only scale force.)
2. The force shape is the density of a sum of three exponential waiting times (a hypoexponential
   density). Spreading the rates apart makes the shape more skewed (longer tail relative to the
   rise); the most symmetric twitch, and so the smallest ratio, is reached when all three rates are
   equal. Then ``F ~ t**2 exp(-k t)``: the peak is at ``tau = k t = 2`` and the half point on the
   decay at the root ``tau_h > 2`` of ``2 log(tau / 2) - (tau - 2) = -log 2``, so the minimum ratio
   is ``(tau_h - 2) / 2 = 1.07796...``, whatever the rate.
3. The ratio is unbounded above (a slow third rate gives an arbitrarily long decay) and, the
   features being continuous in the rates, every ratio above the minimum is reached.

So a pair is reachable exactly when ``t_half / t_c >= MINIMUM_RATIO``. The closest reachable twitch
to an unreachable pair lies on the boundary ray ``t_half = MINIMUM_RATIO * t_c`` (three equal rates
``k = 2 / t_c``): the orthogonal projection in units of the reported spreads when they are given,
else the point that moves both times by the same factor.

Latency. A measured t_c counts from the stimulus, but the cascade starts after an electromechanical
latency ``d`` (2-4 ms in real twitches), so the cascade has to reach ``(t_c - d, t_half)``. The
smallest latency that makes a pair reachable is ``d = t_c - t_half / MINIMUM_RATIO`` (0 where the
pair is reachable already): :func:`latency_needed`. Where the times may move within ``n`` reported
spreads, the smallest latency is the linear function ``t_c - t_half / m`` minimised over that
ellipse, ``t_c - t_half / m - n sqrt(t_c_sd**2 + (t_half_sd / m)**2)`` (clipped at 0):
:func:`latency_needed_within`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..checks import check_positive_array
from ..errors import ParameterError


def _equal_rate_half_point() -> float:
    """Root ``tau_h > 2`` of ``2 log(tau/2) - (tau - 2) + log 2 = 0`` (peak of t**2 exp(-t) at
    2)."""
    return brentq(lambda tau: 2.0 * math.log(tau / 2.0) - (tau - 2.0) + math.log(2.0), 2.0 + 1e-9,
                  20.0, xtol=1e-15, rtol=1e-15)


#: Smallest ``t_half / t_c`` the linear cascade can produce (all three rates equal), about 1.0780.
MINIMUM_RATIO = (_equal_rate_half_point() - 2.0) / 2.0


@dataclass(frozen=True)
class Feasibility:
    """Whether twitch-time pairs are reachable by the model; fields have the broadcast input shape.

    Attributes
    ----------
    feasible : bool or ndarray of bool
        True where ``t_half / t_c >= MINIMUM_RATIO``.
    ratio : float or ndarray
        The pair's ``t_half / t_c``.
    minimum_ratio : float
        :data:`MINIMUM_RATIO`.
    ratio_shortfall : float or ndarray
        ``MINIMUM_RATIO / ratio - 1``: the factor by which the ratio falls short; 0 where feasible.
    closest_t_c, closest_t_half : float or ndarray, ms
        The closest reachable pair (the pair itself where feasible).
    closest_rate : float or ndarray, 1/ms
        For an unreachable pair, the common rate ``2 / closest_t_c`` of the three-equal-rates twitch
        that reaches the closest pair; NaN where feasible (many rate sets reach a feasible pair).
    distance_sd : float or ndarray
        Distance to the closest reachable pair in units of the spreads, where spreads were given;
        NaN otherwise. 0 where feasible.
    """

    feasible: np.ndarray
    ratio: np.ndarray
    minimum_ratio: float
    ratio_shortfall: np.ndarray
    closest_t_c: np.ndarray
    closest_t_half: np.ndarray
    closest_rate: np.ndarray
    distance_sd: np.ndarray

    def summary(self) -> dict:
        """Plain-JSON form of all fields (NaN, e.g. an undefined distance, as None)."""
        def plain(value):
            if isinstance(value, list):
                return [plain(v) for v in value]
            if isinstance(value, float) and not math.isfinite(value):
                return None
            return value

        return {name: plain(np.asarray(getattr(self, name)).tolist())
                for name in self.__dataclass_fields__}


def _positive(name, value):
    """``value`` as a float array of finite positive times (ms); ParameterError naming ``name``."""
    return check_positive_array(value, name, unit="ms", error=ParameterError)


def feasibility(t_c, t_half, t_c_sd=None, t_half_sd=None) -> Feasibility:
    """Say whether the model can produce the twitch times, and if not, how far off they are.

    Parameters
    ----------
    t_c : float or array_like, ms
        Contraction time (stimulus to peak).
    t_half : float or array_like, ms
        Half-relaxation time (peak to half of peak on the decay).
    t_c_sd, t_half_sd : float or array_like, ms, optional
        Reported spreads. Given both, the closest reachable pair is the one fewest spreads away and
        ``distance_sd`` says how many.

    Returns
    -------
    Feasibility

    Raises
    ------
    ParameterError
        If a time or spread is not a finite positive number.
    """
    contraction = _positive("t_c", t_c)
    half = _positive("t_half", t_half)
    with_spread = t_c_sd is not None and t_half_sd is not None
    if (t_c_sd is None) != (t_half_sd is None):
        raise ParameterError("give both spreads or neither", field="t_c_sd" if t_c_sd is None
                             else "t_half_sd", value=None)
    sd_c = _positive("t_c_sd", t_c_sd) if with_spread else np.ones_like(contraction)
    sd_h = _positive("t_half_sd", t_half_sd) if with_spread else np.ones_like(half)
    contraction, half, sd_c, sd_h = np.broadcast_arrays(contraction, half, sd_c, sd_h)
    ratio = half / contraction
    feasible = ratio >= MINIMUM_RATIO
    if with_spread:
        # Orthogonal projection onto the line v = m u in spread units (u = t_c/sd_c, v =
        # t_half/sd_h).
        u, v = contraction / sd_c, half / sd_h
        slope = MINIMUM_RATIO * sd_c / sd_h
        s = (u + slope * v) / (1.0 + slope * slope)
        boundary_c = s * sd_c
        distance = np.hypot(u - s, v - slope * s)
    else:
        factor = np.sqrt(MINIMUM_RATIO / ratio)
        boundary_c = contraction / factor
        distance = np.full(ratio.shape, np.nan)
    closest_c = np.where(feasible, contraction, boundary_c)
    closest_h = np.where(feasible, half, MINIMUM_RATIO * boundary_c)
    result = Feasibility(
        feasible=feasible,
        ratio=ratio,
        minimum_ratio=MINIMUM_RATIO,
        ratio_shortfall=np.where(feasible, 0.0, MINIMUM_RATIO / ratio - 1.0),
        closest_t_c=closest_c,
        closest_t_half=closest_h,
        closest_rate=np.where(feasible, np.nan, 2.0 / closest_c),
        distance_sd=np.where(feasible, 0.0, distance),
    )
    if ratio.ndim == 0:
        return Feasibility(**{name: (value if name == "minimum_ratio" else np.asarray(value).item())
                              for name, value in result.__dict__.items()})
    return result


def latency_needed(t_c, t_half):
    """The smallest electromechanical latency that makes a twitch reachable by the cascade.

    The cascade starts ``d`` ms after the stimulus, so it has to produce ``(t_c - d, t_half)``; that
    is reachable when ``t_half / (t_c - d) >= MINIMUM_RATIO``. The smallest such ``d >= 0`` is
    ``max(0, t_c - t_half / MINIMUM_RATIO)``, always below ``t_c``.

    Parameters
    ----------
    t_c : float or array_like, ms
        Contraction time, from the stimulus to the peak.
    t_half : float or array_like, ms
        Half-relaxation time, from the peak to half of the peak on the decay.

    Returns
    -------
    float or ndarray, ms
        The latency, with the broadcast shape of the inputs (a float for scalars); 0 where the pair
        is reachable with no latency.

    Raises
    ------
    ParameterError
        If a time is not a finite positive number.

    Examples
    --------
    The cat anterior tibialis of Table 1 (t_c 53 ms, t_half 52 ms) needs
    ``53 - 52 / 1.07796 = 4.76`` ms.
    """
    contraction, half = np.broadcast_arrays(_positive("t_c", t_c), _positive("t_half", t_half))
    latency = np.maximum(contraction - half / MINIMUM_RATIO, 0.0)
    return float(latency) if latency.ndim == 0 else latency


def latency_needed_within(t_c, t_half, t_c_sd, t_half_sd, n_sd=2.0):
    """The smallest latency that makes some twitch within ``n_sd`` reported spreads reachable.

    Over the ellipse ``((t_c' - t_c) / t_c_sd)**2 + ((t_half' - t_half) / t_half_sd)**2 <=
    n_sd**2``, the latency :func:`latency_needed` would need, ``t_c' - t_half' / MINIMUM_RATIO``, is
    smallest at ``t_c - t_half / m - n_sd sqrt(t_c_sd**2 + (t_half_sd / m)**2)``, with
    ``m = MINIMUM_RATIO``; clipped at 0.

    Parameters
    ----------
    t_c, t_half : float or array_like, ms
        The reported times, as for :func:`latency_needed`.
    t_c_sd, t_half_sd : float or array_like, ms
        Their reported spreads (finite and positive).
    n_sd : float
        How many spreads the times may move (default 2).

    Returns
    -------
    float or ndarray, ms
        The latency, with the broadcast shape of the inputs (a float for scalars); 0 where a
        reachable twitch lies within ``n_sd`` spreads with no latency.

    Raises
    ------
    ParameterError
        If a time or spread is not a finite positive number, or ``n_sd`` is negative.
    """
    if not (isinstance(n_sd, (int, float)) and math.isfinite(n_sd) and n_sd >= 0.0):
        raise ParameterError("must be a finite number >= 0", field="n_sd", value=n_sd)
    contraction, half, sd_c, sd_h = np.broadcast_arrays(
        _positive("t_c", t_c), _positive("t_half", t_half), _positive("t_c_sd", t_c_sd),
        _positive("t_half_sd", t_half_sd))
    reach = n_sd * np.hypot(sd_c, sd_h / MINIMUM_RATIO)
    latency = np.maximum(contraction - half / MINIMUM_RATIO - reach, 0.0)
    return float(latency) if latency.ndim == 0 else latency


def describe(result: Feasibility, index=()) -> str:
    """One sentence saying whether the pair at ``index`` is reachable and, if not, how far off it
    is."""
    def pick(name):
        return float(np.asarray(getattr(result, name))[index])

    if bool(np.asarray(result.feasible)[index]):
        return (f"reachable: t_half/t_c = {pick('ratio'):.4g} >= {result.minimum_ratio:.4f}, the "
                "minimum of the linear cascade")
    text = (f"not reachable by the linear cascade: t_half/t_c = {pick('ratio'):.4g} is below its "
            f"minimum {result.minimum_ratio:.4f} (three equal rates; "
            f"{1 + pick('ratio_shortfall'):.3g} times this ratio); "
            f"closest reachable twitch t_c = {pick('closest_t_c'):.4g} ms, "
            f"t_half = {pick('closest_t_half'):.4g} ms (k1 = k2 = k3 = {pick('closest_rate'):.4g} "
            "1/ms)")
    distance = pick("distance_sd")
    if math.isfinite(distance):
        text += f", {distance:.2f} reported spreads away"
    return text
