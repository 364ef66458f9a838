"""Stage 1: weighted least squares with lmfit, seeded multi-start, and identifiability at the
optimum.

The fit minimises the weighted residuals of the targets only (no prior), in the fitting coordinates
of :mod:`twitchfit.fit.problem` (log for positive parameters). Starts: the spec's values, then
``n_starts - 1`` points drawn from the priors with the spec's seed. Among starts that reach the same
chi-square (within 1e-9 relative), the one with the highest prior density is kept: where the data
leave a direction undetermined, that puts the optimum where the prior says the answer is.

Identifiability: the singular values ``s`` of the weighted Jacobian ``d residuals / d u`` at the
optimum. A direction with ``1/s > 1`` is one the data constrain to worse than a factor e (one unit
of log): it is reported as not determined by the data, with its weights on the parameters. Where
there are fewer residuals than varied parameters, the missing singular values are zero.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import lmfit
import numpy as np

from ..errors import FitError
from ..files import finite_or_none
from .heterogeneity import HETEROGENEITY, least_squares_value
from .problem import Problem

#: 1/s above this (in log units) means the data do not determine a direction.
UNDETERMINED_SD = 1.0
#: Starts whose chi-square differ by less than this (absolute + relative) count as equally good.
_TIE = 1e-9
_TIE_ABSOLUTE = 1e-6
#: Refits at most this many times while the noise estimate settles.
_NOISE_ITERATIONS = 10


@dataclass(frozen=True)
class LeastSquaresResult:
    """The least-squares optimum and its statistics.

    Attributes
    ----------
    names : tuple of str
        Varied parameters.
    values : ndarray, shape (ndim,)
        Best-fit natural values.
    stderr : ndarray, shape (ndim,)
        Standard errors in natural units from the covariance ``(J^T J)^-1`` of the weighted
        residuals at the optimum (delta method from the fitting coordinate); NaN where the Jacobian
        is singular (a direction the data do not determine). The noise level's is
        ``sigma / sqrt(2 n)``.
    coordinates : ndarray, shape (ndim,)
        Best fit in fitting coordinates.
    correlations : ndarray, shape (ndim, ndim)
        Correlations of the fitting coordinates (NaN if not estimated).
    chisqr, redchi, aic, bic : float
        Of the weighted residuals at the optimum, with lmfit's definitions
        (``aic = n log(chisqr/n) + 2 k``, ``bic = n log(chisqr/n) + log(n) k``, k the fitted
        parameters); ``redchi`` is NaN where there are no degrees of freedom. Where the noise level
        is fitted, it is the rms of the trace residuals and these statistics use it.
    n_data, n_varied : int
    n_starts : int
    start_chisqr : tuple of float
        Chi-square reached from each start.
    success : bool
    message : str
    method : str
    residuals : ndarray
        Weighted residuals at the optimum.
    identifiability : dict
        Plain-JSON analysis of the weighted Jacobian (see module docstring).
    residual_diagnostics : tuple of dict
        Per trace, the residual autocorrelation and Ljung-Box test at the optimum
        (:func:`residual_diagnostics`).
    log_likelihood : float
        The full log-likelihood of all targets at the optimum under the fit's noise model
        (:meth:`twitchfit.fit.problem.Problem.log_likelihood`, natural log; the noise level at its
        estimate). Unlike ``aic``/``bic`` it compares across noise models (AIC and BIC of
        :mod:`twitchfit.results.compare` are built on it).
    """

    names: tuple
    values: np.ndarray
    stderr: np.ndarray
    coordinates: np.ndarray
    correlations: np.ndarray
    chisqr: float
    redchi: float
    aic: float
    bic: float
    n_data: int
    n_varied: int
    n_starts: int
    start_chisqr: tuple
    success: bool
    message: str
    method: str
    residuals: np.ndarray
    identifiability: dict
    residual_diagnostics: tuple = ()
    log_likelihood: float = math.nan

    def moved_to(self, coordinates, values) -> "LeastSquaresResult":
        """The same optimum with some parameters the data do not see moved to ``coordinates``
        (natural ``values``): every statistic of the fit is kept (it does not depend on them) and
        a moved parameter's standard error is NaN (least squares did not estimate it)."""
        coordinates = np.asarray(coordinates, dtype=float)
        moved = coordinates != self.coordinates
        return replace(self, coordinates=coordinates, values=np.asarray(values, dtype=float),
                       stderr=np.where(moved, np.nan, self.stderr))

    def summary(self) -> dict:
        """Plain-JSON form (NaN as None)."""
        return {
            "parameters": {name: {"value": finite_or_none(v), "stderr": finite_or_none(s)}
                           for name, v, s in zip(self.names, self.values, self.stderr)},
            "correlations": {a: {b: finite_or_none(self.correlations[i, j])
                                 for j, b in enumerate(self.names)}
                             for i, a in enumerate(self.names)},
            "chisqr": finite_or_none(self.chisqr), "redchi": finite_or_none(self.redchi),
            "aic": finite_or_none(self.aic),
            "bic": finite_or_none(self.bic), "n_data": self.n_data, "n_varied": self.n_varied,
            "n_starts": self.n_starts,
            "start_chisqr": [finite_or_none(c) for c in self.start_chisqr],
            "success": self.success, "message": self.message, "method": self.method,
            "log_likelihood": finite_or_none(self.log_likelihood),
            **({"residual_diagnostics": list(self.residual_diagnostics)}
               if self.residual_diagnostics else {}),
        }


