"""Twitch features (twitchfit.model.features) against independent references.

References and tolerances:

- 40-digit root finding with ``mpmath.findroot`` (bracketing, Anderson-Bjoerck) on the
  ``mpmath.expm`` solution of ``conftest.py``: ``t_c`` is the root of ``F' = k2_star C - k3 F``
  (solved in the scale-free form ``k2_star C / F - k3``), the half-relaxation point the root of ``F
  - F_peak / 2`` after the peak (as ``log(2 F / F_peak)``). Relative error <= 1e-9 for t_c, t_half
  and f_peak (the code achieves about 1e-13) over the rate matrix of ``conftest.py`` (random,
  coinciding and nearly coinciding rates);
- root finding (``scipy.optimize.brentq``) on the dense output of a tight ``solve_ivp`` (DOP853,
  rtol 1e-13) at the paper's parameters: relative 1e-8 (see ``test_closed_form.py`` for why not
  tighter);
- closed forms at three equal rates: ``F ~ t**2 exp(-k t)``, so ``t_c = 2 / k`` and
  ``F_peak = 2 p0 k1_star k2_star exp(-2) / k**2`` (to a few ulps).

The paper (Fig. 5) reports t_c = 36.2 ms and t_half = 58.4 ms; the exact values at its parameters
are 36.429 ms and 58.087 ms. An emulation of its MATLAB procedure
(``twitchfit.model.reference.paper_script_features``: RK45 at ode45's default tolerances, read on a
0.1 ms grid) gives 36.4 and 58.2 ms, each nearer the paper's figure than the exact value, but only
part of the way: the grid and the integrator explain 0.03 of the 0.23 ms gap in t_c and 0.11 of the
0.31 ms gap in t_half. The rest is presumably the coarser output MATLAB's ``ode45`` actually returns
on ``tspan = [0 400]`` (its natural steps, a few ms apart near the peak, refined 4-fold) and reading
the figure by eye; either way the gaps are below 0.5 ms.
"""
from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from twitchfit import PAPER_FEATURES, PAPER_PARAMETERS, TwitchFeatures, twitch_features
from twitchfit.errors import ParameterError
from twitchfit.model.closed_form import force, scaled_dd2, scaled_dd3
from twitchfit.model.features import _divided_differences, force_shape_factor
from twitchfit.model.parameters import PARAMETER_NAMES
from twitchfit.model.reference import features_from_grid, paper_script_features

MP_TOLERANCE = 1e-9
PAPER = PAPER_PARAMETERS.as_dict()


@pytest.mark.slow
def test_features_match_mpmath_root_finding(rate_triple, mp_reference):
    k1, k2, k3 = rate_triple
    a = mp_reference.amplitudes
    parameters = (k1, a["k1_star"], k2, a["k2_star"], k3, a["p0"])
    computed = twitch_features(*parameters)
    exact = mp_reference.features(*parameters, computed.t_c, computed.t_half)
    for name, reference in zip(("t_c", "t_half", "f_peak"), exact):
        assert mp_reference.relative_error(getattr(computed, name), reference) <= MP_TOLERANCE, name


@pytest.mark.parametrize("rates", [(0.3, 0.06, 0.017), (0.05, 0.05, 0.2), (0.2, 0.05, 0.05),
                                   (0.05, 0.2, 0.05), (0.05, 0.05, 0.05), (0.4, 0.4, 0.01),
                                   (0.01, 0.4, 0.4), (3.0, 0.002, 0.02), (0.05, 0.050001, 0.9)])
@pytest.mark.parametrize("t", [0.5, 20.0, 300.0])
def test_divided_differences_from_two_expm1_calls_match_the_direct_formulas(rates, t):
    """The features' evaluation (two expm1 calls for the recurrence, then identities) against
    scaled_dd2, scaled_dd3 and exp, for every order of the rates and coinciding pairs (which pair
    is |k1 - k2| depends on where k3 sits): within 8 ulps times ``max(1, (fast - slow) t)``, the
    conditioning of an exponential of that argument (the closed form's own error bound)."""
    ulps = 8 * 2.0 ** -52 * max(1.0, (max(rates) - min(rates)) * t)
    for k1, k2, k3 in set(itertools.permutations(rates)):
        slow12 = min(k1, k2)
        expected = (scaled_dd2(k1, k2, t), scaled_dd3(k1, k2, k3, t),
                    math.exp(-(k1 - slow12) * t), math.exp(-(slow12 - min(k1, k2, k3)) * t))
        computed = _divided_differences(t, k1, k2, k3)
        for name, value, reference in zip(("m2", "m3", "decay1", "decay3"), computed, expected):
            assert value == pytest.approx(reference, rel=ulps, abs=0.0), (name, k1, k2, k3)


