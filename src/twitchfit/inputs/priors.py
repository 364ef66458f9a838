"""Prior distributions of fit parameters, as written in a fit specification.

A prior is written in the spec as an inline TOML table, e.g.
``prior = { dist = "lognormal", median = 0.1578, sigma = 0.5 }``; :func:`make_prior` checks it and
builds one of the frozen dataclasses below. Each offers

- ``log_pdf(x)``: the log of the *normalised* density, plain numpy (it is called at every MCMC
  step), with ``-inf`` outside the support (and for NaN);
- ``sample(rng, size)``, ``ppf(q)``, ``interval(mass)``: draws, quantiles and central intervals;
- ``mean``, ``sd``: for "prior width versus posterior width" reports;
- ``describe()``: plain words, e.g. ``"log-normal, median 0.158, sigma(log) 0.5"``;
- ``summary()``: plain JSON types.

Distributions and their arguments (names exactly as in the spec):

=============  ==============================  ====================================================
``dist``       arguments                       density
=============  ==============================  ====================================================
uniform        lower, upper                    ``1/(upper - lower)`` on ``[lower, upper]``
loguniform     lower, upper (both > 0)         ``1/(x log(upper/lower))`` on ``[lower, upper]``
normal         mu, sigma                       Gaussian with mean ``mu`` and sd ``sigma``
lognormal      median, sigma (sigma of log)    ``log x`` Gaussian, mean ``log median``, sd ``sigma``
truncnormal    mu, sigma, lower, upper         Gaussian(mu, sigma) restricted to ``[lower, upper]``
=============  ==============================  ====================================================

All arguments are required except that ``uniform`` takes the parameter's ``min``/``max`` for an
omitted ``lower``/``upper`` (passed to :func:`make_prior` as ``default_lower``/``default_upper``).
Arguments must be finite numbers, ``sigma > 0``, ``lower < upper`` and, for ``loguniform``,
``lower > 0``. The parameter's own bounds are applied by the fit on top of the prior; a prior's
support may be wider than them.

The units of a prior's arguments are those of its parameter (1/ms for rates, ms for ``onset``, the
signal's unit for ``baseline``, ``scale`` and ``noise_sd``); ``sigma`` of ``lognormal`` is
dimensionless.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.special import log_ndtr, ndtr, ndtri

from ..checks import check_number
from ..errors import ParameterError, SpecError

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def _finite_or_none(value) -> float | None:
    """``float(value)``, or None where it is not finite (JSON has no infinity)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _check_argument(name: str, value) -> float:
    """A prior argument as a float; SpecError(field=name) unless it is a finite real number."""
    return check_number(value, name, error=SpecError, name=name)


def _check_sigma(sigma: float) -> None:
    if not sigma > 0.0:
        raise SpecError(f"sigma must be > 0, got {sigma!r}", field="sigma", value=sigma)


def _check_interval(lower: float, upper: float) -> None:
    if not lower < upper:
        raise SpecError(f"lower ({lower!r}) must be less than upper ({upper!r})", field="lower",
                        value=lower)