#: Varied parameters least squares holds fixed: the noise level (estimated from the residuals)
#: and the between-study heterogeneity of features targets, whose parameter-dependent sd
#: standardised residuals cannot carry (held at its prior median,
#: :func:`twitchfit.fit.heterogeneity.least_squares_value`).
_HELD = ("noise_sd", HETEROGENEITY)


def _lmfit_parameters(problem: Problem, start) -> lmfit.Parameters:
    """lmfit parameters ``u0, u1, ...`` in fitting coordinates; the noise level is held fixed."""
    params = lmfit.Parameters()
    for j, p in enumerate(problem.varied):
        lower, upper = p.coordinate_bounds
        value = float(np.clip(start[j], lower, upper))
        params.add(f"u{j}", value=value, min=lower, max=upper, vary=p.name not in _HELD)
    return params


def _coordinates(params: lmfit.Parameters, n: int) -> np.ndarray:
    return np.array([params[f"u{j}"].value for j in range(n)], dtype=float)


def _start_points(problem: Problem, n_starts: int, seed) -> np.ndarray:
    rng = np.random.default_rng(seed)
    first = problem.initial_coordinates()
    if HETEROGENEITY in problem.varied_names:  # the spec's value too gives way to the median
        j = problem.varied_names.index(HETEROGENEITY)
        value = least_squares_value(problem.varied[j])
        first[j] = math.log(value) if problem.varied[j].log_scale else value
    starts = [first]
    attempts = 0
    while len(starts) < n_starts and attempts < 1000 * n_starts:
        attempts += 1
        theta = np.empty(problem.ndim)
        for j, p in enumerate(problem.varied):
            if p.name == "noise_sd":
                theta[j] = p.value  # held fixed by least squares (estimated from the residuals)
            elif p.name == HETEROGENEITY:
                theta[j] = least_squares_value(p)  # held fixed at its prior median
            elif p.prior is not None:
                theta[j] = float(p.prior.sample(rng))
            else:
                theta[j] = rng.uniform(p.min, p.max)
        theta = _sort_ordered(problem, theta)
        if problem.inside(theta[None, :])[0]:
            starts.append(problem.to_coordinates(theta))
    return np.array(starts)