# --- shapes -------------------------------------------------------------------------------------

def test_scalar_inputs_give_floats():
    features = twitch_features(**PAPER)
    assert isinstance(features, TwitchFeatures)
    for name in ("t_c", "t_half", "f_peak", "impulse"):
        assert isinstance(getattr(features, name), float)
    assert json.loads(json.dumps(features.summary())) == features.summary()


def test_array_inputs_broadcast_and_match_scalar_calls():
    k1 = np.array([0.05, 0.1578, 2.0])[:, None]  # (3, 1)
    k3 = np.array([1e-3, 0.0172, 0.3, 5.0])  # (4,)
    features = twitch_features(k1, 0.29, 0.0628, 0.0572, k3, 1.0)
    for name in ("t_c", "t_half", "f_peak", "impulse"):
        assert getattr(features, name).shape == (3, 4)
    for i, j in itertools.product(range(3), range(4)):
        single = twitch_features(float(k1[i, 0]), 0.29, 0.0628, 0.0572, float(k3[j]), 1.0)
        for name in ("t_c", "t_half", "f_peak", "impulse"):
            assert getattr(features, name)[i, j] == getattr(single, name)
    one = twitch_features(np.array([0.1578]), 0.29, 0.0628, 0.0572, 0.0172)
    assert one.t_c.shape == (1,)
    summary = features.summary()
    assert np.asarray(summary["t_c"]).shape == (3, 4)
    json.dumps(summary)


def test_force_shape_factor_is_peak_per_unit_amplitude():
    features = twitch_features(**{**PAPER, "k1_star": 0.7, "k2_star": 3.0, "p0": 2.0})
    factor = force_shape_factor(PAPER["k1"], PAPER["k2"], PAPER["k3"])
    assert features.f_peak == pytest.approx(0.7 * 3.0 * 2.0 * factor, rel=1e-14)


@pytest.mark.parametrize("name", PARAMETER_NAMES)
@pytest.mark.parametrize("bad", [-0.1, 0.0, math.nan, math.inf, "fast"], ids=repr)
def test_bad_parameter_raises_naming_it(name, bad):
    with pytest.raises(ParameterError) as error:
        twitch_features(**{**PAPER, name: bad})
    assert error.value.field == name
    with pytest.raises(ParameterError) as error:
        twitch_features(**{**PAPER, name: np.array([0.1, 0.2, bad], dtype=object)})
    assert error.value.field == name


# --- closed forms -------------------------------------------------------------------------------

@pytest.mark.parametrize("rate", [1e-4, 3e-3, 0.05, 0.7, 10.0])
def test_equal_rates_closed_form(rate):
    features = twitch_features(rate, 0.29, rate, 0.0572, rate, 1.3)
    assert features.t_c == pytest.approx(2.0 / rate, rel=4.5e-16, abs=0.0)
    f_peak = 2.0 * 1.3 * 0.29 * 0.0572 * math.exp(-2.0) / rate**2
    assert features.f_peak == pytest.approx(f_peak, rel=1e-14)
    # F at the half-relaxation point is half the peak (F from the exact solution, independent of
    # roots).
    half_force = force(features.t_c + features.t_half, rate, 0.29, rate, 0.0572, rate, 1.3)
    assert half_force == pytest.approx(0.5 * f_peak, rel=1e-13)


# --- the paper's parameter set ------------------------------------------------------------------

