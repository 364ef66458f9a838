"""Stage 2: the Bayesian posterior with emcee, run until converged by emcee's own rule.

The ensemble is evaluated all at once (``vectorize=True``) with the exact model. Walkers start in a
small ball around the least-squares optimum, inside the bounds and constraints (:data:`START`);
they move by the spec's ``[mcmc] moves`` (:mod:`twitchfit.fit.moves`); with the stretch move and a
problem that has a compiled log posterior, the steps between two checks run in one compiled call
(:mod:`twitchfit.fit.compiled_stretch`), the same chain as emcee's loop. Every ``check_every``
steps the integrated autocorrelation time ``tau`` is estimated (emcee's estimator,
:func:`twitchfit.fit.autocorrelation.integrated_time`); the run is converged when the
chain is longer than ``min_tau_multiple * tau`` for every parameter and the estimate changed by
less than ``tau_rtol`` since the previous check (the rule of emcee's documentation, "Saving &
monitoring progress"). Otherwise it stops at ``max_steps`` and is flagged as not converged.

Burn-in is ``2 max(tau)`` and thinning ``max(1, min(tau) / 2)``; the effective sample size of each
parameter is ``nwalkers * (n_steps - burn) / tau``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import emcee
import numpy as np

from ..errors import FitError
from ..files import finite_or_none
from . import compiled_stretch
from .autocorrelation import GrowingChainTime
from .moves import make_moves
from .problem import Problem
from .progress import end_bar, step_bar
from .start_ball import gaussian_ball
from .step_loop import sample_steps
from .workers import stop_on_interrupt, stop_requested

#: Relative size of the ball of walker starts around the optimum.
BALL_SCALE = 1e-3
#: Where the walkers start: ``"ball"``, the small ball of :func:`initial_ball`; or ``"gaussian"``,
#: drawn from the Gaussian approximation of the posterior at the optimum
#: (:func:`twitchfit.fit.start_ball.gaussian_ball`), falling back to the ball where there is none.
#: On the three frog specs the Gaussian start did not lower the steps to convergence
#: (benchmarks/bench_sampler.py), so the ball stays.
START = "ball"
#: Run the stretch move's steps compiled where the problem has a compiled log posterior
#: (:mod:`twitchfit.fit.compiled_stretch`; the same chain as emcee's loop). False: always emcee's
#: loop (benchmarks compare the two).
COMPILED = True


class EnsembleSampler(emcee.EnsembleSampler):
    """emcee's sampler for a vectorised log-probability without blobs.

    emcee's :meth:`~emcee.EnsembleSampler.compute_log_prob` handles per-walker results that may
    carry blobs: it tries ``len()`` of every walker's value and converts them one by one, which
    costs as much per call as the frog fit's whole log posterior. The log posterior of a
    :class:`Problem` returns one float array and no blobs, so the result is used as it is; the
    checks of the coordinates are emcee's.
    """

    def compute_log_prob(self, coords):
        """The log posterior of every walker in ``coords`` (m, ndim), and no blobs."""
        if not np.isfinite(coords).all():  # one test of every step; emcee's messages
            if np.any(np.isinf(coords)):
                raise ValueError("At least one parameter value was infinite")
            raise ValueError("At least one parameter value was NaN")
        return np.asarray(self.log_prob_fn(coords), dtype=float).reshape(-1), None

    def sample(self, initial_state, **options):
        """emcee's loop without a copy of the random state at every step (:mod:`.step_loop`)."""
        return sample_steps(self, initial_state, **options)