def _order_is_symmetry(problem: Problem) -> bool:
    """Whether permuting the ordered rates leaves every target's model unchanged.

    The model declares, per signal, the parameters whose permutations leave its shape unchanged
    (:attr:`twitchfit.model.base.TwitchModel.symmetric`); the order is a symmetry when every fitted
    signal is symmetric in all the ordered parameters.
    """
    ordered = set(problem.order)
    if len(ordered) < 2:
        return False
    signals = {trace.kind for trace in problem.traces} | ({"force"} if problem.features else set())
    symmetric = problem.model.symmetric
    return all(ordered <= symmetric.get(signal, frozenset()) for signal in signals or {"force"})


def _sort_ordered(problem: Problem, theta) -> np.ndarray:
    """Rearrange the ordered rates into the constraint's order where that is an exact symmetry.

    The rearranged point fits exactly as well (see :func:`_order_is_symmetry`); it is kept only if
    it also lies inside every parameter's own bounds. Otherwise ``theta`` is returned unchanged.
    """
    theta = np.array(theta, dtype=float)
    if not _order_is_symmetry(problem):
        return theta
    names = problem.varied_names
    positions = [names.index(name) for name in problem.order if name in names]
    if len(positions) != len(problem.order):
        return theta
    candidate = theta.copy()
    candidate[positions] = np.sort(theta[positions])[::-1]
    return candidate if problem.inside(candidate[None, :])[0] else theta


def _fitted_columns(problem: Problem) -> list[int]:
    """Indices of the varied parameters that least squares fits (all but the noise level)."""
    return [j for j, name in enumerate(problem.varied_names) if name not in _HELD]


def _jacobian(problem: Problem, coordinates, noise_sd) -> np.ndarray:
    """Central-difference Jacobian of the weighted residuals in fitting coordinates.

    Columns are the parameters least squares fits (:func:`_fitted_columns`); the noise level does
    not change the weighted residuals' shape and is estimated from their rms instead.
    """
    columns = []
    for j in _fitted_columns(problem):
        step = 1e-6 * max(1.0, abs(coordinates[j]))
        plus = coordinates.copy()
        minus = coordinates.copy()
        plus[j] += step
        minus[j] -= step
        r_plus = problem.residuals(problem.to_natural(plus), noise_sd)
        r_minus = problem.residuals(problem.to_natural(minus), noise_sd)
        columns.append((r_plus - r_minus) / (2.0 * step))
    return np.stack(columns, axis=1)


def _prior_scale(parameter) -> float:
    """The prior sd of a parameter fitted on its natural scale (1 where there is none or it is
    infinite)."""
    sd = getattr(parameter.prior, "sd", None) if parameter.prior is not None else None
    return float(sd) if sd is not None and math.isfinite(sd) and sd > 0 else 1.0


