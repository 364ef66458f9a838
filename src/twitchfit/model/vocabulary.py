"""The fit's own vocabulary, shared by every twitch model: nuisance parameters, twitch features,
statuses.

A model declares its own parameters (:class:`twitchfit.model.base.ParameterInfo`); what is listed
here belongs to fitting a trace or to describing any twitch, whatever model produced it.
"""
from __future__ import annotations

from .base import ParameterInfo

#: Parameters of a trace fit that are not the model's: where the twitch starts, the passive force,
#: the calibration and the noise. ``default`` is the fixed value used where a spec does not declare
#: them. ``noise_ar1`` enters only traces with AR(1) noise (see :mod:`twitchfit.fit.noise`).
NUISANCE_PARAMETERS = (
    ParameterInfo("onset", "ms", "latency from the stimulus to the start of the model twitch",
                  positive=False, log_scale=False, default=0.0),
    ParameterInfo("baseline", "signal units", "signal before the twitch (passive force offset)",
                  positive=False, log_scale=False, default=0.0),
    ParameterInfo("scale", "signal units per model unit",
                  "calibration from model units to the signal", default=1.0),
    ParameterInfo("noise_sd", "signal units",
                  "standard deviation of the measurement noise (for AR(1) noise: of its "
                  "innovations; the noise itself has sd noise_sd / sqrt(1 - noise_ar1^2))"),
    ParameterInfo("noise_ar1", "1",
                  "lag-1 coefficient of AR(1) measurement noise, per sample, in (-1, 1)",
                  positive=False, log_scale=False),
    ParameterInfo("heterogeneity", "1",
                  "relative between-study sd of features targets' times: each reported time's sd "
                  "is sqrt(s^2 + (heterogeneity * predicted)^2) (twitchfit.fit.heterogeneity)",
                  positive=False, log_scale=False),
)
NUISANCE_NAMES = tuple(p.name for p in NUISANCE_PARAMETERS)
#: The prior of ``heterogeneity`` where a spec declares it without one: half-normal, i.e.
#: ``truncnormal`` with mu 0 on [0, max], of this scale (a relative sd; see
#: :mod:`twitchfit.fit.heterogeneity`).
HETEROGENEITY_PRIOR_SCALE = 0.15

#: The noise models a trace target may name (:mod:`twitchfit.fit.noise`): independent Gaussian,
#: stationary AR(1), stationary AR(p) with coefficients from the pre-stimulus segment
#: (:mod:`twitchfit.fit.autoregressive`), or chosen from the pre-stimulus segment.
NOISE_MODELS = ("white", "ar1", "ar", "auto")
#: Largest order of AR(p) noise: what ``auto`` (AIC) considers and a spec's ``noise_order`` allows.
AR_MAX_ORDER = 40

#: The twitch features every model predicts, with their units and meanings.
FEATURE_UNITS = {"t_c": "ms", "t_half": "ms", "f_peak": "signal units",
                 "impulse": "signal units x ms"}
FEATURE_MEANINGS = {
    "t_c": "contraction time t_c (stimulus to peak force)",
    "t_half": "half-relaxation time t_1/2 (peak to half peak)",
    "f_peak": "peak force",
    "impulse": "impulse (area under the force curve)",
}

#: The statuses of a fit, best first. ``check``: the fit ran to completion but one of its checks
#: failed (a target its posterior or prior cannot reproduce, an optimum on a bound, residuals far
#: above the noise, an implausible record); it replaces only ``ok``.
STATUSES = ("ok", "check", "not_converged", "infeasible")


def nuisance_info(name: str) -> ParameterInfo | None:
    """The :class:`ParameterInfo` of a nuisance parameter, or None."""
    return next((p for p in NUISANCE_PARAMETERS if p.name == name), None)