@dataclass(frozen=True)
class PosteriorResult:
    """The posterior sample and its diagnostics.

    Attributes
    ----------
    names : tuple of str
        Varied parameters.
    samples : ndarray, shape (n_draws, nwalkers, ndim)
        Natural values after burn-in and thinning (draw, walker/chain, parameter).
    log_prob : ndarray, shape (n_draws, nwalkers)
        Log posterior (fitting coordinates) of each kept sample.
    full_chain : ndarray, shape (n_steps, nwalkers, ndim)
        The whole chain in natural values, for trace plots.
    derived : dict of str to ndarray, each (n_draws, nwalkers)
        Derived quantities per kept sample.
    acceptance_fraction : ndarray, shape (nwalkers,)
    tau : ndarray, shape (ndim,)
        Integrated autocorrelation times, steps.
    n_steps, burn, thin : int
    ess : ndarray, shape (ndim,)
        Effective sample sizes.
    converged : bool
    tau_history : tuple of (int, tuple of float)
        Steps and tau at each check.
    seed : int
    ball_widened : bool
        True when the ball of walker starts had to be widened to find starts with a finite
        posterior.
    """

    names: tuple
    samples: np.ndarray
    log_prob: np.ndarray
    full_chain: np.ndarray
    derived: dict
    acceptance_fraction: np.ndarray
    tau: np.ndarray
    n_steps: int
    burn: int
    thin: int
    ess: np.ndarray
    converged: bool
    tau_history: tuple
    seed: int
    ball_widened: bool = False

    def flat_samples(self) -> np.ndarray:
        """Kept samples as (n, ndim)."""
        return self.samples.reshape(-1, self.samples.shape[-1])

    def diagnostics(self) -> dict:
        """Plain-JSON diagnostics."""
        return {
            "acceptance_fraction": float(np.mean(self.acceptance_fraction)),
            "acceptance_fraction_min": float(np.min(self.acceptance_fraction)),
            "acceptance_fraction_max": float(np.max(self.acceptance_fraction)),
            "tau": {name: finite_or_none(t) for name, t in zip(self.names, self.tau)},
            "n_steps": self.n_steps,
            "chain_length_in_tau": finite_or_none(self.n_steps / float(np.max(self.tau))),
            "burn": self.burn,
            "thin": self.thin,
            "n_draws": int(self.samples.shape[0] * self.samples.shape[1]),
            "ess": {name: finite_or_none(e) for name, e in zip(self.names, self.ess)},
            "converged": self.converged,
            "nwalkers": int(self.samples.shape[1]),
            "seed": self.seed,
            "tau_history": [{"step": step, "tau": [finite_or_none(t) for t in taus]}
                            for step, taus in self.tau_history],
        }


def initial_ball(problem: Problem, centre, nwalkers: int, rng) -> tuple[np.ndarray, bool]:
    """Walker starts around ``centre`` (fitting coordinates), all with a finite log posterior.

    Each coordinate is perturbed by :data:`BALL_SCALE` times ``max(1, |centre|)``; points outside
    the bounds or the order constraint (an optimum on a constraint boundary puts half of them there)
    are drawn again. After every 100 rejections in a row the ball is widened by 2; the second value
    returned says whether that happened.
    """
    centre = np.asarray(centre, dtype=float)
    width = BALL_SCALE * np.maximum(1.0, np.abs(centre))
    starts = []
    attempts = 0
    rejected = 0
    widened = False
    while len(starts) < nwalkers:
        attempts += 1
        if attempts > 10000 * nwalkers:
            raise FitError("could not place walkers with a finite posterior around the "
                           "least-squares optimum", field="mcmc", value=None)
        candidate = centre + width * rng.standard_normal(centre.size)
        if np.isfinite(problem.log_posterior(candidate[None, :])[0]):
            starts.append(candidate)
            rejected = 0
        else:
            rejected += 1
            if rejected % 100 == 0:
                width = width * 2.0
                widened = True
    return np.array(starts), widened


