"""The naive numerical solution of the twitch model, kept as an independent check and as a baseline.

This module deliberately does what the paper did (Neidhard-Doll et al. 2004, section 2.2: MATLAB
``ode45`` on ``tspan = [0 400]`` ms, features read off the plotted output): it integrates the three
differential equations numerically with :func:`scipy.integrate.solve_ivp` and reads the twitch
features off a sampled time grid. It is *not* how twitchfit computes anything;
:mod:`twitchfit.model.closed_form` and :mod:`twitchfit.model.features` use the exact solution and
root finding. It exists for two reasons:

- as an independent reference for the exact solution (with tight tolerances, e.g.
  ``method="DOP853"``, ``rtol=1e-12``), and
- as the baseline a line-by-line port of the paper's MATLAB script would be (``method="RK45"`` with
  the ``ode45`` default tolerances ``rtol=1e-3``, ``atol=1e-6``, features read on a 0.1 ms grid), to
  show what the grid reading does to the features and how much slower it is
  (``benchmarks/bench_features.py``).

Time is in ms and rates in 1/ms. The model, with ``P(0) = p0`` and ``C(0) = F(0) = 0``::

    P' = -k1 P,   C' = k1_star P - k2 C,   F' = k2_star C - k3 F
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ParameterError
from .closed_form import validate_parameters
from .parameters import PAPER_PARAMETERS, PARAMETER_NAMES

#: Integrators of :func:`scipy.integrate.solve_ivp` that take a Jacobian.
_IMPLICIT_METHODS = ("Radau", "BDF", "LSODA")
#: Span of the paper's MATLAB script (``tspan = [0 400]``), ms.
PAPER_SCRIPT_T_MAX = 400.0
#: Grid step the paper's features are read on, ms.
PAPER_SCRIPT_DT = 0.1


def _scalar_parameters(k1, k1_star, k2, k2_star, k3, p0):
    """Validate one parameter set (scalars) and return it as a tuple of floats in PARAMETER_NAMES
    order."""
    values = dict(zip(PARAMETER_NAMES, (k1, k1_star, k2, k2_star, k3, p0)))
    for name, value in values.items():
        if np.ndim(value) != 0:
            raise ParameterError("the reference solver takes one parameter set (scalars)",
                                 field=name, value=value)
    checked = validate_parameters(**values)
    return tuple(float(checked[name]) for name in PARAMETER_NAMES)


def _system_matrix(k1, k1_star, k2, k2_star, k3):
    """The constant matrix ``A`` of ``x' = A x`` for ``x = (P, C, F)``, 1/ms."""
    return np.array([[-k1, 0.0, 0.0],
                     [k1_star, -k2, 0.0],
                     [0.0, k2_star, -k3]])


def _check_tolerances(method, rtol, atol):
    if not isinstance(method, str):
        raise ParameterError("must be the name of a solve_ivp method", field="method", value=method)
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ParameterError(f"must be a finite positive number, got {value!r}", field=name,
                                 value=value)


def _integrate(times, matrix, p0, method, rtol, atol):
    """States at the sorted, non-negative ``times`` (ms); returns an array of shape (3, n)."""
    t_end = float(times[-1])
    initial = np.array([p0, 0.0, 0.0])
    if t_end == 0.0:
        return np.repeat(initial[:, None], times.shape[0], axis=1)
    # Radau and BDF take the constant Jacobian as an array; LSODA only as a function.
    options = {"jac": (lambda _t, _x: matrix) if method == "LSODA" else matrix} \
        if method in _IMPLICIT_METHODS else {}
    solution = solve_ivp(lambda _t, x: matrix @ x, (0.0, t_end), initial, method=method,
                         t_eval=times, rtol=rtol, atol=atol, **options)
    if not solution.success:
        raise ParameterError(f"solve_ivp failed: {solution.message}", field="method", value=method)
    return solution.y


def solve_ode(t, k1, k1_star, k2, k2_star, k3, p0=1.0, method="RK45", rtol=1e-3, atol=1e-6):
    """Integrate the model numerically with :func:`scipy.integrate.solve_ivp`.

    The naive approach, kept as an independent check of
    :func:`twitchfit.model.closed_form.simulate`: its accuracy is whatever the integrator's
    tolerances give (the defaults are MATLAB ``ode45``'s, so roughly three significant digits), not
    the exact solution's.

    Parameters
    ----------
    t : array_like, shape (n,), ms
        Times after the stimulus, in any order; before the stimulus (``t < 0``) all states are zero.
    k1, k1_star, k2, k2_star, k3 : float, 1/ms
        Rates of the model.
    p0 : float
        Initial permeability.
    method : str
        A :func:`scipy.integrate.solve_ivp` method (``"RK45"`` is ``ode45``'s Dormand-Prince pair;
        ``"DOP853"`` or ``"Radau"`` with tight tolerances for a reference solution).
    rtol, atol : float
        Relative and absolute tolerances of the integrator.

    Returns
    -------
    pandas.DataFrame
        Columns ``t`` (ms), ``P``, ``C``, ``F``, one row per time, in the order given.

    Raises
    ------
    ParameterError
        If a parameter is not a finite positive scalar, a time is not finite, the times are not
        one-dimensional, a tolerance is not positive, or the integrator fails.
    """
    k1, k1_star, k2, k2_star, k3, p0 = _scalar_parameters(k1, k1_star, k2, k2_star, k3, p0)
    _check_tolerances(method, rtol, atol)
    try:
        time = np.atleast_1d(np.asarray(t, dtype=np.float64))
    except (TypeError, ValueError):
        raise ParameterError(f"times must be numbers, got {t!r}", field="t", value=t) from None
    if time.ndim != 1:
        raise ParameterError("times must be one-dimensional", field="t", value=time.shape)
    if not np.isfinite(time).all():
        bad = float(time[~np.isfinite(time)][0])
        raise ParameterError(f"times must be finite numbers, got {bad!r}", field="t", value=bad)
    values = np.zeros((3, time.shape[0]))
    after = np.flatnonzero(time >= 0.0)
    if after.size:
        # solve_ivp needs t_eval increasing
        distinct, where = np.unique(time[after], return_inverse=True)
        values[:, after] = _integrate(distinct, _system_matrix(k1, k1_star, k2, k2_star, k3), p0,
                                      method, rtol, atol)[:, where.ravel()]
    import pandas as pd  # here, not at the top: the command line starts faster

    return pd.DataFrame({"t": time, "P": values[0], "C": values[1], "F": values[2]})


