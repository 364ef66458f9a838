"""Named parameter sets of the biomimetic twitch model.

Time is in ms and rates in 1/ms throughout twitchfit. The parameter names used in code, files and
outputs are ``k1, k1_star, k2, k2_star, k3, p0``; this module holds the paper's values. Their units
and meanings, for fits, are the cascade's :class:`~twitchfit.model.base.ParameterInfo` entries
(:mod:`twitchfit.model.cascade`).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from ..errors import ParameterError

#: Names of the model parameters, in the order of the paper's equations.
PARAMETER_NAMES = ("k1", "k1_star", "k2", "k2_star", "k3", "p0")

#: Units of the model parameters (time in ms; P, C and F are dimensionless model units).
PARAMETER_UNITS = {"k1": "1/ms", "k1_star": "1/ms", "k2": "1/ms", "k2_star": "1/ms", "k3": "1/ms",
                   "p0": "1"}


@dataclass(frozen=True)
class ModelParameters:
    """One parameter set of the biomimetic model.

    Attributes
    ----------
    k1 : float
        Decay rate of SR calcium permeability P, 1/ms (eq. 31).
    k1_star : float
        Calcium release rate per unit permeability, 1/ms (eq. 30).
    k2 : float
        Calcium removal (re-uptake) rate, 1/ms (eq. 30).
    k2_star : float
        Force generation rate per unit calcium, 1/ms (eq. 27, ``k2* = (dF/dC)/tau2*``).
    k3 : float
        Force decay rate, 1/ms (eq. 27, ``k3 = 1/tau3``).
    p0 : float
        Initial permeability ``P(0) = alpha V0`` (eq. 32), dimensionless.
    """

    k1: float
    k1_star: float
    k2: float
    k2_star: float
    k3: float
    p0: float = 1.0

    def as_dict(self) -> dict[str, float]:
        """Return the parameters as a plain ``dict`` of floats."""
        return {name: float(value) for name, value in asdict(self).items()}


#: The paper's parameter set (Neidhard-Doll et al. 2004, MATLAB listing in section 2.2): the frog
#: anterior tibialis at about 10 degrees C.
PAPER_PARAMETERS = ModelParameters(k1=0.1578, k1_star=0.29, k2=0.0628, k2_star=0.0572, k3=0.0172,
                                   p0=1.0)

#: The twitch features the paper reports for its parameter set (its Fig. 5), read off MATLAB ode45
#: output.
PAPER_FEATURES = {"t_c": 36.2, "t_half": 58.4}


def _is_parameter_set(value) -> bool:
    """Whether ``value`` is a named parameter set (ModelParameters, mapping, Series, DataFrame)."""
    return isinstance(value, (ModelParameters, Mapping)) or (
        hasattr(value, "keys") and hasattr(value, "__getitem__") and not isinstance(value, type))


def resolve_parameters(parameters=None, positional=(), overrides=None) -> dict:
    """One complete set of model parameters from the forms the public functions accept.

    The result starts from :data:`PAPER_PARAMETERS`; then the entries of ``parameters`` (or the
    positional rates, in the order of :data:`PARAMETER_NAMES`) replace the paper's values; then the
    keyword ``overrides`` replace those. Values are passed through unchanged (scalars or arrays), to
    be checked by the model functions.

    Parameters
    ----------
    parameters : ModelParameters, mapping, pandas.Series or pandas.DataFrame, or a number, optional
        A parameter set keyed by name (rates in 1/ms, ``p0`` dimensionless; a DataFrame's columns
        give one parameter set per row). A number (or array) instead is ``k1`` of the positional
        form ``(k1, k1_star, k2, k2_star, k3, p0)``, the rest following in ``positional``.
    positional : sequence
        The positional values after ``k1`` (``k1_star, k2, k2_star, k3, p0``).
    overrides : dict, optional
        Parameters given by keyword.

    Returns
    -------
    dict of str to object
        One value for each of :data:`PARAMETER_NAMES`, in that order.

    Raises
    ------
    ParameterError
        If a name is not a model parameter, a parameter is given twice (by position and by
        keyword), or there are more than six positional values.
    """
    values = dict(PAPER_PARAMETERS.as_dict())
    given = {}
    named = parameters is not None and not positional and _is_parameter_set(parameters)
    if named:
        if isinstance(parameters, ModelParameters):
            given = {name: getattr(parameters, name) for name in PARAMETER_NAMES}
        else:
            given = {str(name): parameters[name] for name in parameters.keys()}
            if hasattr(parameters, "columns"):  # a DataFrame: one parameter set per row
                given = {name: column.to_numpy() for name, column in given.items()}
    elif parameters is not None or positional:
        positional = (parameters, *positional)
        if len(positional) > len(PARAMETER_NAMES):
            raise ParameterError(f"at most {len(PARAMETER_NAMES)} positional parameters "
                                 f"({', '.join(PARAMETER_NAMES)}), got {len(positional)}",
                                 field="parameters", value=len(positional))
        given = dict(zip(PARAMETER_NAMES, positional))
    for name in (*given, *(overrides or {})):
        if name not in PARAMETER_NAMES:
            raise ParameterError("unknown model parameter (expected one of "
                                 f"{', '.join(PARAMETER_NAMES)})", field=name,
                                 value=given.get(name, (overrides or {}).get(name)))
    for name in overrides or {}:
        if name in given and not named:
            raise ParameterError("given both by position and by keyword", field=name,
                                 value=overrides[name])
    values.update(given)
    values.update(overrides or {})
    return values
