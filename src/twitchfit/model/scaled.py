"""The paper's twitch stretched in time: the rates that give its shape at another contraction time.

Scaling all three rates by ``s`` scales the twitch's time axis by ``1/s`` and leaves its shape
(``t_half / t_c`` = 1.5945) unchanged. :func:`reference_rates_for_contraction_time` returns the
paper's rates (frog anterior tibialis, 10 degrees C) scaled so that the cascade's exact contraction
time is ``t_c``: the medians of the Table 1 prior classes
(:mod:`twitchfit.inputs.prior_classes`), derived from each class's typical contraction time.
Pure arithmetic; no fitting, no I/O.
"""
from __future__ import annotations

from ..checks import check_number
from ..errors import ParameterError
from .features import twitch_features
from .parameters import PAPER_PARAMETERS

#: The rates the scaling multiplies (the amplitude factors only scale force).
SCALED_RATES = ("k1", "k2", "k3")


def reference_contraction_time() -> float:
    """The exact contraction time of the paper's twitch, ms (36.4290)."""
    return float(twitch_features(PAPER_PARAMETERS).t_c)


def reference_rates_for_contraction_time(t_c: float) -> dict[str, float]:
    """The paper's k1, k2, k3 scaled by ``s = t_c(paper) / t_c``: its twitch shape with
    contraction time ``t_c``.

    Parameters
    ----------
    t_c : float, ms
        The cascade's contraction time (from its own start, i.e. without latency), > 0.

    Returns
    -------
    dict of str to float, 1/ms
        ``k1``, ``k2``, ``k3``.

    Raises
    ------
    ParameterError
        If ``t_c`` is not a finite positive number.
    """
    t_c = check_number(t_c, "t_c", positive=True, error=ParameterError)
    factor = reference_contraction_time() / t_c
    paper = PAPER_PARAMETERS.as_dict()
    return {name: paper[name] * factor for name in SCALED_RATES}


def reference_rates_for_times(t_c: float, t_half: float) -> dict[str, float]:
    """The paper's rates scaled by one factor that matches both times as well as it can.

    The factor is the geometric mean of ``t_c(paper) / t_c`` and ``t_half(paper) / t_half``, so a
    twitch of the paper's shape (``t_half / t_c`` = 1.5945) gets both times exactly and any other
    twitch has both off by the same factor, in opposite directions.

    Parameters
    ----------
    t_c, t_half : float, ms
        Contraction and half-relaxation time of the cascade (without latency), > 0.

    Returns
    -------
    dict of str to float, 1/ms

    Raises
    ------
    ParameterError
        If a time is not a finite positive number.
    """
    t_c = check_number(t_c, "t_c", positive=True, error=ParameterError)
    t_half = check_number(t_half, "t_half", positive=True, error=ParameterError)
    paper = twitch_features(PAPER_PARAMETERS)
    factor = ((float(paper.t_c) / t_c) * (float(paper.t_half) / t_half)) ** 0.5
    return reference_rates_for_contraction_time(float(paper.t_c) / factor)


def amplitude_for_peak(rates: dict, f_peak: float) -> float:
    """The amplitude ``p0 k1_star k2_star`` (1/ms^2 times the unit of p0) whose twitch with
    ``rates`` peaks at ``f_peak`` (the force is linear in the amplitude).

    Parameters
    ----------
    rates : dict of str to float, 1/ms
        ``k1``, ``k2``, ``k3``.
    f_peak : float, force unit
        The peak force above baseline, > 0.

    Returns
    -------
    float
    """
    f_peak = check_number(f_peak, "f_peak", positive=True, error=ParameterError)
    unit = twitch_features({**PAPER_PARAMETERS.as_dict(), **rates, "k1_star": 1.0,
                            "k2_star": 1.0, "p0": 1.0})
    return f_peak / float(unit.f_peak)
