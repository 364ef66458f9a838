"""The closed-form solution of the biomimetic twitch model.

The model (Neidhard-Doll et al. 2004, eqs. 27, 30-32), time in ms and rates in 1/ms::

    P' = -k1 P,                 P(0) = p0      (SR calcium permeability)
    C' = k1_star P - k2 C,      C(0) = 0       (free calcium)
    F' = k2_star C - k3 F,      F(0) = 0       (force)

is solved exactly with divided differences of the exponential function, evaluated at the points
``x_i = -k_i t``::

    P(t) = p0 exp(-k1 t)
    C(t) = p0 k1_star t e[x1, x2]
    F(t) = p0 k1_star k2_star t**2 e[x1, x2, x3]

Written as a sum of exponentials over products of rate differences, the same solution divides by
zero where two rates are equal and loses all its digits where they nearly are. Here ``e[x1, x2]`` is
``exp(max) * phi1(difference)`` with ``phi1(z) = expm1(z) / z``, and ``e[x1, x2, x3]`` is either the
divided-difference recurrence (when the points spread by at least one unit, where it loses at most a
few ulps) or a Taylor series about the points' mean in complete homogeneous symmetric polynomials
(McCurdy, Ng & Parlett, Math. Comp. 43, 1984), which is exact at coinciding rates. The relative
error of P, C and F is a few 1e-16 times ``max(1, k t)``.

The scalar kernels are compiled with numba: a batch of 32 parameter sets (an emcee ensemble) is
evaluated in microseconds, which NumPy's per-call overhead cannot reach. This module holds only
mathematics: no fitting, no I/O, no plotting.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:  # pandas is imported where a DataFrame is built (faster start-up)
    import pandas as pd

from ..checks import check_positive_array, not_positive_message, number_array
from ..errors import ParameterError
from .parameters import PARAMETER_NAMES, resolve_parameters

#: Spread of the points below which e[x1, x2, x3] is summed as a Taylor series.
SERIES_SPREAD = 1.0
#: Terms of that series: with points within 2/3 of their mean the truncation error is below 1e-16.
_SERIES_TERMS = 17


@numba.njit(cache=True, inline="always")
def phi1(z):
    """``(exp(z) - 1) / z`` for ``z <= 0``, with its limit 1 at ``z = 0``."""
    if z == 0.0:
        return 1.0
    return math.expm1(z) / z


@numba.njit(cache=True, inline="always")
def sort3_descending(a, b, c):
    """Return ``a, b, c`` sorted so that the first is the largest (exact: no arithmetic)."""
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
    if a < b:
        a, b = b, a
    return a, b, c


@numba.njit(cache=True)
def scaled_dd2(ka, kb, t):
    """Scaled divided difference ``e[-ka t, -kb t] * exp(min(ka, kb) t)``.

    Parameters
    ----------
    ka, kb : float
        Rates, 1/ms, positive.
    t : float
        Time, ms, non-negative.
    """
    return phi1(-abs(ka - kb) * t)


@numba.njit(cache=True)
def scaled_dd3(ka, kb, kc, t):
    """Scaled divided difference ``e[-ka t, -kb t, -kc t] * exp(min(ka, kb, kc) t)``.

    Parameters
    ----------
    ka, kb, kc : float
        Rates, 1/ms, positive, in any order.
    t : float
        Time, ms, non-negative.
    """
    fast, middle, slow = sort3_descending(ka, kb, kc)
    spread = (fast - slow) * t
    if spread >= SERIES_SPREAD:
        # x1 = -fast t <= x2 = -middle t <= x3 = -slow t; everything scaled by exp(x3).
        upper = phi1(-(middle - slow) * t)
        lower = math.exp(-(middle - slow) * t) * phi1(-(fast - middle) * t)
        return (upper - lower) / spread
    mean_rate = (fast + middle + slow) / 3.0
    y1 = -(fast - mean_rate) * t
    y2 = -(middle - mean_rate) * t
    y3 = -(slow - mean_rate) * t
    power = 1.0  # y1**n
    h2 = 1.0  # complete homogeneous polynomial of degree n in (y1, y2)
    h3 = 1.0  # ... in (y1, y2, y3)
    factorial = 2.0
    total = 0.5
    for n in range(1, _SERIES_TERMS):
        power *= y1
        h2 = h2 * y2 + power
        h3 = h3 * y3 + h2
        factorial *= n + 2
        total += h3 / factorial
    return math.exp(-(mean_rate - slow) * t) * total


@numba.njit(cache=True)
def state_at(t, k1, k1_star, k2, k2_star, k3, p0):
    """Return ``(P, C, F)`` at one time ``t`` (ms); zero force and calcium before the stimulus."""
    if t < 0.0:
        return 0.0, 0.0, 0.0
    permeability = p0 * math.exp(-k1 * t)
    calcium = p0 * k1_star * t * math.exp(-min(k1, k2) * t) * scaled_dd2(k1, k2, t)
    slowest = min(k1, k2, k3)
    force = p0 * k1_star * k2_star * t * t * math.exp(-slowest * t) * scaled_dd3(k1, k2, k3, t)
    return permeability, calcium, force


@numba.njit(cache=True)
def _states_kernel(t, k1, k1_star, k2, k2_star, k3, p0, permeability, calcium, force):
    for i in range(t.shape[0]):
        permeability[i], calcium[i], force[i] = state_at(
            t[i], k1[i], k1_star[i], k2[i], k2_star[i], k3[i], p0[i])


@numba.njit(cache=True)
def _force_kernel(t, k1, k1_star, k2, k2_star, k3, p0, force):
    for i in range(t.shape[0]):
        force[i] = state_at(t[i], k1[i], k1_star[i], k2[i], k2_star[i], k3[i], p0[i])[2]


@numba.njit(cache=True)
def first_invalid(k1, k1_star, k2, k2_star, k3, p0):
    """Index ``(parameter, element)`` of the first value not finite and positive, or (-1, -1)."""
    columns = (k1, k1_star, k2, k2_star, k3, p0)
    for j in range(6):
        column = columns[j]
        for i in range(column.shape[0]):
            value = column[i]
            if not (value > 0.0 and value < math.inf):
                return j, i
    return -1, -1


def broadcast_flat(names, values):
    """Convert to float64, broadcast and flatten; return the broadcast shape and the flat arrays.

    Raises
    ------
    ParameterError
        If a value is not a number or the shapes do not broadcast.
    """
    arrays = [number_array(value, name, error=ParameterError)
              for name, value in zip(names, values)]
    try:
        shape = np.broadcast(*arrays).shape
    except ValueError:
        raise ParameterError("shapes do not broadcast: "
                             + ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays)),
                             field="shape", value=None) from None
    flat = []
    for array in arrays:
        if array.shape == shape:
            # A read-only array (pandas' copy-on-write columns) is a different numba type: copy it.
            contiguous = np.ascontiguousarray(array)
            flat.append((contiguous if contiguous.flags.writeable else contiguous.copy()).ravel())
        elif array.ndim == 0:
            flat.append(np.full(shape, array).ravel())
        else:
            flat.append(np.broadcast_to(array, shape).ravel())
    return shape, flat


def raise_invalid(flat_parameters, column, index):
    """Raise the :class:`ParameterError` for the value a kernel's check found invalid."""
    bad = float(flat_parameters[column][index])
    raise ParameterError(not_positive_message(bad), field=PARAMETER_NAMES[column], value=bad)


