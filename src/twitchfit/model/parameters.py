"""Named parameter sets of the biomimetic twitch model.

Time is in ms and rates in 1/ms throughout twitchfit. The parameter names used in code, files and outputs
are ``k1, k1_star, k2, k2_star, k3, p0``; this module holds the paper's values. Their units and meanings,
for fits, are the cascade's :class:`~twitchfit.model.base.ParameterInfo` entries
(:mod:`twitchfit.model.cascade`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

#: Names of the model parameters, in the order of the paper's equations.
PARAMETER_NAMES = ("k1", "k1_star", "k2", "k2_star", "k3", "p0")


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


#: The paper's parameter set (Neidhard-Doll et al. 2004, MATLAB listing in section 2.2): the frog anterior
#: tibialis at about 10 degrees C.
PAPER_PARAMETERS = ModelParameters(k1=0.1578, k1_star=0.29, k2=0.0628, k2_star=0.0572, k3=0.0172, p0=1.0)

#: The twitch features the paper reports for its parameter set (its Fig. 5), read off MATLAB ode45 output.
PAPER_FEATURES = {"t_c": 36.2, "t_half": 58.4}
