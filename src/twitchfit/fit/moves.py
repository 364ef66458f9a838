"""The emcee moves a spec can choose (``[mcmc] moves``), each with vectorised acceptance.

emcee's :class:`~emcee.moves.RedBlueMove` accepts or rejects the walkers of a half-ensemble in a
Python loop, one ``random.rand()`` per walker; for the frog times fit that loop costs about as much
as the log posterior it follows. Here the same uniform numbers are drawn in one
``random.rand(n)`` call (the same stream, in the same order) and compared in one array operation,
so the chain is emcee's bit for bit (``tests/test_sampler_speed.py``, ``tests/test_moves.py``).
Everything else is emcee's own: the proposals of :class:`~emcee.moves.StretchMove` and
:class:`~emcee.moves.DEMove`, the split, the update, and the choice of a move from a weighted
mixture (by the sampler's random state, so a resumed chain continues the same stream).

The snooker proposal is emcee's with the correction of emcee pull request 531 (merged 2024-12,
after the 3.1.6 release installed here): emcee 3.1.6's :class:`~emcee.moves.DESnookerMove` scales
its step by ``delta / sqrt(|delta|)`` instead of the unit vector ``delta / |delta|`` and weighs the
acceptance by ``(d - 1) / 2`` instead of ``d - 1`` times the log ratio of the distances (ter Braak
& Vrugt 2008, eq. 4), so it does not leave the posterior invariant: started from exact draws of a
9-dimensional Gaussian it shrinks the variances to about 0.63 of theirs, and emcee's
"DE 0.8 + snooker 0.2" mixture to 0.95 (``tests/test_moves.py`` checks the corrected mixture).

The named sets (:data:`MOVE_SETS`):

- ``"stretch"``: the affine-invariant stretch move (Goodman & Weare 2010), emcee's default.
- ``"de_snooker"``: differential evolution 80 % and its snooker variant 20 % (ter Braak & Vrugt
  2008; the mixture of emcee's documentation, "Using different moves"). Its autocorrelation times
  are about a third of the stretch move's on the frog fits (``benchmarks/bench_moves.py``).
"""
from __future__ import annotations

import emcee
import numpy as np
from emcee.state import State


class VectorisedAcceptance:
    """Mixin for an :class:`emcee.moves.RedBlueMove`: its ``propose`` with the acceptance of each
    half-ensemble decided in one array operation (see the module docstring)."""

    def propose(self, model, state):
        """One step of every sub-ensemble; returns the new state and the accepted walkers.

        emcee's :meth:`~emcee.moves.RedBlueMove.propose` with the walkers of each sub-ensemble
        found once (their indices, in emcee's order) and the accepted proposals written into the
        state's arrays in place, which is what emcee's ``update`` does through boolean masks and a
        new :class:`~emcee.state.State` per sub-ensemble. Where the log probability returns blobs,
        emcee's ``update`` is used.
        """
        coords, log_prob = state.coords, state.log_prob
        nwalkers, ndim = coords.shape
        if nwalkers < 2 * ndim and not self.live_dangerously:
            raise RuntimeError("It is unadvisable to use a red-blue move with fewer walkers than "
                               "twice the number of dimensions.")
        self.setup(coords)
        random = model.random
        accepted = np.zeros(nwalkers, dtype=bool)
        indices = np.arange(nwalkers) % self.nsplits
        if self.randomize_split:
            random.shuffle(indices)
        members = [np.flatnonzero(indices == j) for j in range(self.nsplits)]
        for split, walkers in enumerate(members):
            sets = [coords[rows] for rows in members]  # after the previous split's update
            proposal, factors = self.get_proposal(sets[split], sets[:split] + sets[split + 1:],
                                                  random)
            new_log_probs, new_blobs = model.compute_log_prob_fn(proposal)
            difference = factors + new_log_probs - log_prob[walkers]
            taken = difference > np.log(random.rand(walkers.size))
            if new_blobs is not None:
                accepted[walkers] = taken
                state = self.update(state, State(proposal, log_prob=new_log_probs,
                                                 blobs=new_blobs), accepted, indices == split)
                coords, log_prob = state.coords, state.log_prob
                continue
            moved = walkers[taken]
            coords[moved] = proposal[taken]
            log_prob[moved] = new_log_probs[taken]
            accepted[moved] = True
        return state, accepted


class StretchMove(VectorisedAcceptance, emcee.moves.StretchMove):
    """:class:`emcee.moves.StretchMove` with vectorised acceptance."""

    def get_proposal(self, s, c, random):
        """emcee's stretch proposals for the walkers ``s`` (n, ndim) from the complementary sets
        ``c``, with the same random numbers and arithmetic; the chosen partners are gathered once
        (emcee indexes them twice) and a single complementary set is not copied."""
        c = c[0] if len(c) == 1 else np.concatenate(c, axis=0)
        count, ndim = s.shape
        zz = ((self.a - 1.0) * random.rand(count) + 1) ** 2.0 / self.a
        factors = (ndim - 1.0) * np.log(zz)
        partners = c[random.randint(len(c), size=(count,))]
        return partners - (partners - s) * zz[:, None], factors


class DEMove(VectorisedAcceptance, emcee.moves.DEMove):
    """:class:`emcee.moves.DEMove` with vectorised acceptance."""


class DESnookerMove(VectorisedAcceptance, emcee.moves.DESnookerMove):
    """:class:`emcee.moves.DESnookerMove` with vectorised acceptance and the corrected proposal
    (see the module docstring)."""

    def get_proposal(self, s, c, random):
        """Snooker proposals for the walkers ``s`` (n, ndim) from the complementary sets ``c``:
        each walker moves along the line through a randomly chosen walker ``z`` by ``gammas`` times
        the projection onto that line of the difference of two others; the log Metropolis factor
        is ``(ndim - 1) log(|q - z| / |x - z|)``. The same random numbers, in the same order, as
        emcee's."""
        count = len(s)
        sizes = list(map(len, c))
        ndim = s.shape[1]
        proposal = np.empty_like(s)
        factors = np.empty(count, dtype=np.float64)
        for i in range(count):
            chosen = np.array([c[j][random.randint(sizes[j])] for j in range(3)])
            random.shuffle(chosen)
            centre, first, second = chosen
            delta = s[i] - centre
            norm = np.linalg.norm(delta)
            unit = delta / norm
            proposal[i] = s[i] + unit * self.gammas * (np.dot(unit, first) - np.dot(unit, second))
            factors[i] = np.log(np.linalg.norm(proposal[i] - centre)) - np.log(norm)
        return proposal, (ndim - 1.0) * factors


#: The move sets by their spec name (:data:`twitchfit.inputs.spec.MCMC_MOVES`): each a tuple of
#: ``(move class, weight)``.
MOVE_SETS = {
    "stretch": ((StretchMove, 1.0),),
    "de_snooker": ((DEMove, 0.8), (DESnookerMove, 0.2)),
}


def make_moves(name: str):
    """The ``moves`` argument of :class:`emcee.EnsembleSampler` for the set ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`MOVE_SETS` (the spec reader has checked it).

    Returns
    -------
    emcee.moves.Move or list of (emcee.moves.Move, float)
        A single move where the set has one (how emcee's default is given), else the weighted
        list.
    """
    moves = MOVE_SETS[name]
    if len(moves) == 1:
        return moves[0][0]()
    return [(move(), weight) for move, weight in moves]
