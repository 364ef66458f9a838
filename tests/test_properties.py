"""Property-based tests of the model and the twitch features over the whole parameter domain
(hypothesis).

Rates are drawn log-uniform in [1e-4, 10] 1/ms, independently or nearly coinciding (relative
differences 0, 1e-15 ... 1e-3, in any order), and the amplitude factors ``k1_star``, ``k2_star``
(1/ms) and ``p0`` log-uniform in [1e-3, 1e3]. Every test is deterministic (``derandomize=True``) and
has no deadline; the example counts are below (:data:`ODE_EXAMPLES` for the two tests that
integrate, :data:`INVARIANT_EXAMPLES` for the others), which keeps the file near 20 s.

References:

- :func:`twitchfit.model.reference.solve_ode` with ``method="Radau"`` (implicit, so the stiff cases
  with rates five decades apart take few steps), ``rtol`` :data:`ODE_RTOL`, for P, C and F at the
  sample times;
- :func:`twitchfit.model.reference.features_from_grid` with the same integrator, read on grids fine
  enough for each feature, for t_c and t_half (a grid reading: its tolerance is in grid steps, see
  below);
- exact invariants: the force is a symmetric function of (k1, k2, k3), and k1_star, k2_star and p0
  enter the force only through their product (and t_c, t_half not at all).
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twitchfit.model.closed_form import force, shape_matrix, states
from twitchfit.model.features import twitch_features
from twitchfit.model.reference import features_from_grid, solve_ode

#: Range of the rates, 1/ms (log-uniform).
RATE_RANGE = (1e-4, 10.0)
#: Range of k1_star, k2_star (1/ms) and p0 (log-uniform).
AMPLITUDE_RANGE = (1e-3, 1e3)
#: Relative differences of nearly coinciding rates.
NEAR_DIFFERENCES = (0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3)

#: Examples of the tests that integrate the ODE (about 0.3 s each).
ODE_EXAMPLES = 30
#: Examples of the tests of the exact invariants (milliseconds each).
INVARIANT_EXAMPLES = 300

#: Relative tolerance the reference integrator is run at.
ODE_RTOL = 1e-10
#: Absolute tolerance of the integrator, as a fraction of the smallest of the three states' peaks
#: (it only keeps the step control from chasing round-off in a state that has decayed to nothing).
ODE_ATOL_FRACTION = 1e-15
#: P, C and F agree with the reference to this relative error ... A Radau solution's global error is
#: a small multiple of its rtol (1e-10; about 1e-11 is seen); the exact solution is good to ~1e-15
#: max(1, k t). So the error measured is the reference's, and 10 x its rtol bounds it.
STATE_RTOL = 10 * ODE_RTOL
#: ... plus this fraction of the state's peak: the integrator controls the error relative to the
#: solution's size along the way, so a state that has decayed far below its peak (P and C late in
#: the twitch) carries an error relative to the peak, not to its current value.
STATE_PEAK_FRACTION = 10 * ODE_RTOL
#: Grid steps per t_c (for reading t_c) and per t_half (for reading t_half) of the grid reference.
GRID_STEPS = 1000
#: The grid's t_c is the grid time of the largest sample: within one step of the peak (the
#: integrator's error, ~1e-11 relative, moves the argmax of the flat peak by ~1e-5 t_c, far less
#: than a step).
T_C_GRID_STEPS = 1
#: The grid's t_half is (first grid time with F <= F_peak_grid / 2) - (grid t_c): one step from the
#: grid t_c, one from quantising the half-force time upwards, and at most one more because the
#: grid's peak sample lies below the true peak (by at most the decay over one step, which on the
#: log-concave decay moves the half-force time by at most one step).
T_HALF_GRID_STEPS = 3
#: The features of the six orderings of one rate triple agree to this relative error: the accuracy
#: to which the features are checked against the 40-digit reference (test_features.MP_TOLERANCE).
#: They are not bitwise equal, unlike the force: t_c and t_half are roots of ratios that depend on
#: the order (k2_star C / F - k3), and the roots carry the round-off of those ratios (seen: up to
#: 1e-11 where k3 is fast and k1, k2 slow, k_max t_c ~ 3e4; tens of ulps elsewhere).
FEATURE_SYMMETRY_RTOL = 1e-9
#: The force with the amplitude factors multiplied in another order, or rescaled with the same
#: product: each side rounds three products (the factors, then the shape), so they differ by a few
#: ulps.
AMPLITUDE_RTOL = 8 * np.finfo(float).eps

SETTINGS = {"deadline": None, "derandomize": True}


def _log_uniform(low: float, high: float):
    return st.floats(math.log(low), math.log(high)).map(math.exp)


_rate = _log_uniform(*RATE_RANGE)
_difference = st.sampled_from(NEAR_DIFFERENCES).flatmap(lambda d: st.sampled_from((d, -d)))


def _ordered(rates, order):
    return tuple(rates[i] for i in order)


#: Triples (k1, k2, k3): independent; two nearly equal and one free; or all three nearly equal; in
#: any order.
rate_triples = st.one_of(
    st.tuples(_rate, _rate, _rate),
    st.builds(lambda k, d, other, order: _ordered((k, k * (1 + d), other), order),
              _rate, _difference, _rate, st.permutations(range(3))),
    st.builds(lambda k, d1, d2, order: _ordered((k, k * (1 + d1), k * (1 + d2)), order),
              _rate, _difference, _difference, st.permutations(range(3))),
)
_amplitude = _log_uniform(*AMPLITUDE_RANGE)
amplitudes = st.tuples(_amplitude, _amplitude, _amplitude)


def _parameters(rates, factors) -> dict:
    (k1, k2, k3), (k1_star, k2_star, p0) = rates, factors
    return {"k1": k1, "k1_star": k1_star, "k2": k2, "k2_star": k2_star, "k3": k3, "p0": p0}


def _calcium_peak_time(k1, k2) -> float:
    """Time of the calcium peak, ms: ``log(k1 / k2) / (k1 - k2)``, or ``1 / k`` for equal rates."""
    return 1.0 / k1 if k1 == k2 else math.log1p((k1 - k2) / k2) / (k1 - k2)


@pytest.mark.slow
@settings(max_examples=ODE_EXAMPLES, **SETTINGS)
@given(rate_triples, amplitudes)
def test_states_agree_with_the_ode_reference(rates, factors):
    parameters = _parameters(rates, factors)
    features = twitch_features(**parameters)
    t_c, end = features.t_c, features.t_c + features.t_half
    times = np.array([0.1 * t_c, _calcium_peak_time(parameters["k1"], parameters["k2"]), 0.5 * t_c,
                      t_c, 0.5 * (t_c + end), end, 2.0 * end])
    exact = dict(zip("PCF", states(times, **parameters)))
    peaks = {"P": parameters["p0"], "C": float(np.max(exact["C"])), "F": float(features.f_peak)}
    atol = ODE_ATOL_FRACTION * min(peaks.values())
    reference = solve_ode(times, **parameters, method="Radau", rtol=ODE_RTOL, atol=atol)
    for name in "PCF":
        allowed = (STATE_RTOL * np.abs(reference[name].to_numpy())
                   + STATE_PEAK_FRACTION * peaks[name])
        error = np.abs(exact[name] - reference[name].to_numpy())
        assert np.all(error <= allowed), (name, times, exact[name], reference[name].to_numpy())
    assert abs(exact["F"][3] / features.f_peak - 1) <= STATE_RTOL  # F(t_c) is the peak force


@pytest.mark.slow
@settings(max_examples=ODE_EXAMPLES, **SETTINGS)
@given(rate_triples, amplitudes)
def test_features_agree_with_the_grid_reference(rates, factors):
    parameters = _parameters(rates, factors)
    features = twitch_features(**parameters)
    t_c, t_half = float(features.t_c), float(features.t_half)
    atol = ODE_ATOL_FRACTION * min(parameters["p0"], float(features.f_peak))
    options = {"method": "Radau", "rtol": ODE_RTOL, "atol": atol}
    # The exact features only place the grids; a wrong t_c or t_half moves the grid's answer off
    # them.
    step = t_c / GRID_STEPS
    grid_t_c, _, grid_f_peak = features_from_grid(**parameters, t_max=2.0 * t_c, dt=step, **options)
    assert abs(grid_t_c - t_c) <= T_C_GRID_STEPS * step
    assert grid_f_peak <= features.f_peak * (1 + STATE_RTOL)  # no sample exceeds the peak
    step = t_half / GRID_STEPS
    _, grid_t_half, _ = features_from_grid(**parameters, t_max=1.25 * (t_c + t_half), dt=step,
                                           **options)
    assert abs(grid_t_half - t_half) <= T_HALF_GRID_STEPS * step


@pytest.mark.slow
@settings(max_examples=INVARIANT_EXAMPLES, **SETTINGS)
@given(rate_triples, amplitudes, st.lists(st.floats(0.0, 3.0), min_size=1, max_size=6))
def test_force_is_symmetric_in_the_rates(rates, factors, fractions):
    base = twitch_features(**_parameters(rates, factors))
    times = np.array(fractions) * (base.t_c + base.t_half)
    reference = force(times, **_parameters(rates, factors))
    shape = shape_matrix(times, *([rate] for rate in rates), [0.0])
    for order in itertools.permutations(range(3)):
        permuted = _ordered(rates, order)
        # Exactly: the force and its normalised shape F / (p0 k1_star k2_star) are symmetric
        # functions of the rates, and the code sorts them before any arithmetic.
        assert np.array_equal(force(times, **_parameters(permuted, factors)), reference)
        assert np.array_equal(shape_matrix(times, *([rate] for rate in permuted), [0.0]), shape)
        features = twitch_features(**_parameters(permuted, factors))
        for name in ("t_c", "t_half", "f_peak"):
            assert abs(getattr(features, name) / getattr(base,
                                                         name) - 1) <= FEATURE_SYMMETRY_RTOL, name


@pytest.mark.slow
@settings(max_examples=INVARIANT_EXAMPLES, **SETTINGS)
@given(rate_triples, amplitudes, _log_uniform(1e-3, 1e3), st.lists(st.floats(0.0, 3.0), min_size=1,
                                                                    max_size=6))
def test_amplitude_factors_enter_only_through_their_product(rates, factors, rescale, fractions):
    base = twitch_features(**_parameters(rates, factors))
    times = np.array(fractions) * (base.t_c + base.t_half)
    reference = force(times, **_parameters(rates, factors))
    k1_star, k2_star, p0 = factors
    others = [factors[::-1], (k1_star * rescale, k2_star / rescale, p0),
              (k1_star * k2_star * p0, 1.0, 1.0), (1.0, 1.0, k1_star * k2_star * p0)]
    for other in others:
        parameters = _parameters(rates, other)
        np.testing.assert_allclose(force(times, **parameters), reference, rtol=AMPLITUDE_RTOL,
                                   atol=0)
        features = twitch_features(**parameters)
        # exactly: they are scale-free
        assert features.t_c == base.t_c and features.t_half == base.t_half
        assert abs(features.f_peak / base.f_peak - 1) <= AMPLITUDE_RTOL
