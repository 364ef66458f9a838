"""Progress bars: when to show them, and the sampler's bar, which ends at the step where the run
stopped (convergence usually stops it before ``max_steps``).

Not for the progress of a batch's fits (:mod:`twitchfit.fit.batch` counts those itself).
"""
from __future__ import annotations

import sys

#: The value of ``progress`` that shows bars even when stderr is not a terminal.
ALWAYS = "always"


def show_progress(progress) -> bool:
    """Whether to draw a progress bar.

    Parameters
    ----------
    progress : bool or "always"
        False: never. True: only when stderr is a terminal, so that logs of batch jobs and
        redirected output stay free of bar frames. ``"always"``: also into a file or pipe.
    """
    if progress == ALWAYS:
        return True
    if not progress:
        return False
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty is not None and isatty())


def step_bar(done: int, total: int, progress):
    """A tqdm bar over the sampler's steps, ``done`` of ``total`` already taken (a resumed chain).

    Parameters
    ----------
    done, total : int
        Steps taken and ``max_steps``.
    progress : bool or "always"
        See :func:`show_progress`.
    """
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc="sampling", unit="step", file=sys.stderr,
                disable=not show_progress(progress))


def end_bar(bar, steps: int) -> None:
    """Close ``bar`` at ``steps``: a run that stopped early (converged) ends at 100 % of the steps
    it took, not at a fraction of ``max_steps``. A bar already closed (an interrupted run) is left
    as it was."""
    if not bar.disable:  # tqdm disables a bar when it closes
        bar.total = steps
        bar.n = steps
        bar.refresh()
    bar.close()