def _broadcast_flat(t, k1, k1_star, k2, k2_star, k3, p0):
    """Check, broadcast and flatten time and parameters (see :func:`broadcast_flat`).

    Raises
    ------
    ParameterError
        If a parameter is not a finite positive number, or a time is not finite.
    """
    shape, flat = broadcast_flat(("t",) + PARAMETER_NAMES, (t, k1, k1_star, k2, k2_star, k3, p0))
    column, index = first_invalid(*flat[1:])
    if column >= 0:
        raise_invalid(flat[1:], column, index)
    if not np.isfinite(flat[0]).all():
        bad = float(flat[0][~np.isfinite(flat[0])][0])
        raise ParameterError(f"times must be finite numbers, got {bad!r}", field="t", value=bad)
    return shape, flat


def validate_parameters(**parameters) -> dict[str, np.ndarray]:
    """Check model parameters and return them as float arrays.

    Parameters
    ----------
    **parameters : float or array_like
        Any of ``k1, k1_star, k2, k2_star, k3, p0``; each must be finite and positive.

    Returns
    -------
    dict of str to ndarray
        The same parameters as float64 arrays (not broadcast).

    Raises
    ------
    ParameterError
        If a name is unknown, or a value is not a number, not finite, or not positive.
    """
    arrays = {}
    for name, value in parameters.items():
        if name not in PARAMETER_NAMES:
            raise ParameterError("unknown model parameter (expected one of "
                                 f"{', '.join(PARAMETER_NAMES)})",
                                 field=name, value=value)
        arrays[name] = check_positive_array(value, name, error=ParameterError)
    return arrays


def states(t, k1, k1_star, k2, k2_star, k3, p0=1.0):
    """Permeability, calcium and force at times ``t`` from the exact solution.

    Parameters
    ----------
    t : array_like, ms
        Times after the stimulus; before it (``t < 0``) all three states are zero.
    k1, k1_star, k2, k2_star, k3 : float or array_like, 1/ms
        Rates (see :class:`twitchfit.model.parameters.ModelParameters`); broadcast against ``t``.
    p0 : float or array_like
        Initial permeability.

    Returns
    -------
    P, C, F : ndarray
        Arrays of the broadcast shape.
    """
    shape, flat = _broadcast_flat(t, k1, k1_star, k2, k2_star, k3, p0)
    out = [np.empty(flat[0].shape[0]) for _ in range(3)]
    _states_kernel(*flat, *out)
    return tuple(array.reshape(shape) for array in out)


def force(t, k1, k1_star, k2, k2_star, k3, p0=1.0):
    """Force ``F(t)`` from the exact solution (model units); zero before the stimulus.

    Parameters are those of :func:`states`; returns an ndarray of the broadcast shape.
    """
    shape, flat = _broadcast_flat(t, k1, k1_star, k2, k2_star, k3, p0)
    out = np.empty(flat[0].shape[0])
    _force_kernel(*flat, out)
    return out.reshape(shape)