def identifiability(problem: Problem, coordinates, noise_sd=None, jacobian=None) -> dict:
    """Singular-value analysis of the weighted Jacobian at ``coordinates`` (plain JSON).

    Returns
    -------
    dict
        ``singular_values`` (descending, padded with zeros to ndim), ``condition_number``,
        ``determined_sd`` (1/s, the log-unit spread each direction is determined to),
        ``directions`` (each with its singular value, ``sd_log`` and parameter ``weights``),
        ``undetermined`` (the directions with ``sd_log > 1``), ``rank`` and per-parameter
        ``parameters[name] = {"determined_by_data": bool, "undetermined_weight": w}`` where ``w`` is
        the squared length of the parameter's axis projected on the undetermined subspace (0 = fully
        determined, 1 = fully undetermined).
    """
    names = tuple(problem.varied_names[j] for j in _fitted_columns(problem))
    if jacobian is None:
        jacobian = _jacobian(problem, np.asarray(coordinates, dtype=float), noise_sd)
    # Parameters fitted as they are (onset, baseline) are measured in their prior sd, so that "1"
    # means the same for every direction: no better determined than the prior's own spread.
    units = np.array([1.0 if problem.varied[j].log_scale else _prior_scale(problem.varied[j])
                      for j in _fitted_columns(problem)])
    jacobian = jacobian * units
    # The thin SVD: U is n_data x ndim, not n_data x n_data (3.2 GB for a 20,000-sample window).
    # With fewer data than parameters the full V is needed for the null space (U is small then).
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=jacobian.shape[0] < jacobian.shape[1])
    s = np.zeros(len(names))
    s[: singular.size] = singular
    with np.errstate(divide="ignore"):
        sd_log = np.where(s > 0, 1.0 / s, np.inf)
    directions = []
    for i in range(len(names)):
        weights = {name: float(w) for name, w in zip(names, vt[i])}
        directions.append({"singular_value": float(s[i]),
                           "sd_log": None if not math.isfinite(sd_log[i]) else float(sd_log[i]),
                           "weights": weights})
    undetermined_mask = sd_log > UNDETERMINED_SD
    null_basis = vt[undetermined_mask]
    per_parameter = {}
    for j, name in enumerate(names):
        weight = float(np.sum(null_basis[:, j] ** 2)) if null_basis.size else 0.0
        per_parameter[name] = {"determined_by_data": weight < 0.5, "undetermined_weight": weight}
    smax = float(s.max()) if s.size else 0.0
    smin = float(s.min()) if s.size else 0.0
    return {
        "singular_values": [float(v) for v in s],
        "condition_number": None if smin <= 0 else smax / smin,
        "rank": int(np.sum(s > smax * 1e-10)) if smax > 0 else 0,
        "n_data": int(jacobian.shape[0]),
        "threshold_sd_log": UNDETERMINED_SD,
        "directions": directions,
        "undetermined": [d for d, bad in zip(directions, undetermined_mask) if bad],
        "parameters": per_parameter,
        "explanation": ("directions in log-parameter space (onset and baseline in units of their "
                        "prior sd) that the data determine to within sd_log = 1/s; sd_log > 1 (a "
                        "factor e, or one prior sd) means the data leave that direction to the "
                        "prior"),
    }


def _covariance(problem: Problem, theta, jacobian):
    """Standard errors (natural units) and correlations (fitting coordinates) from the Jacobian.

    ``cov(u) = (J^T J)^-1`` for residuals weighted by their spreads; NaN everywhere when ``J^T J``
    is singular (a direction the data do not determine), as lmfit does. The noise level gets NaN
    here.
    """
    columns = _fitted_columns(problem)
    n = problem.ndim
    stderr = np.full(n, math.nan)
    correlations = np.full((n, n), math.nan)
    if jacobian.shape[0] < jacobian.shape[1]:
        return stderr, correlations
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
    if singular.size == 0 or singular.min() <= singular.max() * 1e-10:
        return stderr, correlations
    covariance = (vt.T / singular ** 2) @ vt
    sd_u = np.sqrt(np.diag(covariance))
    for position, j in enumerate(columns):
        p = problem.varied[j]
        stderr[j] = abs(theta[j]) * sd_u[position] if p.log_scale else sd_u[position]
    correlations[np.ix_(columns, columns)] = covariance / np.outer(sd_u, sd_u)
    return stderr, correlations


def _best_start(problem: Problem, starts, noise_sd, method):
    """Minimise from every start; return the best lmfit result and the chi-square of each start.

    Among starts whose chi-square ties (absolute 1e-6 plus relative 1e-9), the one with the highest
    prior density wins (evaluated after rearranging the ordered rates, as the result will be).
    """
    def residual(params):
        return problem.residuals(problem.to_natural(_coordinates(params, problem.ndim)), noise_sd)

    best = None
    start_chisqr = []
    for start in starts:
        try:
            with warnings.catch_warnings(), np.errstate(invalid="ignore"):
                # lmfit warns when the covariance of an undetermined direction is negative or
                # singular; the identifiability analysis reports that properly.
                warnings.simplefilter("ignore", RuntimeWarning)
                result = lmfit.minimize(residual, _lmfit_parameters(problem, start), method=method,
                                        scale_covar=False)
        except (ValueError, FloatingPointError):
            start_chisqr.append(math.nan)
            continue
        chisqr = float(np.sum(residual(result.params) ** 2))
        start_chisqr.append(chisqr)
        theta = _sort_ordered(problem,
                              problem.to_natural(_coordinates(result.params, problem.ndim)))
        prior = float(problem.log_prior(theta[None, :])[0])
        if best is None:
            best = (chisqr, prior, result)
            continue
        tie = abs(chisqr - best[0]) <= _TIE_ABSOLUTE + _TIE * max(chisqr, best[0])
        if (not tie and chisqr < best[0]) or (tie and prior > best[1]):
            best = (chisqr, prior, result)
    if best is None:
        raise FitError(f"no least-squares start succeeded ({len(start_chisqr)} tried with "
                       f"{method})",
                       field="least_squares.method", value=method)
    return best[2], tuple(start_chisqr)


