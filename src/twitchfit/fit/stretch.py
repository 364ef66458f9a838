"""emcee's stretch move with each half-ensemble's acceptance decided in one array operation.

emcee's :class:`~emcee.moves.RedBlueMove` accepts or rejects the walkers of a half-ensemble in a
Python loop, one ``random.rand()`` per walker; for the frog times fit that loop costs about as much
as the log posterior it follows. Here the same uniform numbers are drawn in one
``random.rand(n)`` call (the same stream, in the same order) and compared in one array operation,
so the chain is emcee's bit for bit (``tests/test_sampler_speed.py``). Everything else is emcee's
own: the proposal of :class:`~emcee.moves.StretchMove`, the split, the update.
"""
from __future__ import annotations

import emcee
import numpy as np
from emcee.state import State


class StretchMove(emcee.moves.StretchMove):
    """:class:`emcee.moves.StretchMove` with vectorised acceptance (see the module docstring)."""

    def propose(self, model, state):
        """One step of both half-ensembles; returns the new state and the accepted walkers."""
        nwalkers, ndim = state.coords.shape
        if nwalkers < 2 * ndim and not self.live_dangerously:
            raise RuntimeError("It is unadvisable to use a red-blue move with fewer walkers than "
                               "twice the number of dimensions.")
        self.setup(state.coords)
        accepted = np.zeros(nwalkers, dtype=bool)
        all_indices = np.arange(nwalkers)
        indices = all_indices % self.nsplits
        if self.randomize_split:
            model.random.shuffle(indices)
        for split in range(self.nsplits):
            chosen = indices == split
            sets = [state.coords[indices == j] for j in range(self.nsplits)]
            proposal, factors = self.get_proposal(sets[split], sets[:split] + sets[split + 1:],
                                                  model.random)
            new_log_probs, new_blobs = model.compute_log_prob_fn(proposal)
            walkers = all_indices[chosen]
            difference = factors + new_log_probs - state.log_prob[walkers]
            accepted[walkers] = difference > np.log(model.random.rand(walkers.size))
            state = self.update(state, State(proposal, log_prob=new_log_probs, blobs=new_blobs),
                                accepted, chosen)
        return state, accepted
