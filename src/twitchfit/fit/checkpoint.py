"""The chain of an unfinished fit on disk, so an interrupted run can be continued (``fit --resume``).

While a fit samples, its chain is checkpointed to ``OUT/<name>.chain.h5`` every ``check_every`` steps and
when the run is interrupted (Ctrl-C). The file uses the layout of emcee's :class:`emcee.backends.HDFBackend`
(group ``mcmc``: ``chain``, ``log_prob``, ``accepted`` and the generator state as attributes), so
``emcee.backends.HDFBackend(path, read_only=True).get_chain()`` reads it. It is written in one block per
checkpoint rather than through ``HDFBackend.save_step``, which opens the file at every step (2.9 ms per
step measured here: about 19 s added to the 4 s frog fit's 6500 steps).

Next to the chain it keeps the fingerprint of what made it: the SHA-256 of the spec and of every data file,
the twitchfit version, the number of walkers and parameters, and the seed. A resume with any of these
changed is refused (one line naming the file and what changed), so a chain is never continued with other
data. It also keeps the convergence-check history and the sampler's random state after the last saved
step: the continued run is then step for step the run that was never interrupted.

A checkpoint is removed when its fit's result folder has been written.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..results.folder import atomic_path

#: Suffix of a fit's checkpoint next to its result folder: ``OUT/<name>.chain.h5``.
SUFFIX = ".chain.h5"
#: The emcee HDFBackend group name.
GROUP = "mcmc"
#: Attribute holding the fingerprint (JSON).
FINGERPRINT_ATTRIBUTE = "twitchfit_fingerprint"
#: Attribute holding the convergence-check history and start details (JSON).
STATE_ATTRIBUTE = "twitchfit_state"


def checkpoint_path(out_dir, name: str) -> Path:
    """Where the fit ``name`` writing into ``out_dir`` keeps its chain."""
    return Path(out_dir) / f"{name}{SUFFIX}"


@dataclass(frozen=True)
class SavedChain:
    """A chain read back from a checkpoint.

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
    ball_widened : bool
    """

    chain: np.ndarray
    log_prob: np.ndarray
    accepted: np.ndarray
    random_state: tuple
    tau_history: list
    ball_widened: bool

    @property
    def n_steps(self) -> int:
        return int(self.chain.shape[0])


class Checkpoint:
    """The on-disk chain of one fit.

    Parameters
    ----------
    path : path
        The ``.chain.h5`` file.
    fingerprint : dict
        Plain-JSON description of what the chain belongs to (hashes, version, sizes, seed).
    """

    def __init__(self, path, fingerprint: dict):
        self.path = Path(path)
        self.fingerprint = dict(fingerprint)

    def exists(self) -> bool:
        return self.path.is_file()

    def save(self, backend, tau_history, ball_widened: bool) -> None:
        """Write the chain held by the in-memory emcee ``backend`` (all its completed steps).

        Written to a temporary file and renamed, so a kill during the write leaves the previous
        checkpoint whole.
        """
        import h5py

        n = int(backend.iteration)
        if n == 0:
            return
        with atomic_path(self.path) as temporary, h5py.File(temporary, "w") as handle:
            group = handle.create_group(GROUP)
            group.attrs["version"] = "twitchfit"
            group.attrs["nwalkers"] = backend.nwalkers
            group.attrs["ndim"] = backend.ndim
            group.attrs["has_blobs"] = False
            group.attrs["iteration"] = n
            group.create_dataset("accepted", data=np.asarray(backend.accepted))
            group.create_dataset("chain", data=backend.chain[:n],
                                 maxshape=(None, backend.nwalkers, backend.ndim))
            group.create_dataset("log_prob", data=backend.log_prob[:n], maxshape=(None, backend.nwalkers))
            for index, value in enumerate(backend.random_state):
                group.attrs[f"random_state_{index}"] = value
            group.attrs[FINGERPRINT_ATTRIBUTE] = json.dumps(self.fingerprint, sort_keys=True)
            group.attrs[STATE_ATTRIBUTE] = json.dumps(
                {"tau_history": [[step, list(taus)] for step, taus in tau_history],
                 "ball_widened": bool(ball_widened)})

    def load(self) -> SavedChain:
        """Read the chain back, after checking that it belongs to this fit.

        Raises
        ------
        DataError
            If the file cannot be read as a twitchfit checkpoint, or its fingerprint differs from this
            fit's (a changed spec or data file, another version, other sampler settings): the message
            names what differs.
        """
        import h5py

        try:
            with h5py.File(self.path, "r") as handle:
                group = handle[GROUP]
                stored = json.loads(group.attrs[FINGERPRINT_ATTRIBUTE])
                state = json.loads(group.attrs[STATE_ATTRIBUTE])
                n = int(group.attrs["iteration"])
                chain = np.array(group["chain"][:n])
                log_prob = np.array(group["log_prob"][:n])
                accepted = np.array(group["accepted"][...])
                random_state = _random_state(tuple(value for key, value in sorted(
                    group.attrs.items(), key=lambda item: item[0]) if key.startswith("random_state_")))
                history = [(int(step), tuple(float(t) for t in taus)) for step, taus in state["tau_history"]]
                ball_widened = bool(state["ball_widened"])
                if chain.shape[0] != n or accepted.shape != chain.shape[1:2]:
                    raise ValueError(f"{chain.shape[0]} steps stored for iteration {n}")
        except (OSError, KeyError, ValueError, TypeError) as error:
            raise DataError(f"not a readable twitchfit chain checkpoint ({error}); remove it to fit from "
                            "the start", file=str(self.path), field=GROUP, value=None) from None
        changed = sorted(key for key in set(stored) | set(self.fingerprint)
                         if stored.get(key) != self.fingerprint.get(key))
        if changed:
            key = changed[0]
            raise DataError(f"the chain was made from other inputs ({', '.join(changed)} changed: "
                            f"{stored.get(key)!r} then, {self.fingerprint.get(key)!r} now); it is not "
                            "continued with different inputs. Fit without --resume to start again",
                            file=str(self.path), field=key, value=self.fingerprint.get(key))
        return SavedChain(chain, log_prob, accepted, random_state, history, ball_widened)


def _random_state(elements) -> tuple:
    """The ``RandomState.get_state()`` tuple from its stored elements (HDF5 returns NumPy types)."""
    name, key, position, has_gauss, cached = elements
    name = name.decode() if isinstance(name, bytes) else str(name)
    return (name, np.asarray(key, dtype=np.uint32), int(position), int(has_gauss), float(cached))