def _noise_estimate(problem: Problem, theta) -> float:
    """Rms residual (signal units) of the traces that fit their noise level (for AR(1) and AR(p)
    traces of the whitened residuals, whose sd is the innovation sd ``noise_sd``)."""
    if all(trace.noise == "white" for trace in problem.traces):
        full = problem.full_parameters(np.asarray(theta)[None, :])
        squares = [(problem.predicted_trace(full, trace)[0] - trace.signal) ** 2
                   for trace in problem.traces if trace.noise_sd is None]
    else:
        residuals = problem.trace_residuals(np.asarray(theta)[None, :], whitened=True)
        squares = [residuals[trace.label][0] ** 2
                   for trace in problem.traces if trace.noise_sd is None]
    return float(np.sqrt(np.mean(np.concatenate(squares))))


def residual_diagnostics(problem: Problem, theta) -> list[dict]:
    """Residual autocorrelation and the Ljung-Box test of every trace, at one parameter set.

    The test is on the residuals the chosen noise model says are independent: the raw residuals
    for white noise, the whitened ones (innovations) for AR(1) and AR(p) noise (the AR(p)
    coefficients come from the pre-stimulus segment, not from these residuals, so they take no
    degrees of freedom). A small p-value means
    correlation the noise model does not describe, and intervals too narrow.

    Parameters
    ----------
    problem : Problem
    theta : array_like, shape (ndim,)
        Natural values of the varied parameters (the least-squares optimum).

    Returns
    -------
    list of dict
        Plain JSON, one per trace: ``target``, ``noise_model``, ``n``, ``raw_autocorrelation``
        (lags 1..h of data minus model), ``ljung_box`` (:func:`twitchfit.fit.noise.ljung_box` of
        the model's independent residuals, ``statistic``, ``dof``, ``p_value``, ``max_lag``,
        ``autocorrelation``), ``alpha`` and ``passed`` (p >= alpha).
    """
    from .noise import LJUNG_BOX_ALPHA, autocorrelation, default_max_lag, ljung_box

    theta = np.asarray(theta, dtype=float)[None, :]
    raw = problem.trace_residuals(theta, whitened=False)
    white = problem.trace_residuals(theta, whitened=True)
    fitted_ar1 = "noise_ar1" in problem.varied_names
    out = []
    for trace in problem.traces:
        residuals = white[trace.label][0]
        n = residuals.size
        if n < 3:
            continue
        lags = default_max_lag(n)
        test = ljung_box(residuals, lags, n_fitted=int(trace.noise == "ar1" and fitted_ar1))
        test = {key: (finite_or_none(v) if isinstance(v, float) else v)
                for key, v in test.items()}
        test["autocorrelation"] = [finite_or_none(v) for v in test["autocorrelation"]]
        out.append({
            "target": trace.label, "noise_model": trace.noise, "n": int(n),
            "residuals": ("data minus model" if trace.noise == "white"
                          else "whitened (innovations)"),
            "raw_autocorrelation": [finite_or_none(float(v))
                                    for v in autocorrelation(raw[trace.label][0], lags)],
            "ljung_box": test, "alpha": LJUNG_BOX_ALPHA,
            "passed": bool(test["p_value"] is None or test["p_value"] >= LJUNG_BOX_ALPHA)})
    return out


