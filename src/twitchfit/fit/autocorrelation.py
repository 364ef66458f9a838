"""The integrated autocorrelation time of an ensemble chain: emcee's estimator, in fewer FFTs.

:func:`integrated_time` is the estimate of :func:`emcee.autocorr.integrated_time` (``tol=0``):
per parameter, the normalised autocorrelation function of every walker's series is averaged over
the walkers, ``tau(M) = 2 sum_{t<=M} rho(t) - 1``, and the window ``M`` is the first lag with
``M >= c tau(M)`` (Sokal's rule; Goodman & Weare's ensemble average, as emcee's documentation,
"Autocorrelation analysis & convergence"). Only the arithmetic is rearranged:

- emcee transforms each walker's series twice (a complex forward and inverse FFT of length
  ``2 next_pow_two(n)``: for a chain of 11,000 steps, 32 walkers and 4 parameters 256 transforms of
  32,768 points at every convergence check). Here the series are transformed at once with a real
  FFT of the smallest fast length ``>= 2n - 1`` (zero padding that long already makes the circular
  correlation the linear one), and because the inverse transform is linear the walkers' normalised
  power spectra are averaged first: one inverse transform per parameter.
- Each walker's autocorrelation is normalised by its sum of squares about the mean, which is the
  lag-0 value emcee divides by.

The result equals emcee's to rounding (relative differences about 1e-15 on the fits' chains,
``tests/test_autocorrelation.py``); the window is the same unless ``c tau(M)`` falls within
rounding of an integer lag.
"""
from __future__ import annotations

import numpy as np
import scipy.fft

#: emcee's default step of the window search (``c`` of :func:`emcee.autocorr.integrated_time`).
WINDOW_FACTOR = 5.0


def integrated_time(chain, c: float = WINDOW_FACTOR) -> np.ndarray:
    """Integrated autocorrelation time of each parameter of an ensemble chain, steps.

    Parameters
    ----------
    chain : array_like, shape (n_steps, nwalkers, ndim)
        The chain (emcee's ``get_chain()``), in the coordinates it was sampled in.
    c : float
        Window factor: the sum runs to the first lag ``M >= c tau(M)`` (or to the end).

    Returns
    -------
    ndarray, shape (ndim,)
        The estimates; NaN for a parameter where a walker's series is constant (as emcee's).
    """
    chain = np.asarray(chain, dtype=float)
    return _series_integrated_time(np.ascontiguousarray(np.transpose(chain, (2, 1, 0))), c)


class GrowingChainTime:
    """:func:`integrated_time` of a chain that grows between calls, equal to it bit for bit.

    A sampler's chain only gains steps, so the walkers' series (the chain transposed, each series
    contiguous: a strided copy that costs as much as the FFT) are kept and only the new steps
    copied at each call. A chain shorter than the last one starts afresh.

    Parameters
    ----------
    c : float
        As for :func:`integrated_time`.
    """

    def __init__(self, c: float = WINDOW_FACTOR):
        self.c = c
        self._series = None
        self._n_steps = 0
        self._padded = None

    def __call__(self, chain) -> np.ndarray:
        """:func:`integrated_time` of ``chain`` (n_steps, nwalkers, ndim), whose first steps are
        those of the previous call's chain."""
        chain = np.asarray(chain, dtype=float)
        n_steps, nwalkers, ndim = chain.shape
        series = self._series
        if (series is None or n_steps < self._n_steps
                or series.shape[:2] != (ndim, nwalkers)):
            series, self._n_steps = np.empty((ndim, nwalkers, max(n_steps, 1))), 0
            self._padded = None
        if n_steps > series.shape[2]:  # room for as many steps again
            grown = np.empty((ndim, nwalkers, 2 * n_steps))
            grown[:, :, :self._n_steps] = series[:, :, :self._n_steps]
            series = grown
        series[:, :, self._n_steps:n_steps] = np.transpose(chain[self._n_steps:], (2, 1, 0))
        self._series, self._n_steps = series, n_steps
        # the zero-padded buffer of the FFT is kept while its length is: the chain only grows, so
        # its tail beyond the steps is still zero (large fresh arrays cost page faults)
        length = _padded_length(n_steps)
        if self._padded is None or self._padded.shape[2] != length:
            self._padded = np.zeros((ndim, nwalkers, length))
        return _series_integrated_time(series[:, :, :n_steps], self.c, self._padded)


def _padded_length(n_steps: int) -> int:
    """The FFT length: the smallest fast one at which the circular correlation is the linear."""
    return scipy.fft.next_fast_len(2 * n_steps - 1, real=True)


def _series_integrated_time(series, c: float, padded=None) -> np.ndarray:
    """:func:`integrated_time` of the walkers' series, shape (ndim, nwalkers, n_steps), each
    series contiguous; ``padded`` a zero buffer (ndim, nwalkers, FFT length) to use, whose part
    beyond ``n_steps`` must be zero (it is left so)."""
    ndim, nwalkers, n_steps = series.shape
    if padded is None:
        padded = np.zeros((ndim, nwalkers, _padded_length(n_steps)))
    length = padded.shape[2]
    centred = padded[:, :, :n_steps]
    np.subtract(series, series.mean(axis=2, keepdims=True), out=centred)
    sum_of_squares = np.einsum("dwt,dwt->dw", centred, centred)
    spectrum = scipy.fft.rfft(padded, axis=2)
    power = spectrum.real  # |X|^2 = re^2 + im^2, written over the spectrum's real parts
    np.square(power, out=power)
    power += np.square(spectrum.imag)
    # the mean over walkers of each normalised autocorrelation function, by linearity in the
    # spectrum
    mean_power = np.einsum("dwf,dw->df", power, 1.0 / (nwalkers * sum_of_squares))
    rho = scipy.fft.irfft(mean_power, n=length, axis=1)[:, :n_steps]
    taus = 2.0 * np.cumsum(rho, axis=1) - 1.0
    lags = np.arange(n_steps)
    tau = np.empty(ndim)
    for d in range(ndim):
        inside = lags < c * taus[d]
        window = int(np.argmin(inside)) if np.any(inside) else n_steps - 1
        tau[d] = taus[d, window]
    return tau
