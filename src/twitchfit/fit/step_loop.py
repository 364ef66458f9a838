"""emcee's sampling loop without the per-step copy of the random state.

:meth:`emcee.EnsembleSampler.sample` copies the generator's state into every step's
:class:`~emcee.state.State` (``RandomState.get_state()``: a new 624-word array and a tuple, about
0.1 ms, as much as a tenth of a frog-fit step) so that a backend could store it, and draws the
move with ``RandomState.choice`` even when there is only one. Emcee's in-memory backend never
reads the copy (a chain checkpoint does: it saves the state after the last complete step, also
when Ctrl-C arrives in the middle of a step, so with any other backend every step is copied as
emcee does). :func:`sample_steps` is emcee's loop for the case the fit uses (no thinning, no
tuning, stored steps, no pool) with the state copied only into the last step's state when the
backend is emcee's in-memory one: the fits without a checkpoint (``run_fit``, calibration
replicates, benchmarks). A single move is chosen by one uniform draw, which is what ``choice``
draws for it, so the random stream, the chain and every log posterior are emcee's bit for bit
(``tests/test_step_loop.py``). Every other case is emcee's own loop.

emcee's in-memory backend makes room for the steps by concatenating its empty chain with an empty
array of ``max_steps`` steps, which writes all of it (20 MB for 20,000 steps of 32 walkers and four
parameters, most of which a converged run never uses); for an empty chain the array is made
directly, so only the steps run are ever written.
"""
from __future__ import annotations

import emcee
import numpy as np
from emcee.ensemble import walkers_independent
from emcee.model import Model
from emcee.state import State

#: emcee's defaults of the options :func:`sample_steps` handles itself.
_DEFAULTS = {"tune": False, "thin_by": 1, "store": True, "thin": None, "log_prob0": None,
             "rstate0": None, "blobs0": None, "progress_kwargs": None}


def _is_default(name: str, value) -> bool:
    if name not in _DEFAULTS:
        return False
    default = _DEFAULTS[name]
    return value is None if default is None else (isinstance(value, (bool, int))
                                                  and value == default)


def start_state(sampler, initial_state, iterations: int, skip_initial_state_check=False):
    """emcee's preparation of a run of ``iterations`` steps: the initial state checked, its log
    probability computed where it is missing, the sampler's random state set from it, and the
    backend given room for the steps (without copying an empty chain; see the module
    docstring).

    Returns
    -------
    emcee.state.State
        A copy of the initial state, with its log probability.
    """
    state = State(initial_state, copy=True)
    if np.shape(state.coords) != (sampler.nwalkers, sampler.ndim):
        raise ValueError(f"incompatible input dimensions {np.shape(state.coords)}")
    if not skip_initial_state_check and not walkers_independent(state.coords):
        raise ValueError("Initial state has a large condition number. Make sure that your "
                         "walkers are linearly independent for the best performance")
    sampler.random_state = state.random_state  # emcee's: a missing state changes nothing
    if state.log_prob is None:
        state.log_prob, state.blobs = sampler.compute_log_prob(state.coords)
    if np.shape(state.log_prob) != (sampler.nwalkers,):
        raise ValueError("incompatible input dimensions")
    if np.any(np.isnan(state.log_prob)):
        raise ValueError("The initial log_prob was NaN")
    backend = sampler.backend
    if (type(backend) is not emcee.backends.Backend or state.blobs is not None
            or len(backend.chain)):
        backend.grow(iterations, state.blobs)
    else:  # emcee's grow of an empty chain, without copying it into a new array
        backend._check_blobs(None)
        backend.chain = np.empty((iterations, backend.nwalkers, backend.ndim), dtype=backend.dtype)
        backend.log_prob = np.empty((iterations, backend.nwalkers), dtype=backend.dtype)
    return state


def sample_steps(sampler, initial_state, iterations=1, skip_initial_state_check=False,
                 progress=False, **options):
    """:meth:`emcee.EnsembleSampler.sample` with the state copied only where it is read.

    Parameters
    ----------
    sampler : emcee.EnsembleSampler
    initial_state, iterations, skip_initial_state_check, progress, options
        As for :meth:`emcee.EnsembleSampler.sample`; any option other than the defaults
        (``tune``, ``thin_by``, ``store``, the deprecated ones), a progress bar, a pool or an
        unbounded run is handed to emcee's own loop.

    Yields
    ------
    emcee.state.State
        The ensemble after each step; its ``random_state`` is set in the last one only with
        emcee's in-memory backend, in every one with any other (as emcee does).
    """
    if (progress or iterations is None or sampler.pool is not None
            or any(not _is_default(name, value) for name, value in options.items())):
        yield from emcee.EnsembleSampler.sample(
            sampler, initial_state, iterations=iterations,
            skip_initial_state_check=skip_initial_state_check, progress=progress, **options)
        return
    state = start_state(sampler, initial_state, iterations, skip_initial_state_check)
    backend = sampler.backend
    copy_each_step = type(backend) is not emcee.backends.Backend  # only emcee's never reads it
    random = sampler._random
    model = Model(sampler.log_prob_fn, sampler.compute_log_prob, map, random)
    moves, weights = sampler._moves, sampler._weights
    single = len(moves) == 1
    for i in range(iterations):
        if single:
            random.random_sample()  # what choice(moves, p=weights) draws for one move
            move = moves[0]
        else:
            move = random.choice(moves, p=weights)
        state, accepted = move.propose(model, state)
        if copy_each_step or i == iterations - 1:
            state.random_state = random.get_state()
        backend.save_step(state, accepted)
        yield state
