"""emcee's stretch move, many steps in one compiled call, for a problem with a compiled posterior.

A sampler step of the frog times fit costs a few microseconds of arithmetic per walker, and about
twenty times that in Python: emcee's loop, the move, a dozen NumPy calls on arrays of sixteen
numbers and the log posterior's argument handling, twice per step. Where the problem has a
compiled log posterior (:meth:`twitchfit.fit.problem.Problem.compiled_log_posterior`) and the
spec's moves are ``stretch``, :func:`compiled_steps` runs the steps between two convergence checks
in one numba call, :func:`_stretch_steps`, which is :func:`twitchfit.fit.step_loop.sample_steps`
with :class:`twitchfit.fit.moves.StretchMove` step for step:

- per step, the draw emcee makes to choose the move, the shuffle of the walkers between the two
  half-ensembles (``randomize_split``), then for each half its stretch factors, its partners, the
  log posterior of the proposals and the acceptance draws, in that order, from the sampler's own
  ``RandomState`` stream (:mod:`twitchfit.fit.legacy_random`, the same words);
- the same proposal and acceptance arithmetic, and the log posterior of
  :mod:`twitchfit.fit.compiled_posterior` (equal to the Python one bit for bit).

So the chain, the log posteriors, the acceptance counts and the random state after each block are
those of the Python loop (``tests/test_compiled_sampler.py``). The one possible difference: the
acceptance compares ``log(u)`` with ``(ndim - 1) log(z)`` plus a difference of log posteriors, and
NumPy's vectorised logarithm may differ from the C library's in the last bit, which changes a
decision only where the two sides agree to about 1e-16.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .compiled_posterior import log_posterior_kernel
from .legacy_random import (
    random_below,
    random_double,
    restore_state,
    shuffle_in_place,
    state_arrays,
)
from .moves import StretchMove
from .step_loop import start_state

#: Status codes of :func:`_stretch_steps`.
_DONE, _NOT_FINITE = 0, 1


@numba.njit(cache=True)
def _stretch_steps(coords, log_prob, a, key, position, table, order, sources, fixed, values,
                   spreads, counts, log_sigmas, constants, time, step, data, trace_noise,
                   trace_constant, chain, log_probs, accepted):
    """``chain.shape[0]`` stretch steps from ``coords`` (nwalkers, ndim) and ``log_prob``, both
    updated in place; every step's coordinates and log posteriors go to ``chain`` and
    ``log_probs``, acceptances are added to ``accepted``. Returns ``(steps done, status)``."""
    nwalkers, ndim = coords.shape
    split = np.empty(nwalkers, dtype=np.int64)
    walkers = np.empty(nwalkers, dtype=np.int64)
    complement = np.empty(nwalkers, dtype=np.int64)
    proposal = np.empty((nwalkers, ndim))
    factors = np.empty(nwalkers)
    new = np.empty(nwalkers)
    for done in range(chain.shape[0]):
        random_double(key, position)  # emcee's choice of the move (one move)
        for i in range(nwalkers):
            split[i] = i % 2
        shuffle_in_place(key, position, split)
        for half in range(2):
            count = 0
            others = 0
            for i in range(nwalkers):  # this half's walkers, then the others, each in order
                if split[i] == half:
                    walkers[count] = i
                    count += 1
                else:
                    complement[others] = i
                    others += 1
            for i in range(count):
                z = (a - 1.0) * random_double(key, position) + 1.0
                factors[i] = z * z / a
            for i in range(count):
                partner = complement[random_below(key, position, others)]
                z = factors[i]
                for j in range(ndim):
                    x = coords[partner, j]
                    value = x - (x - coords[walkers[i], j]) * z
                    if not math.isfinite(value):
                        return done, _NOT_FINITE
                    proposal[i, j] = value
                factors[i] = (ndim - 1.0) * math.log(z)
            log_posterior_kernel(proposal[:count], table, order, sources, fixed, values, spreads,
                                 counts, log_sigmas, constants, time, step, data, trace_noise,
                                 trace_constant, new[:count])
            for i in range(count):
                walker = walkers[i]
                difference = factors[i] + new[i] - log_prob[walker]
                if difference > math.log(random_double(key, position)):
                    for j in range(ndim):
                        coords[walker, j] = proposal[i, j]
                    log_prob[walker] = new[i]
                    accepted[walker] += 1.0
        for i in range(nwalkers):
            for j in range(ndim):
                chain[done, i, j] = coords[i, j]
            log_probs[done, i] = log_prob[i]
    return chain.shape[0], _DONE


def usable(sampler, posterior) -> bool:
    """Whether :func:`compiled_steps` can run ``sampler``: a compiled posterior, the single
    stretch move with emcee's two randomised halves, and enough walkers (emcee raises otherwise,
    which its own loop then does)."""
    moves = sampler._moves
    if posterior is None or len(moves) != 1 or type(moves[0]) is not StretchMove:
        return False
    move = moves[0]
    return (move.nsplits == 2 and move.randomize_split and sampler.pool is None
            and (sampler.nwalkers >= 2 * sampler.ndim or move.live_dangerously))


def compiled_steps(sampler, initial_state, iterations: int, posterior, check_every: int,
                   skip_initial_state_check: bool = False):
    """Run ``iterations`` steps of ``sampler`` in compiled blocks that end at multiples of
    ``check_every``.

    Parameters
    ----------
    sampler : twitchfit.fit.sampling.EnsembleSampler
        With the stretch move (:func:`usable`); its backend and random state advance as with
        :meth:`~twitchfit.fit.sampling.EnsembleSampler.sample`.
    initial_state : ndarray or emcee.state.State
    iterations : int
    posterior : twitchfit.fit.compiled_posterior.CompiledPosterior
        The compiled form of the sampler's log probability.
    check_every : int
        Steps between convergence checks (a block never crosses a multiple of it).
    skip_initial_state_check : bool

    Yields
    ------
    int
        The steps of each block, after they are in the backend.
    """
    state = start_state(sampler, initial_state, iterations, skip_initial_state_check)
    coords = np.array(state.coords, dtype=np.float64, order="C")
    log_prob = np.array(state.log_prob, dtype=np.float64, order="C")
    backend, random = sampler.backend, sampler._random
    a = float(sampler._moves[0].a)
    arguments = posterior.arguments()
    done = 0
    while done < iterations:
        start = int(backend.iteration)
        steps = min(iterations - done, check_every - start % check_every)
        key, position, rest = state_arrays(random)
        accepted = np.zeros(sampler.nwalkers)
        finished, status = _stretch_steps(
            coords, log_prob, a, key, position, *arguments, backend.chain[start:start + steps],
            backend.log_prob[start:start + steps], accepted)
        if status != _DONE:
            raise ValueError("At least one parameter value was infinite")  # emcee's message
        restore_state(random, key, position, rest)
        backend.accepted += accepted
        backend.random_state = random.get_state()
        backend.iteration = start + finished
        done += finished
        yield finished