def _tight_ode_features(k1, k1_star, k2, k2_star, k3, p0):
    """t_c and t_half by brentq on the dense output of DOP853 at rtol 1e-13 (ms)."""
    matrix = np.array([[-k1, 0.0, 0.0], [k1_star, -k2, 0.0], [0.0, k2_star, -k3]])
    solution = solve_ivp(lambda _t, x: matrix @ x, (0.0, 400.0), [p0, 0.0, 0.0], method="DOP853",
                         rtol=1e-13, atol=1e-100, dense_output=True)

    def slope(t):
        return (matrix @ solution.sol(t))[2]

    t_c = brentq(slope, 20.0, 60.0, xtol=1e-14, rtol=1e-15)
    f_peak = solution.sol(t_c)[2]
    half_point = brentq(lambda t: solution.sol(t)[2] - 0.5 * f_peak, t_c, 300.0, xtol=1e-14,
                        rtol=1e-15)
    return t_c, half_point - t_c, f_peak


def test_paper_parameters_exact_features_match_tight_ode():
    features = twitch_features(**PAPER)
    t_c, t_half, f_peak = _tight_ode_features(**PAPER)
    assert features.t_c == pytest.approx(t_c, rel=1e-8)
    assert features.t_half == pytest.approx(t_half, rel=1e-8)
    assert features.f_peak == pytest.approx(f_peak, rel=1e-8)
    # The values themselves (exact solution; 36.42895 ms and 58.08688 ms).
    assert features.t_c == pytest.approx(36.428954, abs=1e-6)
    assert features.t_half == pytest.approx(58.086878, abs=1e-6)


def test_paper_reported_times_are_close_and_the_grid_reading_moves_towards_them():
    exact = twitch_features(**PAPER)
    grid_t_c, grid_t_half, grid_f_peak = paper_script_features()
    paper_t_c, paper_t_half = PAPER_FEATURES["t_c"], PAPER_FEATURES["t_half"]
    # The paper's figures are within 0.5 ms of the exact ones (measured: 0.229 and 0.313 ms) ...
    assert abs(exact.t_c - paper_t_c) < 0.5
    assert abs(exact.t_half - paper_t_half) < 0.5
    # ... the ode45-like grid reading (measured: 36.4 and 58.2 ms) is quantised to the 0.1 ms grid
    # ...
    assert grid_t_c == pytest.approx(36.4, abs=1e-9)
    assert grid_t_half == pytest.approx(58.2, abs=1e-9)
    assert abs(grid_t_c - exact.t_c) <= 0.1
    assert abs(grid_t_half - exact.t_half) <= 0.2
    assert grid_f_peak == pytest.approx(exact.f_peak, rel=1e-4)
    # ... and lies nearer the paper's figures than the exact values do, for both times.
    assert abs(grid_t_c - paper_t_c) < abs(exact.t_c - paper_t_c)
    assert abs(grid_t_half - paper_t_half) < abs(exact.t_half - paper_t_half)


@pytest.mark.parametrize("rates", [(0.1578, 0.0628, 0.0172), (2.0, 0.01, 0.3), (0.05, 0.05, 0.05)])
def test_grid_reading_converges_to_exact_features(rates):
    """features_from_grid at a fine grid and tight tolerances agrees with the exact features to
    ~dt."""
    k1, k2, k3 = rates
    exact = twitch_features(k1, 0.29, k2, 0.0572, k3)
    t_c, t_half, f_peak = features_from_grid(k1, 0.29, k2, 0.0572, k3, dt=0.01, rtol=1e-10,
                                             atol=1e-14)
    assert abs(t_c - exact.t_c) <= 0.01
    assert abs(t_half - exact.t_half) <= 0.02
    assert f_peak == pytest.approx(exact.f_peak, rel=1e-8)


def test_grid_reading_reports_missing_half_point_as_nan():
    t_c, t_half, _ = features_from_grid(**PAPER, t_max=60.0)
    assert math.isfinite(t_c) and math.isnan(t_half)


@pytest.mark.parametrize("name, value", [("dt", 0.0), ("t_max", -1.0), ("rtol", math.nan),
                                         ("atol", 0.0)])
def test_grid_reading_rejects_bad_settings(name, value):
    with pytest.raises(ParameterError) as error:
        features_from_grid(**PAPER, **{name: value})
    assert error.value.field == name
