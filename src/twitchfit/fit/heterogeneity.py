"""Between-study heterogeneity of features targets: a random-effects term for literature rows.

Rows of twitch times from different laboratories (or species, preparations) disagree by more than
their reported spreads. A spec that declares the nuisance parameter ``heterogeneity`` (``h``,
dimensionless, a relative between-study sd) widens every features target's t_c and t_half (and
f_peak where stated): the sd of a reported value ``y_i`` with spread ``s_i`` becomes

    sd_i = sqrt(s_i^2 + (h * mu_i)^2),

``mu_i`` the model's prediction of it. The log-likelihood is the Gaussian one with this sd
(its ``log sd_i`` term depends on the parameters), and everything that draws or integrates the
features noise (pointwise log-likelihood, posterior predictive draws and checks, simulation for
calibration, leave-one-row-out predictions) uses ``sd_i``. With ``h = 0`` every sd is the
reported spread exactly, and a spec that does not declare it is unchanged.

Least squares minimises standardised residuals, which a parameter-dependent sd does not fit; it
holds ``h`` fixed at its prior median (:func:`least_squares_value`) and the sampler then fits it.

Default prior (where the spec gives none): half-normal of scale
:data:`~twitchfit.model.vocabulary.HETEROGENEITY_PRIOR_SCALE` = 0.15 (median 0.10, 95 % below
0.29): between-study differences of mean twitch times at one temperature of 10-20 % of the
time, as among the sartorius twitch durations of three Hyla frog species at 25 °C, 29.5, 32.2
and 38.7 ms (McLister et al. 1995, J Exp Biol 198:1527: an sd of 14 % of their mean). The rows a
fit uses must not set it.
"""
from __future__ import annotations

import numpy as np

#: The parameter's name in a spec.
HETEROGENEITY = "heterogeneity"


def total_spreads(spreads, predicted, heterogeneity) -> np.ndarray:
    """The sd of each reported value: ``sqrt(spread^2 + (heterogeneity * predicted)^2)``.

    Parameters
    ----------
    spreads : array_like, shape (k,)
        The reported spreads (ms; signal units for f_peak).
    predicted : array_like, shape (m, k)
        The model's predictions of the values, per parameter set.
    heterogeneity : float or array_like, shape (m,)
        The relative between-study sd (dimensionless, >= 0), per parameter set.

    Returns
    -------
    ndarray, shape (m, k)
        Same units as ``spreads``; equal to ``spreads`` where ``heterogeneity`` is 0.
    """
    predicted = np.asarray(predicted, dtype=float)
    h = np.reshape(np.broadcast_to(np.asarray(heterogeneity, dtype=float), predicted.shape[:1]),
                   (-1, 1))
    spreads = np.asarray(spreads, dtype=float)
    between = h * predicted
    return np.sqrt(spreads * spreads + between * between)


def least_squares_value(parameter) -> float:
    """The value least squares holds ``heterogeneity`` at: its prior's median, else its value."""
    prior = parameter.prior
    return float(prior.ppf(0.5)) if prior is not None else float(parameter.value)


__all__ = ["HETEROGENEITY", "least_squares_value", "total_spreads"]
