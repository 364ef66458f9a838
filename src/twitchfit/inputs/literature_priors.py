"""The numbers of a literature row's fit spec: its prior class's priors and the spreads assumed.

Shared by ``fits/make_table1_specs.py`` (the committed Table 1 specs) and ``twitchfit init
--literature`` (:mod:`twitchfit.inputs.starter`), so both write the same priors. Class-level
literature values only, never the row's own times: the class's typical contraction time sets the
rate medians (the paper's rates scaled so that the cascade's exact t_c is that typical t_c less the
latency's prior mean, :mod:`twitchfit.model.scaled`); the rates are log-normal with the class's
sigma(log); the latency ``onset`` has the class's truncated-normal prior on ``[0, max]``, the max
capped at a third of the row's t_c (:func:`~twitchfit.inputs.prior_classes.onset_upper_bound`).
Times in ms, rates in 1/ms. No I/O beyond the shipped tables.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.scaled import reference_rates_for_contraction_time
from .prior_classes import PriorClass, class_for_row, onset_upper_bound

#: Relative spread assumed for a time the paper reports without one (10 % of the value).
ASSUMED_RELATIVE_SPREAD = 0.10

#: Bounds of every rate in a literature spec, 1/ms (wide: the prior, not the bounds, informs).
RATE_MIN, RATE_MAX = 0.0001, 50.0


@dataclass(frozen=True)
class LiteraturePriors:
    """The priors of one literature row's spec.

    Attributes
    ----------
    prior_class : PriorClass
        The row's class (:func:`~twitchfit.inputs.prior_classes.class_for_row`).
    rate_medians : dict of str to float, 1/ms
        The median of each rate's log-normal prior (the model's rate names).
    rate_sigma : float
        sigma of log of every rate's prior.
    onset_mu_ms, onset_sigma_ms, onset_max_ms : float, ms
        The latency's truncated-normal prior on ``[0, onset_max_ms]``.
    onset_start_ms : float, ms
        The latency's starting value: ``min(mu, max / 2)``.
    assumed_sd : dict of str to float, ms
        ``t_c`` and/or ``t_half``: the spread assumed where the row reports none.
    """

    prior_class: PriorClass
    rate_medians: dict
    rate_sigma: float
    onset_mu_ms: float
    onset_sigma_ms: float
    onset_max_ms: float
    onset_start_ms: float
    assumed_sd: dict


def _reported(sd) -> bool:
    return sd is not None and not (isinstance(sd, float) and (math.isnan(sd) or sd <= 0))


def literature_priors(row, classes=None, model=None) -> LiteraturePriors:
    """The priors and assumed spreads of a literature row's spec.

    Parameters
    ----------
    row : pandas.Series
        A row of :func:`~twitchfit.inputs.literature.load_literature`.
    classes : sequence of PriorClass, optional
        Default: the shipped classes.
    model : TwitchModel, optional
        Whose shape parameters get the medians (its
        :meth:`~twitchfit.model.base.TwitchModel.reference_values` at the class's typical t_c);
        default the paper's cascade.

    Returns
    -------
    LiteraturePriors

    Raises
    ------
    DataError
        If the row matches no prior class or more than one.
    """
    prior_class = class_for_row(row, classes)
    onset_max = onset_upper_bound(prior_class, row["t_c_ms"])
    assumed = {quantity: ASSUMED_RELATIVE_SPREAD * float(row[f"{quantity}_ms"])
               for quantity in ("t_c", "t_half") if not _reported(row[f"{quantity}_sd_ms"])}
    return LiteraturePriors(
        prior_class=prior_class,
        rate_medians=(reference_rates_for_contraction_time(prior_class.typical_cascade_t_c_ms)
                      if model is None
                      else model.reference_values(prior_class.typical_cascade_t_c_ms)),
        rate_sigma=prior_class.rate_sigma, onset_mu_ms=prior_class.onset_mu_ms,
        onset_sigma_ms=prior_class.onset_sigma_ms, onset_max_ms=onset_max,
        onset_start_ms=min(prior_class.onset_mu_ms, 0.5 * onset_max), assumed_sd=assumed)