#: End of the default time grid of :func:`simulate`, ms: by then the paper's twitch has decayed to
#: 1.5 % of its peak force.
DEFAULT_T_MAX_MS = 300.0
#: Step of the default time grid of :func:`simulate`, ms (the paper's figures' resolution).
DEFAULT_DT_MS = 0.1


def default_time_grid() -> np.ndarray:
    """The default times of :func:`simulate`: 0 to 300 ms in steps of 0.1 ms (3001 points), ms."""
    n_steps = round(DEFAULT_T_MAX_MS / DEFAULT_DT_MS)
    return np.linspace(0.0, DEFAULT_T_MAX_MS, n_steps + 1)


def simulate(t=None, parameters=None, *rates, **overrides) -> pd.DataFrame:
    """Simulate one twitch at the times ``t``.

    Called without arguments it simulates the paper's twitch (:data:`PAPER_PARAMETERS`) from 0 to
    300 ms in steps of 0.1 ms. The parameters start from the paper's and are replaced by those
    given::

        simulate()                                    # the paper's twitch on the default grid
        simulate(t, k3=0.03)                          # the paper's, with one rate changed
        simulate(t, {"k1": 0.2}) or simulate(parameters=ModelParameters(...))
        simulate(t, k1, k1_star, k2, k2_star, k3, p0) # positional, in the paper's order

    Parameters
    ----------
    t : array_like, shape (n,), ms, optional
        Times after the stimulus; default :func:`default_time_grid` (0 to 300 ms, step 0.1 ms).
    parameters : ModelParameters, mapping or pandas.Series, or float, optional
        One parameter set by name (rates ``k1, k1_star, k2, k2_star, k3`` in 1/ms, ``p0``
        dimensionless), or, as a number, ``k1`` of the positional form.
    *rates : float
        ``k1_star, k2, k2_star, k3, p0`` after a positional ``k1``.
    **overrides : float
        Parameters by name; they replace those of ``parameters``.

    Returns
    -------
    pandas.DataFrame
        Columns ``t`` (ms), ``P``, ``C``, ``F`` (model units), one row per time.

    Raises
    ------
    ParameterError
        If a parameter is not one finite positive number, a name is not a model parameter, or the
        times are not a one-dimensional array of finite numbers.
    """
    values = resolve_parameters(parameters, rates, overrides)
    time = (default_time_grid() if t is None
            else np.atleast_1d(number_array(t, "t", error=ParameterError)))
    if time.ndim != 1:
        raise ParameterError("times must be one-dimensional", field="t", value=time.shape)
    for name, value in values.items():
        if np.ndim(value) != 0:
            raise ParameterError("simulate takes one parameter set (scalars)", field=name,
                                 value=value)
    permeability, calcium, force_values = states(time, *values.values())
    import pandas as pd

    return pd.DataFrame({"t": time, "P": permeability, "C": calcium, "F": force_values})


def impulse(k1, k1_star, k2, k2_star, k3, p0=1.0):
    """Force-time integral of the twitch, ``p0 k1_star k2_star / (k1 k2 k3)`` (model units x ms)."""
    params = validate_parameters(k1=k1, k1_star=k1_star, k2=k2, k2_star=k2_star, k3=k3, p0=p0)
    return (params["p0"] * params["k1_star"] * params["k2_star"]
            / (params["k1"] * params["k2"] * params["k3"]))


@numba.njit(cache=True)
def _shape_matrix_kernel(time, k1, k2, k3, onset, calcium, out):
    for m in range(k1.shape[0]):
        for i in range(time.shape[0]):
            s = time[i] - onset[m]
            if s <= 0.0:
                out[m, i] = 0.0
            elif calcium:
                out[m, i] = s * math.exp(-min(k1[m], k2[m]) * s) * scaled_dd2(k1[m], k2[m], s)
            else:
                slowest = min(k1[m], k2[m], k3[m])
                out[m, i] = s * s * math.exp(-slowest * s) * scaled_dd3(k1[m], k2[m], k3[m], s)


def shape_matrix(time, k1, k2, k3, onset, signal="force"):
    """Unit-amplitude force (or calcium) shape for many parameter sets at many times.

    Parameters
    ----------
    time : ndarray, shape (n,), ms
        Times after the stimulus.
    k1, k2, k3 : ndarray, shape (m,), 1/ms
        Rates, already checked to be finite and positive.
    onset : ndarray, shape (m,), ms
        Latency between stimulus and the start of the cascade; the shape is zero before it.
    signal : {"force", "calcium"}
        ``F / (p0 k1_star k2_star)`` or ``C / (p0 k1_star)``.

    Returns
    -------
    ndarray, shape (m, n)
    """
    time = np.ascontiguousarray(time, dtype=np.float64)
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (k1, k2, k3, onset)]
    out = np.empty((arrays[0].shape[0], time.shape[0]))
    _shape_matrix_kernel(time, *arrays, signal == "calcium", out)
    return out