def _read_features(grid, force):
    """``(t_c, t_half, f_peak)`` read off sampled force the way the paper did; t_half NaN if not
    reached."""
    peak_index = int(np.argmax(force))
    f_peak = float(force[peak_index])
    t_c = float(grid[peak_index])
    below = np.flatnonzero(force[peak_index:] <= 0.5 * f_peak)
    if below.size == 0:
        return t_c, math.nan, f_peak
    return t_c, float(grid[peak_index + below[0]]) - t_c, f_peak


def features_from_grid(k1, k1_star, k2, k2_star, k3, p0=1.0, t_max=None, dt=PAPER_SCRIPT_DT,
                       method="RK45", rtol=1e-3, atol=1e-6):
    """Twitch features read off a numerically integrated force sampled on a regular grid.

    Deliberately the naive approach of the paper: integrate with ``solve_ivp``, sample ``F`` at
    ``t = 0, dt, 2 dt, ...``, take the contraction time as the grid time of the largest sample
    (argmax) and the half-relaxation point as the first grid time after it at which
    ``F <= F_peak / 2``. Every feature is therefore quantised to ``dt`` (0.1 ms by default) on top
    of the integrator's error; compare :func:`twitchfit.model.features.twitch_features`, which is
    exact to double precision.

    Parameters
    ----------
    k1, k1_star, k2, k2_star, k3 : float, 1/ms
        Rates of the model.
    p0 : float
        Initial permeability.
    t_max : float, optional, ms
        End of the grid. By default ``4 (1/k1 + 1/k2 + 1/k3)`` (four mean durations of the cascade,
        always past the half-relaxation point), doubled until the half-relaxation point is on the
        grid. When given and too short, ``t_half`` is NaN.
    dt : float, ms
        Grid step.
    method, rtol, atol
        Integrator and tolerances, as in :func:`solve_ode` (defaults: MATLAB ``ode45``'s).

    Returns
    -------
    t_c : float, ms
        Grid time of the largest force sample.
    t_half : float, ms
        First grid time after the peak with ``F <= F_peak / 2``, minus ``t_c``; NaN if not reached.
    f_peak : float, model force units
        Largest force sample.

    Raises
    ------
    ParameterError
        If a parameter, ``t_max``, ``dt`` or a tolerance is not a finite positive number, or the
        integrator fails.
    """
    k1, k1_star, k2, k2_star, k3, p0 = _scalar_parameters(k1, k1_star, k2, k2_star, k3, p0)
    _check_tolerances(method, rtol, atol)
    for name, value in (("dt", dt), ("t_max", 1.0 if t_max is None else t_max)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ParameterError(f"must be a finite positive number of ms, got {value!r}",
                                 field=name, value=value)
    matrix = _system_matrix(k1, k1_star, k2, k2_star, k3)
    automatic = t_max is None
    end = 4.0 * (1.0 / k1 + 1.0 / k2 + 1.0 / k3) if automatic else float(t_max)
    while True:
        # Grid times as exact multiples i * dt (no accumulated rounding), up to the first
        # one >= end.
        grid = dt * np.arange(math.ceil(end / dt - 1e-9) + 1)
        force = _integrate(grid, matrix, p0, method, rtol, atol)[2]
        features = _read_features(grid, force)
        if not automatic or math.isfinite(features[1]):
            return features
        end *= 2.0


def paper_script_features():
    """Features the paper's MATLAB script would give, emulated: ``(t_c, t_half, f_peak)``.

    :func:`features_from_grid` at :data:`twitchfit.model.parameters.PAPER_PARAMETERS` on
    ``tspan = [0, 400]`` ms with ``ode45``-like settings (``RK45``, ``rtol=1e-3``, ``atol=1e-6``)
    read on a 0.1 ms grid. SciPy's step-size control is not MATLAB's, so this is an emulation of the
    procedure, not a bit-for-bit replay.

    Returns
    -------
    tuple of float
        ``t_c`` (ms), ``t_half`` (ms), ``f_peak`` (model force units).
    """
    p = PAPER_PARAMETERS
    return features_from_grid(p.k1, p.k1_star, p.k2, p.k2_star, p.k3, p.p0,
                              t_max=PAPER_SCRIPT_T_MAX,
                              dt=PAPER_SCRIPT_DT, method="RK45", rtol=1e-3, atol=1e-6)


__all__ = ["PAPER_SCRIPT_DT", "PAPER_SCRIPT_T_MAX", "features_from_grid", "paper_script_features",
           "solve_ode"]
