"""The integrated autocorrelation time in fewer FFTs equals emcee's estimate (no timing).

References: :func:`emcee.autocorr.integrated_time` (``tol=0``) on the same chains, to 1e-12
relative; and the exact integrated time ``(1 + phi) / (1 - phi)`` of an AR(1) process with
coefficient ``phi``, which a long chain's estimate approaches (to 5 % here: the window truncates
the sum, and 32 walkers of 20,000 steps leave a statistical error of about 2 %).
"""
from __future__ import annotations

import emcee
import numpy as np
import pytest

from twitchfit.fit.autocorrelation import GrowingChainTime, integrated_time


def _ar1_chain(n_steps, coefficients, seed, nwalkers=32):
    """Independent AR(1) series per walker, one coefficient per parameter, started stationary."""
    rng = np.random.default_rng(seed)
    phi = np.asarray(coefficients, dtype=float)
    noise = rng.standard_normal((n_steps, nwalkers, phi.size)) * np.sqrt(1.0 - phi ** 2)
    chain = np.empty_like(noise)
    chain[0] = rng.standard_normal((nwalkers, phi.size))
    for step in range(1, n_steps):
        chain[step] = phi * chain[step - 1] + noise[step]
    return chain


@pytest.mark.parametrize("n_steps", [37, 500, 2048, 3001])
def test_equals_emcee_s_estimate(n_steps):
    # lengths a power of two, just above one, odd and short; a scale and offset per parameter
    chain = _ar1_chain(n_steps, [0.0, 0.5, 0.9, 0.98], seed=n_steps)
    chain = chain * np.array([1e-3, 1.0, 30.0, 2.0]) + np.array([5.0, -1.0, 0.0, 1e3])
    expected = emcee.autocorr.integrated_time(chain, tol=0)
    np.testing.assert_allclose(integrated_time(chain), expected, rtol=1e-12, atol=0)


def test_a_window_factor_other_than_emcee_s_default():
    chain = _ar1_chain(1000, [0.8, 0.95], seed=3)
    np.testing.assert_allclose(integrated_time(chain, c=2.0),
                               emcee.autocorr.integrated_time(chain, c=2.0, tol=0), rtol=1e-12)


def test_approaches_the_ar1_process_s_integrated_time():
    phi = np.array([0.5, 0.9])
    chain = _ar1_chain(20000, phi, seed=11)
    np.testing.assert_allclose(integrated_time(chain), (1.0 + phi) / (1.0 - phi), rtol=0.05)


def test_a_stuck_walker_gives_nan_as_emcee():
    chain = _ar1_chain(300, [0.5, 0.5], seed=5)
    chain[:, 3, 1] = 2.0  # one walker never moved in the second parameter
    with np.errstate(divide="ignore", invalid="ignore"):
        ours = integrated_time(chain)
        theirs = emcee.autocorr.integrated_time(chain, tol=0)
    assert np.isfinite(ours[0]) and np.isnan(ours[1]) and np.isnan(theirs[1])
    np.testing.assert_allclose(ours[0], theirs[0], rtol=1e-12)


def test_a_growing_chain_s_estimates_equal_the_whole_chain_s_bit_for_bit():
    chain = _ar1_chain(2600, [0.7, 0.9, 0.95], seed=8)
    growing = GrowingChainTime()
    for n_steps in (100, 200, 700, 998, 1000, 2600):  # the buffer grows twice; 998 and 1000
        # share an FFT length (2,000), so the padded buffer is reused
        np.testing.assert_array_equal(growing(chain[:n_steps]), integrated_time(chain[:n_steps]))
    # a new, shorter chain starts afresh
    other = _ar1_chain(300, [0.2, 0.4, 0.6], seed=9)
    np.testing.assert_array_equal(growing(other), integrated_time(other))
