"""Worker processes and interrupts: one place for the process pool and the Ctrl-C / SIGTERM rules.

A fit stops cleanly only between sampler steps. While a chain is sampled in the main thread,
:func:`stop_on_interrupt` turns Ctrl-C (SIGINT) and SIGTERM into a request that the sampler checks
after every step (:func:`stop_requested`); it then saves its chain and raises
:class:`KeyboardInterrupt`. Worker processes of a :class:`WorkerPool` defer Ctrl-C the same way from
the moment they start (:func:`defer_interrupts`), so an idle worker, or one still in least squares,
neither dies with a traceback nor loses work.

The parent of a pool passes an interrupt on: a Ctrl-C in a terminal reaches every process of the
group anyway, a SIGTERM sent to the parent alone does not, so on :class:`KeyboardInterrupt` the pool
sends SIGINT to its workers, starts nothing new and waits for the running tasks to save and stop.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Self

#: Set by a Ctrl-C (or SIGTERM) that arrives while a chain is sampled; checked after every step.
_STOP = {"requested": False}


def _request_stop(_signum, _frame) -> None:
    _STOP["requested"] = True


def stop_requested() -> bool:
    """Whether a Ctrl-C or SIGTERM arrived during sampling (also one that came as the chain
    finished)."""
    return _STOP["requested"]


def clear_stop_request() -> None:
    """Forget an old stop request, except in a worker that defers Ctrl-C (its request stands)."""
    if signal.getsignal(signal.SIGINT) is not _request_stop:
        _STOP["requested"] = False


def defer_interrupts() -> None:
    """Initializer of worker processes: Ctrl-C only asks the sampler to save and stop."""
    signal.signal(signal.SIGINT, _request_stop)


@contextlib.contextmanager
def stop_on_interrupt():
    """While sampling in a main thread, turn Ctrl-C and SIGTERM into a request checked between
    steps.

    A KeyboardInterrupt raised inside the log posterior would pass through emcee, which prints the
    walkers' positions and a traceback; a request checked between steps stops cleanly after a whole
    step. Outside the main thread (where signals cannot be handled) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    clear_stop_request()
    previous = {number: signal.signal(number, _request_stop)
                for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


class WorkerPool:
    """Local worker processes that defer Ctrl-C to their sampler and are told of the parent's
    interrupts.

    Parameters
    ----------
    jobs : int
        Number of worker processes.

    Examples
    --------
    >>> with WorkerPool(2) as pool:  # doctest: +SKIP
    ...     for index, value in pool.completed(pow, [(2, 3), (3, 2)]):
    ...         print(index, value)

    Notes
    -----
    Leaving the ``with`` block normally waits for the workers. Leaving it with an exception cancels
    the tasks not yet started and waits for the running ones; with :class:`KeyboardInterrupt`
    (Ctrl-C, or a SIGTERM the caller turned into one) the workers are first sent SIGINT, so each
    saves its chain after its current step.
    """

    def __init__(self, jobs: int):
        self.jobs = int(jobs)
        self._executor = None

    def __enter__(self) -> Self:
        self._executor = ProcessPoolExecutor(max_workers=self.jobs, initializer=defer_interrupts)
        return self

    def __exit__(self, exception_type, exception, traceback) -> None:
        if exception_type is not None and issubclass(exception_type, KeyboardInterrupt):
            self.interrupt()
        self._executor.shutdown(wait=True, cancel_futures=exception_type is not None)

    def interrupt(self) -> None:
        """Send SIGINT to the worker processes (which defer it to their sampler)."""
        processes = getattr(self._executor, "_processes", None) or {}  # no public accessor exists
        for process in list(processes.values()):
            try:
                os.kill(process.pid, signal.SIGINT)
            except (ProcessLookupError, PermissionError):
                pass

    def completed(self, function, argument_tuples):
        """Run ``function(*arguments)`` for every tuple in the workers; yield results as they
        finish.

        Parameters
        ----------
        function : callable
            A picklable (module-level) function.
        argument_tuples : sequence of tuple

        Yields
        ------
        (int, object)
            The position of the arguments in ``argument_tuples`` and the function's result.
        """
        futures = {self._executor.submit(function, *arguments): index
                   for index, arguments in enumerate(argument_tuples)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def run_all(function, argument_tuples, jobs: int = 1, description: str = "",
            progress: bool = True) -> list:
    """``function(*arguments)`` for every tuple, in this process or in ``jobs`` workers, with a
    progress bar.

    Parameters
    ----------
    function : callable
        A picklable (module-level) function.
    argument_tuples : sequence of tuple
    jobs : int
        1 runs everything here, in order; more uses a :class:`WorkerPool` (after Ctrl-C nothing
        new starts and running tasks stop at their next check).
    description : str
        The bar's label.
    progress : bool or "always"
        Show the bar (tqdm, one tick per finished task; True: only when stderr is a terminal).

    Returns
    -------
    list
        The results in the order of ``argument_tuples``, whichever finished first.
    """
    from tqdm.auto import tqdm

    argument_tuples = list(argument_tuples)
    results = [None] * len(argument_tuples)
    from .progress import show_progress

    bar = tqdm(total=len(argument_tuples), desc=description, unit="fit",
               disable=not show_progress(progress))
    try:
        if jobs <= 1:
            for index, arguments in enumerate(argument_tuples):
                results[index] = function(*arguments)
                bar.update(1)
        else:
            with WorkerPool(jobs) as pool:
                for index, result in pool.completed(function, argument_tuples):
                    results[index] = result
                    bar.update(1)
    finally:
        bar.close()
    return results