def _check_probability(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if np.any(~((q >= 0.0) & (q <= 1.0))):
        bad = q[~((q >= 0.0) & (q <= 1.0))].ravel()[0]
        raise ParameterError(f"a probability must lie in [0, 1], got {float(bad)!r}", field="q",
                             value=float(bad))
    return q


def _as_output(values: np.ndarray, scalar: bool):
    return float(values) if scalar else values


def _number_text(value: float) -> str:
    return f"{value:.3g}"


class Prior:
    """Base class of the priors; see the module docstring. Subclasses are frozen dataclasses.

    Attributes
    ----------
    dist : str
        The spec's name of the distribution (class attribute).
    arguments : tuple of str
        Names of the spec arguments, in their usual order (class attribute).
    """

    dist: ClassVar[str] = ""
    arguments: ClassVar[tuple[str, ...]] = ()

    # --- to be provided by subclasses -------------------------------------------------------------
    @property
    def support(self) -> tuple[float, float]:
        """The closed interval outside which the density is zero (may be infinite)."""
        raise NotImplementedError

    def _log_pdf_array(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _log_pdf_scalar(self, x: float) -> float:
        raise NotImplementedError

    def _ppf_array(self, q: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @property
    def mean(self) -> float:
        """Mean of the distribution, in the parameter's unit."""
        raise NotImplementedError

    @property
    def sd(self) -> float:
        """Standard deviation of the distribution, in the parameter's unit."""
        raise NotImplementedError

    def describe(self) -> str:
        """The distribution in plain words, e.g. ``"log-normal, median 0.158, sigma(log) 0.5"``."""
        raise NotImplementedError

    # --- shared -----------------------------------------------------------------------------------
    def log_pdf(self, x):
        """Log of the normalised prior density.

        Parameters
        ----------
        x : float or array_like
            Parameter value(s), in the parameter's unit.

        Returns
        -------
        float or ndarray
            ``log p(x)``; ``-inf`` outside the support and for NaN. A float for scalar input, else
            an array of the input's shape.
        """
        if isinstance(x, numbers.Real) and not isinstance(x, np.ndarray):
            value = float(x)
            if not self.support[0] <= value <= self.support[1]:  # also rejects NaN
                return -math.inf
            return self._log_pdf_scalar(value)
        values = np.asarray(x, dtype=float)
        low, high = self.support
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            result = np.where((values >= low) & (values <= high), self._log_pdf_array(values),
                              -np.inf)
        return _as_output(result, values.ndim == 0)

    def contains(self, x: float) -> bool:
        """Whether the density is positive at ``x`` (``x`` inside the support)."""
        return bool(self.log_pdf(float(x)) > -math.inf)

    def ppf(self, q):
        """Quantile function (inverse of the cumulative distribution).

        Parameters
        ----------
        q : float or array_like
            Probabilities in ``[0, 1]``.

        Returns
        -------
        float or ndarray
            The quantiles, in the parameter's unit.

        Raises
        ------
        ParameterError
            If a probability is outside ``[0, 1]`` or NaN.
        """
        probabilities = _check_probability(q)
        return _as_output(self._ppf_array(probabilities), probabilities.ndim == 0)

    def interval(self, mass: float = 0.9) -> tuple[float, float]:
        """Central interval holding probability ``mass`` (equal tails), like ``scipy.stats``.

        Parameters
        ----------
        mass : float
            Probability inside the interval, in ``[0, 1]``.

        Returns
        -------
        (float, float)
            The ``(1 - mass)/2`` and ``(1 + mass)/2`` quantiles.
        """
        mass = float(_check_probability(mass))
        return (float(self._ppf_array(np.asarray(0.5 * (1.0 - mass)))),
                float(self._ppf_array(np.asarray(0.5 * (1.0 + mass)))))

    def sample(self, rng, size=None):
        """Draw from the prior.

        Parameters
        ----------
        rng : numpy.random.Generator or int
            The generator, or a seed for :func:`numpy.random.default_rng`.
        size : int or tuple of int, optional
            Output shape; ``None`` gives one float.

        Returns
        -------
        float or ndarray
        """
        generator = np.random.default_rng(rng)
        draws = self._ppf_array(generator.uniform(size=size))
        return _as_output(np.asarray(draws, dtype=float), size is None)

    def parameters(self) -> dict[str, float]:
        """The spec arguments as a ``dict`` of floats, e.g. ``{"median": 0.1578, "sigma": 0.5}``."""
        return {name: float(getattr(self, name)) for name in self.arguments}

    def summary(self) -> dict:
        """Plain-JSON summary: ``dist``, the arguments, mean, sd, the central 90 % interval as its
        5th and 95th percentiles ``q05`` and ``q95`` (None where not finite), and the
        description."""
        low, high = self.interval(0.9)
        return {"dist": self.dist, **self.parameters(), "mean": float(self.mean),
                "sd": _finite_or_none(self.sd), "q05": _finite_or_none(low),
                "q95": _finite_or_none(high), "description": self.describe()}


@dataclass(frozen=True)
class UniformPrior(Prior):
    """Uniform density on ``[lower, upper]``."""

    lower: float
    upper: float
    dist: ClassVar[str] = "uniform"
    arguments: ClassVar[tuple[str, ...]] = ("lower", "upper")
    _log_density: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "lower", _check_argument("lower", self.lower))
        object.__setattr__(self, "upper", _check_argument("upper", self.upper))
        _check_interval(self.lower, self.upper)
        object.__setattr__(self, "_log_density", -math.log(self.upper - self.lower))

    @property
    def support(self):
        return (self.lower, self.upper)

    def _log_pdf_scalar(self, x):
        return self._log_density

    def _log_pdf_array(self, x):
        return np.full(x.shape, self._log_density)

    def _ppf_array(self, q):
        return self.lower + q * (self.upper - self.lower)

    @property
    def mean(self):
        return 0.5 * (self.lower + self.upper)

    @property
    def sd(self):
        return (self.upper - self.lower) / math.sqrt(12.0)

    def describe(self):
        return f"uniform on [{_number_text(self.lower)}, {_number_text(self.upper)}]"


@dataclass(frozen=True)
class LogUniformPrior(Prior):
    """Log-uniform (reciprocal) density ``1/(x log(upper/lower))`` on ``[lower, upper]``,
    ``lower > 0``."""

    lower: float
    upper: float
    dist: ClassVar[str] = "loguniform"
    arguments: ClassVar[tuple[str, ...]] = ("lower", "upper")
    _log_width: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "lower", _check_argument("lower", self.lower))
        object.__setattr__(self, "upper", _check_argument("upper", self.upper))
        if not self.lower > 0.0:
            raise SpecError(f"lower must be > 0 for a log-uniform prior, got {self.lower!r}",
                            field="lower", value=self.lower)
        _check_interval(self.lower, self.upper)
        object.__setattr__(self, "_log_width", math.log(self.upper / self.lower))

    @property
    def support(self):
        return (self.lower, self.upper)

    def _log_pdf_scalar(self, x):
        return -math.log(x) - math.log(self._log_width)

    def _log_pdf_array(self, x):
        return -np.log(x) - math.log(self._log_width)

    def _ppf_array(self, q):
        return np.minimum(self.lower * np.exp(q * self._log_width), self.upper)

    @property
    def mean(self):
        return (self.upper - self.lower) / self._log_width

    @property
    def sd(self):
        second_moment = (self.upper ** 2 - self.lower ** 2) / (2.0 * self._log_width)
        return math.sqrt(max(second_moment - self.mean ** 2, 0.0))

    def describe(self):
        return f"log-uniform on [{_number_text(self.lower)}, {_number_text(self.upper)}]"


@dataclass(frozen=True)
class NormalPrior(Prior):
    """Gaussian density with mean ``mu`` and standard deviation ``sigma``."""

    mu: float
    sigma: float
    dist: ClassVar[str] = "normal"
    arguments: ClassVar[tuple[str, ...]] = ("mu", "sigma")
    _log_norm: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "mu", _check_argument("mu", self.mu))
        object.__setattr__(self, "sigma", _check_argument("sigma", self.sigma))
        _check_sigma(self.sigma)
        object.__setattr__(self, "_log_norm", -math.log(self.sigma) - _LOG_SQRT_2PI)

    @property
    def support(self):
        return (-math.inf, math.inf)

    def _log_pdf_scalar(self, x):
        z = (x - self.mu) / self.sigma
        return self._log_norm - 0.5 * z * z

    def _log_pdf_array(self, x):
        z = (x - self.mu) / self.sigma
        return self._log_norm - 0.5 * z * z

    def _ppf_array(self, q):
        return self.mu + self.sigma * ndtri(q)

    def sample(self, rng, size=None):
        generator = np.random.default_rng(rng)
        draws = self.mu + self.sigma * generator.standard_normal(size=size)
        return _as_output(np.asarray(draws, dtype=float), size is None)

    @property
    def mean(self):
        return self.mu

    @property
    def sd(self):
        return self.sigma

    def describe(self):
        return f"normal, mean {_number_text(self.mu)}, sd {_number_text(self.sigma)}"


