"""The chain of an unfinished fit on disk, so an interrupted run can be continued
(``fit --resume``).

:class:`Checkpoint` is an emcee backend: the sampler stores its steps in it
(``emcee.EnsembleSampler(..., backend=checkpoint)``), in memory like emcee's default
:class:`emcee.backends.Backend`, and :meth:`Checkpoint.flush` writes the whole chain to
``OUT/<name>.chain.h5`` in one block: at a convergence check once the time since the last write is
at least :data:`WRITE_COST_RATIO` times what that write took (:meth:`Checkpoint.flush_if_due`: the
first check always writes, and the writes cost at most about a tenth of the run however short the
steps between checks are), and always when the run is interrupted (Ctrl-C, SIGTERM). The file has
the layout of emcee's :class:`emcee.backends.HDFBackend` (it is made by that backend's ``reset``
and read back through its public getters), so
``emcee.backends.HDFBackend(path, read_only=True).get_chain()`` reads it. Steps are not written
through ``HDFBackend.save_step``, which opens the file at every step (2.9 ms per step measured here:
about 19 s added to the 4 s frog fit's 6500 steps).

Next to the chain the file keeps the fingerprint of what made it: the SHA-256 of the spec and of
every data file, the twitchfit version, the number of walkers and parameters, and the seed. A resume
with any of these changed is refused (one line naming the file and what changed), so a chain is
never continued with other data. It also keeps the convergence-check history, and (as emcee's
backend does) the sampler's random state after the last saved step: a sampler given the restored
checkpoint continues from the last saved step with that state, step for step the run that was never
interrupted.

A checkpoint is removed when its fit's result folder has been written.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import emcee
import numpy as np

from ..errors import DataError
from ..files import atomic_path, check_free_space

#: Suffix of a fit's checkpoint next to its result folder: ``OUT/<name>.chain.h5``.
SUFFIX = ".chain.h5"
#: The emcee HDFBackend group name.
GROUP = "mcmc"
#: Attribute holding the fingerprint (JSON).
FINGERPRINT_ATTRIBUTE = "twitchfit_fingerprint"
#: Attribute holding the convergence-check history and start details (JSON).
STATE_ATTRIBUTE = "twitchfit_state"
#: A check writes the chain only when the time since the last write is at least this many times
#: that write's duration (a rewrite of the whole chain grows with it; a short fit's steps between
#: two checks can take less time than the write).
WRITE_COST_RATIO = 10.0


def checkpoint_path(out_dir, name: str) -> Path:
    """Where the fit ``name`` writing into ``out_dir`` keeps its chain."""
    return Path(out_dir) / f"{name}{SUFFIX}"


@dataclass(frozen=True)
class SavedChain:
    """A chain read back from a checkpoint file.

    Attributes
    ----------
    chain : ndarray, shape (n_steps, nwalkers, ndim)
        Fitting coordinates.
    log_prob : ndarray, shape (n_steps, nwalkers)
    accepted : ndarray, shape (nwalkers,)
        Accepted proposals per walker so far.
    random_state : tuple
        ``numpy.random.RandomState.get_state()`` after the last saved step.
    tau_history : list of (int, tuple of float)
        Step and integrated autocorrelation times (steps) of every convergence check so far.
    ball_widened : bool
        Whether the ball of walker starts was widened.
    """

    chain: np.ndarray
    log_prob: np.ndarray
    accepted: np.ndarray
    random_state: tuple
    tau_history: list
    ball_widened: bool

    @property
    def n_steps(self) -> int:
        """Steps saved."""
        return int(self.chain.shape[0])


class Checkpoint(emcee.backends.Backend):
    """The chain of one fit: an in-memory emcee backend that is written to a file in blocks.

    Parameters
    ----------
    path : path
        The ``.chain.h5`` file.
    fingerprint : dict
        Plain-JSON description of what the chain belongs to (hashes, version, sizes, seed).

    Notes
    -----
    Give it to ``emcee.EnsembleSampler(..., backend=checkpoint)``. A fresh checkpoint is empty (the
    sampler resets it); after :meth:`restore` it holds the saved chain, and the sampler continues
    from its last sample (``sampler.get_last_sample()``, or ``run_mcmc(None, ...)``) with the saved
    random state.
    """

    def __init__(self, path, fingerprint: dict):
        super().__init__()
        self.path = Path(path)
        self.fingerprint = dict(fingerprint)
        self._written_at = None  # time.perf_counter() at the end of the last write
        self._write_seconds = 0.0

    def flush_if_due(self, tau_history, ball_widened: bool) -> bool:
        """:meth:`flush` at a convergence check if none was written yet or the time since the
        last write is at least :data:`WRITE_COST_RATIO` times that write's; returns whether it
        wrote. A kill (SIGKILL) loses the steps since the last write."""
        now = time.perf_counter()
        if (self._written_at is not None
                and now - self._written_at < WRITE_COST_RATIO * self._write_seconds):
            return False
        self.flush(tau_history, ball_widened)
        self._written_at = time.perf_counter()
        self._write_seconds = self._written_at - now
        return True

    def exists(self) -> bool:
        """Whether the file exists."""
        return self.path.is_file()

    def flush(self, tau_history, ball_widened: bool) -> None:
        """Write every completed step held in memory to the file, with the sampler's random state.

        Parameters
        ----------
        tau_history : sequence of (int, sequence of float)
            The convergence checks so far: step and integrated autocorrelation times (steps).
        ball_widened : bool
            Whether the ball of walker starts was widened.

        Notes
        -----
        Written to a temporary file and renamed, so a kill during the write leaves the previous
        checkpoint whole. Nothing is written before the first step.
        """
        n = int(self.iteration) if self.initialized else 0
        if n == 0:
            return
        check_free_space(self.path, self.chain[:n].nbytes + self.log_prob[:n].nbytes,
                         "the chain checkpoint")
        with atomic_path(self.path) as temporary:
            writer = emcee.backends.HDFBackend(str(temporary), name=GROUP)
            writer.reset(self.nwalkers, self.ndim)
            with writer.open("a") as handle:
                group = handle[GROUP]
                for name, values in (("chain", self.chain[:n]), ("log_prob", self.log_prob[:n])):
                    group[name].resize(n, axis=0)
                    group[name][...] = values
                group["accepted"][...] = self.accepted
                for index, value in enumerate(self.random_state):
                    group.attrs[f"random_state_{index}"] = value
                group.attrs["iteration"] = n
                group.attrs[FINGERPRINT_ATTRIBUTE] = json.dumps(self.fingerprint, sort_keys=True)
                group.attrs[STATE_ATTRIBUTE] = json.dumps(
                    {"tau_history": [[step, list(taus)] for step, taus in tau_history],
                     "ball_widened": bool(ball_widened)})

    def load(self) -> SavedChain:
        """Read the file back, after checking that it belongs to this fit.

        Raises
        ------
        DataError
            If the file cannot be read as a twitchfit checkpoint, or its fingerprint differs from
            this fit's (a changed spec or data file, another version, other sampler settings): the
            message names what differs.
        """
        reader = emcee.backends.HDFBackend(str(self.path), name=GROUP, read_only=True)
        try:
            with reader.open() as handle:
                stored = json.loads(handle[GROUP].attrs[FINGERPRINT_ATTRIBUTE])
                state = json.loads(handle[GROUP].attrs[STATE_ATTRIBUTE])
            n = int(reader.iteration)
            chain = np.asarray(reader.get_chain())
            log_prob = np.asarray(reader.get_log_prob())
            accepted = np.asarray(reader.accepted)
            random_state = _random_state(reader.random_state)
            history = [(int(step), tuple(float(t) for t in taus))
                       for step, taus in state["tau_history"]]
            ball_widened = bool(state["ball_widened"])
            if chain.shape[0] != n or accepted.shape != chain.shape[1:2]:
                raise ValueError(f"{chain.shape[0]} steps stored for iteration {n}")
        except (OSError, KeyError, ValueError, TypeError, AttributeError) as error:
            raise DataError(f"not a readable twitchfit chain checkpoint ({error}); remove it to "
                            "fit from the start", file=str(self.path), field=GROUP,
                            value=None) from None
        changed = sorted(key for key in set(stored) | set(self.fingerprint)
                         if stored.get(key) != self.fingerprint.get(key))
        if changed:
            key = changed[0]
            raise DataError(f"the chain was made from other inputs ({', '.join(changed)} changed: "
                            f"{stored.get(key)!r} then, {self.fingerprint.get(key)!r} now); it is "
                            "not continued with different inputs. Fit without --resume to start "
                            "again",
                            file=str(self.path), field=key, value=self.fingerprint.get(key))
        return SavedChain(chain, log_prob, accepted, random_state, history, ball_widened)

    def restore(self) -> SavedChain:
        """Load the file (see :meth:`load`) into this backend, so a sampler given it continues the
        chain.

        Returns
        -------
        SavedChain
            What was loaded (its convergence-check history continues the run's).
        """
        saved = self.load()
        n = saved.n_steps
        self.reset(saved.chain.shape[1], saved.chain.shape[2])
        self.grow(n, None)
        self.chain[:n] = saved.chain
        self.log_prob[:n] = saved.log_prob
        self.accepted = saved.accepted.astype(self.dtype)
        self.iteration = n
        self.random_state = saved.random_state
        return saved


def _random_state(elements) -> tuple:
    """The ``RandomState.get_state()`` tuple from its stored elements (HDF5 returns NumPy types)."""
    if elements is None:
        raise ValueError("no random state stored")
    name, key, position, has_gauss, cached = elements
    name = name.decode() if isinstance(name, bytes) else str(name)
    return (name, np.asarray(key, dtype=np.uint32), int(position), int(has_gauss), float(cached))
