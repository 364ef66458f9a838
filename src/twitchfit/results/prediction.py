"""Posterior predictions of a temperature fit at any temperature, from its result folder.

:func:`predict_at` reads a result folder written from a spec with ``[temperature]``
(``summary.json`` and ``posterior.nc``), moves every posterior draw of the rates to the asked
temperature (:func:`twitchfit.model.temperature.at_temperature`) and returns the distribution of
the rates and of the twitch times there (:class:`Prediction`). These are the model's twitch times
(no measurement noise added; t_c from the stimulus, including the onset latency). The figure is
:func:`twitchfit.results.prediction_figure.temperature_figure`. Not for fits without a
temperature model (there the fit's own summary is the prediction).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError

#: The twitch times a prediction reports.
PREDICTED_TIMES = ("t_c", "t_half")


@dataclass(frozen=True)
class TemperatureDraws:
    """A temperature fit's posterior draws and what is needed to move them.

    Attributes
    ----------
    name : str
        The fit's name.
    model : twitchfit.model.base.TwitchModel
    temperature : twitchfit.inputs.spec_conditions.TemperatureSpec
    values : dict of str to float or ndarray (n,)
        Every parameter at the reference temperature: posterior draws of the varied ones (n
        draws), the fixed ones and the defaults.
    targets : tuple of dict
        The fitted features targets: ``temperature_c``, ``t_c``, ``t_c_sd``, ``t_half``,
        ``t_half_sd`` (ms), ``label``.
    """

    name: str
    model: object
    temperature: object
    values: dict
    targets: tuple

    @property
    def n_draws(self) -> int:
        """Number of posterior draws."""
        return max(int(np.size(value)) for value in self.values.values())

    def features(self, temperature_c) -> dict[str, np.ndarray]:
        """The rates and the twitch times of every draw at ``temperature_c`` (degrees C)."""
        from ..model.temperature import at_temperature

        spec = self.temperature
        moved = self.model.complete(at_temperature(dict(self.values), spec.coefficients,
                                                   spec.form, temperature_c, spec.reference_c))
        shape = self.model.shape_features(moved)
        n = self.n_draws
        out = {rate: np.broadcast_to(np.asarray(moved[rate], dtype=float), (n,))
               for rate in spec.rates}
        out["t_c"] = np.broadcast_to(shape["t_c"] + moved.get("onset", 0.0), (n,))
        out["t_half"] = np.broadcast_to(shape["t_half"], (n,))
        return out


@dataclass(frozen=True)
class Prediction:
    """The posterior distribution of the rates and twitch times at one temperature.

    Attributes
    ----------
    name : str
        The fit's name.
    temperature_c : float, degrees C
    reference_c : float, degrees C
        The fit's reference temperature.
    rates : dict of str to dict
        Per temperature-dependent rate (1/ms): ``mean``, ``sd``, ``median``, ``q05``, ``q95``,
        ``n``, ``n_non_finite``.
    t_c, t_half : dict
        The same statistics of the twitch times (ms; t_c from the stimulus).
    n_draws : int
    """

    name: str
    temperature_c: float
    reference_c: float
    rates: dict
    t_c: dict
    t_half: dict
    n_draws: int

    def summary(self) -> dict:
        """Plain JSON: top-level ``t_c`` and ``t_half`` objects, ``rates``, the temperatures."""
        return {"name": self.name, "temperature_c": self.temperature_c,
                "reference_c": self.reference_c, "t_c": self.t_c, "t_half": self.t_half,
                "rates": self.rates, "n_draws": self.n_draws,
                "units": {"t_c": "ms", "t_half": "ms", "rates": "1/ms",
                          "temperature_c": "degrees C"}}


def require_posterior(summary, result_dir) -> None:
    """A DataError (one line naming the folder) unless the fit of ``summary`` was sampled."""
    if summary.posterior is None:
        raise DataError(f"fit status {summary.status!r}: no posterior was sampled, so there is "
                        "nothing to predict from", file=str(Path(result_dir)),
                        field="summary.json: posterior", value=None)


def posterior_values(result_dir, summary, model) -> dict:
    """Every parameter of a sampled fit, as a prediction moves it: the model's and the nuisance
    parameters' defaults, the fit's fixed values, and the posterior draws of the varied ones
    (arrays (n,)) from ``result_dir/posterior.nc``; a parameter with copies per condition is
    their mean (:func:`twitchfit.fit.per_condition.copy_means`), as in the fit's features.

    Raises
    ------
    DataError
        ``posterior.nc`` lacks a varied parameter (one line naming the folder).
    """
    from ..model.vocabulary import NUISANCE_PARAMETERS
    from .report.figures import read_posterior_draws

    values = dict(model.defaults())
    values.update({p.name: p.default for p in NUISANCE_PARAMETERS if p.default is not None})
    varied = [name for name, entry in summary.parameters.items() if entry.vary]
    values.update({name: entry.value for name, entry in summary.parameters.items()
                   if not entry.vary})
    draws = read_posterior_draws(result_dir, varied)
    missing = [name for name in varied if name not in draws]
    if missing:
        raise DataError(f"posterior.nc has no draws of {', '.join(missing)}",
                        file=str(Path(result_dir)), field="posterior.nc", value=missing)
    values.update(draws)
    per_condition = (summary.provenance.spec or {}).get("per_condition")
    if isinstance(per_condition, dict):  # the declared name of copies per condition: their mean
        from ..fit.per_condition import copy_means
        from ..inputs.spec_per_condition import PerConditionSpec

        values.update(copy_means(values, PerConditionSpec.from_summary(per_condition)))
    return values


def read_temperature_draws(result_dir) -> TemperatureDraws:
    """The posterior draws of a temperature fit's result folder.

    Raises
    ------
    DataError
        The folder has no summary or posterior, or its fit has no temperature model (one line
        naming the folder and the field).
    """
    from ..inputs.spec_conditions import TemperatureSpec
    from ..model.registry import get_model
    from .summary import read_summary

    summary = read_summary(result_dir)
    spec = summary.provenance.spec or {}
    if not isinstance(spec.get("temperature"), dict):
        raise DataError("this fit has no temperature model (its spec has no [temperature]); "
                        "predict needs one", file=str(Path(result_dir)),
                        field="summary.json: provenance.spec.temperature", value=None)
    require_posterior(summary, result_dir)
    try:
        temperature = TemperatureSpec.from_summary(spec["temperature"])
    except (KeyError, TypeError, ValueError) as error:
        raise DataError(f"unreadable temperature model ({error})", file=str(Path(result_dir)),
                        field="summary.json: provenance.spec.temperature", value=None) from None
    model = get_model(summary.model)
    values = posterior_values(result_dir, summary, model)
    targets = []
    for index, (target, temperature_c) in enumerate(zip(summary.targets,
                                                        temperature.target_temperatures)):
        if target.get("kind") == "features":
            targets.append({"label": f"targets[{index}]", "temperature_c": temperature_c,
                            **{key: target.get(key) for key in
                               ("t_c", "t_c_sd", "t_half", "t_half_sd", "literature")}})
    return TemperatureDraws(summary.name, model, temperature, values, tuple(targets))


def predict_at(result_dir, temperature_c: float) -> Prediction:
    """The posterior predictive rates and twitch times of a temperature fit at ``temperature_c``.

    Parameters
    ----------
    result_dir : path
        A result folder of a fit of a spec with ``[temperature]``.
    temperature_c : float
        Degrees C.

    Returns
    -------
    Prediction

    Raises
    ------
    DataError
        As :func:`read_temperature_draws`.
    """
    from ..fit.sampling import describe_distribution

    draws = read_temperature_draws(result_dir)
    with np.errstate(all="ignore"):
        moved = draws.features(temperature_c)
    rates = {rate: describe_distribution(moved[rate]) for rate in draws.temperature.rates}
    return Prediction(draws.name, float(temperature_c), draws.temperature.reference_c, rates,
                      describe_distribution(moved["t_c"]), describe_distribution(moved["t_half"]),
                      draws.n_draws)