@dataclass(frozen=True)
class LogNormalPrior(Prior):
    """Log-normal density: ``log x`` is Gaussian with mean ``log(median)`` and sd ``sigma``."""

    median: float
    sigma: float
    dist: ClassVar[str] = "lognormal"
    arguments: ClassVar[tuple[str, ...]] = ("median", "sigma")
    _log_median: float = field(init=False, repr=False, compare=False)
    _log_norm: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "median", _check_argument("median", self.median))
        object.__setattr__(self, "sigma", _check_argument("sigma", self.sigma))
        if not self.median > 0.0:
            raise SpecError(f"median must be > 0 for a log-normal prior, got {self.median!r}",
                            field="median", value=self.median)
        _check_sigma(self.sigma)
        object.__setattr__(self, "_log_median", math.log(self.median))
        object.__setattr__(self, "_log_norm", -math.log(self.sigma) - _LOG_SQRT_2PI)

    @property
    def support(self):
        # x = 0 has zero density; log_pdf(0) is -inf through log(0).
        return (0.0, math.inf)

    def _log_pdf_scalar(self, x):
        if x == 0.0:
            return -math.inf
        log_x = math.log(x)
        z = (log_x - self._log_median) / self.sigma
        return self._log_norm - log_x - 0.5 * z * z

    def _log_pdf_array(self, x):
        log_x = np.log(x)
        z = (log_x - self._log_median) / self.sigma
        return np.where(x > 0.0, self._log_norm - log_x - 0.5 * z * z, -np.inf)

    def _ppf_array(self, q):
        return self.median * np.exp(self.sigma * ndtri(q))

    def sample(self, rng, size=None):
        generator = np.random.default_rng(rng)
        draws = self.median * np.exp(self.sigma * generator.standard_normal(size=size))
        return _as_output(np.asarray(draws, dtype=float), size is None)

    @property
    def mean(self):
        return self.median * math.exp(0.5 * self.sigma ** 2)

    @property
    def sd(self):
        return self.mean * math.sqrt(math.expm1(self.sigma ** 2))

    def describe(self):
        return (f"log-normal, median {_number_text(self.median)}, "
                f"sigma(log) {_number_text(self.sigma)}")


