"""Shared fixtures: a high-precision reference solution and the matrix of rate triples it is checked
on.

The reference is independent of twitchfit: the states are the first column of the matrix exponential
``expm(A t)`` of the 3x3 system matrix, evaluated by :func:`mpmath.expm` (Taylor series with scaling
and squaring, no eigen-decomposition, so coinciding rates need no special case) at 40 significant
digits. The system matrix is Metzler, so every squaring adds non-negative terms and loses no
relative precision: the reference is good to about 1e-40 relative (checked against the
sum-of-exponentials formula at 200 digits in ``test_closed_form.py``).

Any test that takes a ``rate_triple`` argument is run once per rate triple ``(k1, k2, k3)`` (1/ms)
of :data:`RATE_TRIPLES`: rates log-uniform in [1e-4, 10] (seeded), and rates that coincide exactly
or up to relative differences 1e-15 ... 1e-3.
"""
from __future__ import annotations

import types

import mpmath
import numpy as np
import pytest

#: Working precision of the reference, decimal digits.
REFERENCE_DIGITS = 40
#: Seed of the random rate triples.
RANDOM_SEED = 20240531
#: Number of random rate triples.
RANDOM_COUNT = 24
#: Range of the random rates, 1/ms (log-uniform).
RATE_RANGE = (1e-4, 10.0)
#: Relative differences of the nearly coinciding rates.
NEAR_DIFFERENCES = (1e-15, 1e-12, 1e-9, 1e-6, 1e-3)
#: The amplitude parameters used with every rate triple (they only scale force).
AMPLITUDES = {"k1_star": 0.29, "k2_star": 0.0572, "p0": 1.7}
#: Values below this are skipped in relative comparisons (the exact value is close to underflow).
UNDERFLOW = 1e-290


def _random_triples():
    rng = np.random.default_rng(RANDOM_SEED)
    low, high = np.log(RATE_RANGE[0]), np.log(RATE_RANGE[1])
    rates = np.exp(rng.uniform(low, high, size=(RANDOM_COUNT, 3)))
    return [(f"random{i:02d}", tuple(float(k) for k in row)) for i, row in enumerate(rates)]


def _coincident_triples():
    cases = []
    for k in (1e-3, 0.05, 3.0):
        cases.append((f"equal3-{k:g}", (k, k, k)))
    base, other = 0.05, 0.2
    cases += [
        ("equal12", (base, base, other)),
        ("equal23", (other, base, base)),
        ("equal13", (base, other, base)),
        ("equal12-slow3", (base, base, 0.01)),
    ]
    for d in NEAR_DIFFERENCES:
        cases += [
            (f"near3-{d:g}", (base, base * (1 + d), base * (1 - d))),
            (f"near3-fast-{d:g}", (3.0, 3.0 * (1 + d), 3.0 * (1 + 2 * d))),
            (f"near12-{d:g}", (base, base * (1 + d), other)),
            (f"near23-{d:g}", (other, base, base * (1 + d))),
        ]
    return cases


#: ``(id, (k1, k2, k3))`` of every rate triple the reference comparisons run on.
RATE_TRIPLES = _random_triples() + _coincident_triples()


def pytest_generate_tests(metafunc):
    if "rate_triple" in metafunc.fixturenames:
        metafunc.parametrize("rate_triple", [rates for _, rates in RATE_TRIPLES],
                             ids=[name for name, _ in RATE_TRIPLES])


def _mp_states(t, k1, k1_star, k2, k2_star, k3, p0=1.0):
    """``(P, C, F)`` at time ``t`` (ms) as mpf numbers, from ``mpmath.expm`` at 40 digits."""
    with mpmath.workdps(REFERENCE_DIGITS):
        matrix = mpmath.matrix([[-k1, 0, 0], [k1_star, -k2, 0], [0, k2_star, -k3]]) * mpmath.mpf(t)
        exponential = mpmath.expm(matrix)
        p0 = mpmath.mpf(p0)
        return p0 * exponential[0, 0], p0 * exponential[1, 0], p0 * exponential[2, 0]


def _mp_features(k1, k1_star, k2, k2_star, k3, p0, t_c_guess, t_half_guess):
    """``(t_c, t_half, f_peak)`` from the reference by bracketing root finding (mpf numbers).

    ``t_c`` is the root of ``k2_star C / F - k3`` (the scale-free form of ``F' = k2_star C - k3 F``)
    and the half-relaxation point the root of ``log(F / (F_peak / 2))`` after the peak. The guesses
    only set the brackets (+-10 %): a sign change is required in them, so a wrong guess fails the
    test rather than steering the answer.
    """
    with mpmath.workdps(REFERENCE_DIGITS):
        def slope_ratio(t):
            _, calcium, force = _mp_states(t, k1, k1_star, k2, k2_star, k3, p0)
            return k2_star * calcium / force - k3

        bracket = (mpmath.mpf(t_c_guess) * 0.9, mpmath.mpf(t_c_guess) * 1.1)
        if not slope_ratio(bracket[0]) > 0 > slope_ratio(bracket[1]):
            raise AssertionError(f"no peak within 10 % of t_c = {t_c_guess}")
        t_c = mpmath.findroot(slope_ratio, bracket, solver="anderson")
        f_peak = _mp_states(t_c, k1, k1_star, k2, k2_star, k3, p0)[2]

        def log_half(t):
            return mpmath.log(2 * _mp_states(t, k1, k1_star, k2, k2_star, k3, p0)[2] / f_peak)

        point = mpmath.mpf(t_c_guess) + mpmath.mpf(t_half_guess)
        bracket = (max(t_c * (1 + mpmath.mpf(10) ** -30), point * 0.9), point * 1.1)
        if not log_half(bracket[0]) > 0 > log_half(bracket[1]):
            raise AssertionError(f"no half-relaxation point within 10 % of {float(point)} ms")
        half_point = mpmath.findroot(log_half, bracket, solver="anderson")
        return t_c, half_point - t_c, f_peak


def relative_error(value, reference):
    """``|value / reference - 1|`` as a float, with the division done at the reference precision."""
    with mpmath.workdps(REFERENCE_DIGITS):
        return float(abs(mpmath.mpf(float(value)) / reference - 1))


@pytest.fixture(scope="session")
def mp_reference():
    """Namespace with ``states(t, k1, k1_star, k2, k2_star, k3, p0)``, ``features(..., t_c_guess,
    t_half_guess)`` and ``relative_error(value, reference)`` of the 40-digit reference."""
    return types.SimpleNamespace(states=_mp_states, features=_mp_features,
                                 relative_error=relative_error, digits=REFERENCE_DIGITS,
                                 amplitudes=dict(AMPLITUDES), underflow=UNDERFLOW)