def advance(sampler, problem: Problem, initial, iterations: int, check_every: int,
            skip_initial_state_check: bool = False):
    """Run ``iterations`` steps of ``sampler`` (whose log probability is ``problem``'s) from
    ``initial``, yielding the number of steps of each block once it is in the backend.

    The compiled stretch steps (:mod:`twitchfit.fit.compiled_stretch`, in blocks that end at
    multiples of ``check_every``) where the problem and the moves allow it and
    :data:`COMPILED` is true; else emcee's loop (:meth:`EnsembleSampler.sample`), one step at a
    time. Both give the same chain.
    """
    posterior = problem.compiled_log_posterior() if COMPILED else None
    if compiled_stretch.usable(sampler, posterior):
        yield from compiled_stretch.compiled_steps(
            sampler, initial, iterations, posterior, check_every,
            skip_initial_state_check=skip_initial_state_check)
        return
    for _ in sampler.sample(initial, iterations=iterations, progress=False,
                            skip_initial_state_check=skip_initial_state_check):
        yield 1


def sample_posterior(problem: Problem, centre, settings, progress=None,
                     progress_callback=None, checkpoint=None,
                     resume: bool = False) -> PosteriorResult:
    """Run emcee from a ball around ``centre`` (fitting coordinates) until converged or
    ``max_steps``.

    Parameters
    ----------
    problem : Problem
    centre : ndarray, shape (ndim,)
        The least-squares optimum in fitting coordinates.
    settings : twitchfit.inputs.spec.McmcSettings
        ``nwalkers, max_steps, seed, min_tau_multiple, tau_rtol, check_every, progress`` and
        ``moves`` (:func:`twitchfit.fit.moves.make_moves`).
    progress : bool or "always", optional
        Show a bar of the steps (:func:`twitchfit.fit.progress.show_progress`: by default only
        when stderr is a terminal); default ``settings.progress``.
    progress_callback : callable, optional
        Called as ``progress_callback(step, max_steps)`` every ``check_every`` steps (for batch
        runners).
    checkpoint : twitchfit.fit.checkpoint.Checkpoint, optional
        The sampler's backend: the chain is written to its file every ``check_every`` steps and when
        the run is interrupted.
    resume : bool
        Continue the chain saved in ``checkpoint`` (when there is one) instead of starting afresh.
        The sampler's random state after the last complete step and the convergence-check history
        are saved with the chain, so the continued run is step for step the uninterrupted one (from
        a periodic checkpoint after a kill, or from the last complete step after Ctrl-C).

    Returns
    -------
    PosteriorResult

    Raises
    ------
    KeyboardInterrupt
        After saving the chain so far to ``checkpoint``.
    """
    saved = (checkpoint.restore() if checkpoint is not None and resume and checkpoint.exists()
             else None)
    # A restored checkpoint holds the chain so far and the random state after its last step: the
    # sampler continues from there. Otherwise the backend (the checkpoint, or emcee's in-memory
    # default) is reset.
    sampler = EnsembleSampler(settings.nwalkers, problem.ndim, problem.log_posterior,
                              vectorize=True, moves=make_moves(settings.moves),
                              backend=checkpoint)
    if saved is None:
        sampler.reset()  # a checkpoint object that already held steps starts empty too
        initial = (gaussian_ball(problem, centre, settings.nwalkers,
                                 np.random.default_rng(settings.seed))
                   if START == "gaussian" else None)
        widened = False
        if initial is None:
            rng = np.random.default_rng(settings.seed)
            initial, widened = initial_ball(problem, centre, settings.nwalkers, rng)
        sampler.random_state = np.random.RandomState(settings.seed).get_state()
        history = []
    else:
        initial = sampler.get_last_sample()
        widened = saved.ball_widened
        history = list(saved.tau_history)
    converged = False
    integrated_time = GrowingChainTime()  # the walkers' series kept between the checks

    def check(step) -> bool:
        """emcee's convergence rule at ``step`` against the previous check in ``history``."""
        nonlocal converged
        if progress_callback is not None:
            progress_callback(step, settings.max_steps)
        previous = np.asarray(history[-1][1]) if history else None
        tau = integrated_time(sampler.get_chain())
        history.append((step, tuple(float(t) for t in tau)))
        if previous is not None and np.all(np.isfinite(tau)):
            long_enough = np.all(tau * settings.min_tau_multiple < step)
            settled = np.all(np.abs(previous - tau) / tau < settings.tau_rtol)
            converged = bool(long_enough and settled)
        return converged

    # A run interrupted during a convergence check saved that step but not its check: do it now.
    interrupted_check = (saved is not None and sampler.iteration % settings.check_every == 0
                         and (not history or history[-1][0] != sampler.iteration))
    remaining = max(0, settings.max_steps - sampler.iteration)
    bar = step_bar(sampler.iteration, settings.max_steps,
                   settings.progress if progress is None else progress)
    try:
        with stop_on_interrupt():
            if not (interrupted_check and check(sampler.iteration)):
                # A resumed state was already accepted as a start once: emcee's check is not
                # repeated.
                for advanced in advance(sampler, problem, initial, remaining,
                                        settings.check_every,
                                        skip_initial_state_check=saved is not None):
                    bar.update(advanced)
                    if stop_requested():
                        raise KeyboardInterrupt
                    if sampler.iteration % settings.check_every:
                        continue
                    if check(sampler.iteration):
                        break
                    if checkpoint is not None:
                        checkpoint.flush_if_due(history, widened)
    except KeyboardInterrupt:
        bar.close()
        if checkpoint is not None:
            checkpoint.flush(history, widened)
        raise
    finally:
        end_bar(bar, sampler.iteration)  # an interrupted run's bar stays where it stopped
    n_steps = sampler.iteration
    # The last check's estimate is of this very chain (a converged run stops at a check): reused.
    tau = (np.array(history[-1][1]) if history and history[-1][0] == n_steps
           else integrated_time(sampler.get_chain()))
    tau_max = float(np.max(tau)) if np.all(np.isfinite(tau)) else n_steps / 2.0
    tau_min = float(np.min(tau)) if np.all(np.isfinite(tau)) else 1.0
    burn = int(min(n_steps // 2, math.ceil(2.0 * tau_max)))
    thin = max(1, int(0.5 * tau_min))
    chain_u = sampler.get_chain(discard=burn, thin=thin)
    log_prob = sampler.get_log_prob(discard=burn, thin=thin)
    samples = problem.to_natural(chain_u)
    flat = samples.reshape(-1, problem.ndim)
    derived_flat = problem.derived(flat)
    derived = {name: np.asarray(values).reshape(samples.shape[:2])
               for name, values in derived_flat.items()}
    ess = settings.nwalkers * (n_steps - burn) / np.asarray(tau, dtype=float)
    return PosteriorResult(
        names=problem.varied_names,
        samples=samples,
        log_prob=log_prob,
        full_chain=problem.to_natural(sampler.get_chain()),
        derived=derived,
        acceptance_fraction=np.asarray(sampler.acceptance_fraction),
        tau=np.asarray(tau, dtype=float),
        n_steps=int(n_steps),
        burn=burn,
        thin=thin,
        ess=ess,
        converged=converged,
        tau_history=tuple(history),
        seed=settings.seed,
        ball_widened=widened,
    )


def describe_distribution(values) -> dict:
    """Mean, sd, median, 5 % and 95 % quantiles of a sample (plain JSON; non-finite values
    dropped)."""
    values = np.asarray(values, dtype=float).ravel()
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"mean": None, "sd": None, "median": None, "q05": None, "q95": None, "n": 0,
                "n_non_finite": int(values.size)}
    q05, median, q95 = np.quantile(finite, [0.05, 0.5, 0.95])
    return {"mean": float(np.mean(finite)),
            "sd": float(np.std(finite, ddof=1)) if finite.size > 1 else 0.0,
            "median": float(median), "q05": float(q05), "q95": float(q95), "n": int(finite.size),
            "n_non_finite": int(values.size - finite.size)}