@dataclass(frozen=True)
class TruncNormalPrior(Prior):
    """Gaussian(mu, sigma) restricted to ``[lower, upper]`` and renormalised."""

    mu: float
    sigma: float
    lower: float
    upper: float
    dist: ClassVar[str] = "truncnormal"
    arguments: ClassVar[tuple[str, ...]] = ("mu", "sigma", "lower", "upper")
    _log_norm: float = field(init=False, repr=False, compare=False)
    _alpha: float = field(init=False, repr=False, compare=False)
    _beta: float = field(init=False, repr=False, compare=False)
    _mass: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in self.arguments:
            object.__setattr__(self, name, _check_argument(name, getattr(self, name)))
        _check_sigma(self.sigma)
        _check_interval(self.lower, self.upper)
        alpha = (self.lower - self.mu) / self.sigma
        beta = (self.upper - self.mu) / self.sigma
        log_mass = self._log_gauss_mass(alpha, beta)
        # The quantile function works with tail probabilities of the nearer bound: keep them normal
        # floats (the bound within about 37 sigma of mu).
        tail = float(ndtr(-abs(alpha) if alpha > 0.0 or beta < 0.0 else 0.0))
        if not (math.isfinite(log_mass) and log_mass > -690.0 and tail > 1e-300):
            raise SpecError(f"[lower, upper] = [{self.lower!r}, {self.upper!r}] holds too little "
                            f"probability of normal(mu={self.mu!r}, sigma={self.sigma!r}) to "
                            f"compute with (log probability {log_mass:.4g}); move the bounds "
                            "towards mu",
                            field="lower", value=self.lower)
        object.__setattr__(self, "_alpha", alpha)
        object.__setattr__(self, "_beta", beta)
        object.__setattr__(self, "_mass", math.exp(log_mass))
        object.__setattr__(self, "_log_norm", -math.log(self.sigma) - _LOG_SQRT_2PI - log_mass)

    @staticmethod
    def _log_gauss_mass(alpha: float, beta: float) -> float:
        """``log(Phi(beta) - Phi(alpha))``, accurate in either tail."""
        if alpha > 0.0:  # both in the right tail: use the mirror image
            alpha, beta = -beta, -alpha
        # Now alpha <= 0 or the interval straddles 0; Phi(beta) is not tiny when beta >= 0.
        log_high, log_low = float(log_ndtr(beta)), float(log_ndtr(alpha))
        return log_high + math.log1p(-math.exp(log_low - log_high))

    @property
    def support(self):
        return (self.lower, self.upper)

    def _log_pdf_scalar(self, x):
        z = (x - self.mu) / self.sigma
        return self._log_norm - 0.5 * z * z

    def _log_pdf_array(self, x):
        z = (x - self.mu) / self.sigma
        return self._log_norm - 0.5 * z * z

    def _ppf_array(self, q):
        if self._alpha > 0.0:  # right tail: work with survival probabilities for accuracy
            sf_low, sf_high = ndtr(-self._alpha), ndtr(-self._beta)
            z = -ndtri(sf_low - q * (sf_low - sf_high))
        else:
            cdf_low, cdf_high = ndtr(self._alpha), ndtr(self._beta)
            z = ndtri(cdf_low + q * (cdf_high - cdf_low))
        return np.clip(self.mu + self.sigma * z, self.lower, self.upper)

    @property
    def mean(self):
        return self.mu + self.sigma * self._pdf_difference() / self._mass

    def _pdf_difference(self) -> float:
        """``phi(alpha) - phi(beta)`` for the standard normal density ``phi``."""
        return _INV_SQRT_2PI * (math.exp(-0.5 * self._alpha ** 2)
                                - math.exp(-0.5 * self._beta ** 2))

    @property
    def sd(self):
        phi_alpha = _INV_SQRT_2PI * math.exp(-0.5 * self._alpha ** 2)
        phi_beta = _INV_SQRT_2PI * math.exp(-0.5 * self._beta ** 2)
        shift = (phi_alpha - phi_beta) / self._mass
        variance = 1.0 + (self._alpha * phi_alpha - self._beta * phi_beta) / self._mass - shift ** 2
        return self.sigma * math.sqrt(max(variance, 0.0))

    def describe(self):
        return (f"normal truncated to [{_number_text(self.lower)}, {_number_text(self.upper)}], "
                f"mu {_number_text(self.mu)}, sigma {_number_text(self.sigma)}")