def fit_least_squares(problem: Problem, method: str = "least_squares", n_starts: int = 8,
                      seed=1, start=None) -> LeastSquaresResult:
    """Stage 1: the weighted least-squares fit of the targets.

    Parameters
    ----------
    problem : Problem
    method : str
        An lmfit method name (``least_squares``, ``leastsq``, ``nelder``, ...).
    n_starts : int
        Number of starts: the spec's values, then seeded draws from the priors.
    seed : int
        Seed of the start draws.
    start : array_like, shape (ndim,), optional
        Fitting coordinates of the only start (e.g. an earlier optimum, for a bootstrap refit):
        replaces the spec's values and the seeded draws (``n_starts`` and ``seed`` are then
        unused), and its noise level is the first held fixed.

    Returns
    -------
    LeastSquaresResult
    """
    if problem.ndim == 0:
        raise FitError("nothing to fit: no parameter varies", field="parameters", value=None)
    noise_index = (problem.varied_names.index("noise_sd") if "noise_sd" in problem.varied_names
                   else None)
    noise_sd = float(problem.varied[noise_index].value) if noise_index is not None else None
    if start is None:
        starts = _start_points(problem, n_starts, seed)
    else:
        starts = np.asarray(start, dtype=float)[None, :]
        if noise_index is not None:
            noise_sd = float(problem.to_natural(starts[0])[noise_index])
    result, start_chisqr = _best_start(problem, starts, noise_sd, method)
    theta = problem.to_natural(_coordinates(result.params, problem.ndim))
    if noise_index is not None:
        # Least squares holds the noise level fixed; it is re-estimated as the rms residual of the
        # traces that fit it, and the fit repeated until the estimate settles (it matters where
        # other targets with stated spreads share the fit).
        for _ in range(_NOISE_ITERATIONS):
            estimate = _noise_estimate(problem, theta)
            settled = abs(estimate - noise_sd) <= 1e-3 * noise_sd
            noise_sd = estimate
            if settled:
                break
            result, _ = _best_start(problem, problem.to_coordinates(theta)[None, :], noise_sd,
                                    method)
            theta = problem.to_natural(_coordinates(result.params, problem.ndim))
        theta[noise_index] = noise_sd
    # Rearrange the ordered rates into the constraint's order where that is an exact symmetry.
    theta = _sort_ordered(problem, theta)
    coordinates = problem.to_coordinates(theta)
    final_noise = theta[noise_index] if noise_index is not None else None
    residuals = problem.residuals(theta, noise_sd=final_noise)
    n_data = residuals.size
    jacobian = _jacobian(problem, coordinates, final_noise)
    stderr, correlations = _covariance(problem, theta, jacobian)
    if noise_index is not None:
        # Standard error of a Gaussian sd estimated from n residuals.
        n_trace = sum(t.signal.size for t in problem.traces if t.noise_sd is None)
        stderr[noise_index] = theta[noise_index] / math.sqrt(2.0 * n_trace)
    chisqr = float(np.sum(residuals ** 2))
    n_fitted = len(_fitted_columns(problem))
    nfree = n_data - n_fitted
    return LeastSquaresResult(
        names=problem.varied_names,
        values=theta,
        stderr=stderr,
        coordinates=coordinates,
        correlations=correlations,
        chisqr=chisqr,
        redchi=chisqr / nfree if nfree > 0 else math.nan,
        aic=float(n_data * math.log(max(chisqr, 1e-300) / n_data) + 2 * n_fitted),
        bic=float(n_data * math.log(max(chisqr, 1e-300) / n_data) + math.log(n_data) * n_fitted),
        n_data=n_data,
        n_varied=problem.ndim,
        n_starts=len(start_chisqr),
        start_chisqr=tuple(start_chisqr),
        success=bool(result.success),
        message=str(result.message),
        method=method,
        residuals=residuals,
        identifiability=identifiability(problem, coordinates, final_noise, jacobian),
        residual_diagnostics=tuple(residual_diagnostics(problem, theta)),
        log_likelihood=float(problem.log_likelihood(theta[None, :])[0]),
    )