#: The distributions by their spec name.
PRIOR_TYPES: dict[str, type[Prior]] = {
    kind.dist: kind for kind in (UniformPrior, LogUniformPrior, NormalPrior, LogNormalPrior,
                                 TruncNormalPrior)
}


def make_prior(table, where: str, *, file=None, default_lower: float | None = None,
               default_upper: float | None = None) -> Prior:
    """Build a prior from its spec table, e.g.
    ``{"dist": "lognormal", "median": 0.16, "sigma": 0.5}``.

    Parameters
    ----------
    table : dict
        The inline TOML table: ``dist`` and the distribution's arguments (see the module docstring).
    where : str
        The table's location in the spec, e.g. ``"parameters.k1.prior"``; errors name
        ``where + "." + key``.
    file : str or path-like, optional
        The spec file, for error messages.
    default_lower, default_upper : float, optional
        The parameter's ``min`` and ``max``, used for an omitted ``lower``/``upper`` of a
        ``uniform`` prior.

    Returns
    -------
    Prior

    Raises
    ------
    SpecError
        If the table is not a table, ``dist`` is missing or unknown, a key is not an argument of the
        distribution, a required argument is missing, an argument is not a finite number, or the
        arguments are invalid (``sigma <= 0``, ``lower >= upper``, log-uniform ``lower <= 0``,
        log-normal ``median <= 0``). The error names the file, the key and the value.
    """
    file = None if file is None else str(file)
    if not isinstance(table, dict):
        raise SpecError(f"a prior must be a table like {{ dist = \"lognormal\", median = 0.1, "
                        f"sigma = 0.5 }}, got {table!r}", file=file, field=where, value=table)
    if "dist" not in table:
        raise SpecError(f"missing required key 'dist'; one of {', '.join(PRIOR_TYPES)}", file=file,
                        field=f"{where}.dist", value=None)
    dist = table["dist"]
    if not isinstance(dist, str) or dist not in PRIOR_TYPES:
        raise SpecError(f"unknown prior distribution {dist!r}; allowed: {', '.join(PRIOR_TYPES)}",
                        file=file, field=f"{where}.dist", value=dist)
    kind = PRIOR_TYPES[dist]
    allowed = ("dist", *kind.arguments)
    for key, value in table.items():
        if key not in allowed:
            raise SpecError(f"unknown key {key!r} (= {value!r}) for a {dist} prior; allowed keys: "
                            f"{', '.join(allowed)}", file=file, field=f"{where}.{key}", value=value)
    arguments = {}
    defaults = {"lower": default_lower, "upper": default_upper} if dist == "uniform" else {}
    for name in kind.arguments:
        if name in table:
            value = table[name]
        elif defaults.get(name) is not None:
            value = defaults[name]
        else:
            raise SpecError(f"missing required argument {name!r} of a {dist} prior (arguments: "
                            f"{', '.join(kind.arguments)})", file=file, field=f"{where}.{name}",
                            value=None)
        arguments[name] = value
    try:
        return kind(**arguments)
    except SpecError as error:
        raise SpecError(error.message, file=file, field=f"{where}.{error.field}",
                        value=error.value) from None
