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

A worker that dies (killed by the out-of-memory killer, a crash in a compiled library) breaks a
:class:`~concurrent.futures.ProcessPoolExecutor` and every task in it. :meth:`WorkerPool.completed`
runs the tasks lost that way once more, each in a process of its own, so that only a task whose
worker dies again is reported lost (:class:`WorkerLostError`, or the caller's ``on_lost``).
Workers end when their parent dies: on Linux the kernel sends them SIGTERM
(``prctl(PR_SET_PDEATHSIG)``), and a watchdog thread that checks the parent every second does the
same elsewhere; SIGTERM saves a chain being sampled, as Ctrl-C does, so ``--resume`` continues it.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, as_completed, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Self

from ..errors import FitError

#: ``prctl`` option (linux/prctl.h): the signal the kernel sends this process when its parent dies.
_PR_SET_PDEATHSIG = 1
#: Seconds between the watchdog's checks that the parent process is alive.
WATCH_SECONDS = 1.0
#: Seconds a worker whose parent died is given to save its chain after SIGTERM before it exits.
GRACE_SECONDS = 30.0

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


class WorkerLostError(FitError):
    """A worker process died (twice) while running a task."""


def defer_interrupts() -> None:
    """Ctrl-C only asks the sampler to save and stop (part of the workers' initializer)."""
    signal.signal(signal.SIGINT, _request_stop)


def _start_worker(parent_pid: int) -> None:
    """Initializer of worker processes: defer Ctrl-C and end when the parent ``parent_pid`` dies."""
    defer_interrupts()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    direct = os.getppid() == parent_pid
    threading.Thread(target=_watch_parent, args=(parent_pid, direct), daemon=True,
                     name="twitchfit-parent-watchdog").start()


def _parent_alive(parent_pid: int, direct: bool) -> bool:
    """Whether ``parent_pid`` still runs (``direct``: it is this process's parent)."""
    if direct:
        return os.getppid() == parent_pid  # an orphan is adopted by another process
    try:
        os.kill(parent_pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def _watch_parent(parent_pid: int, direct: bool) -> None:
    """Once the parent has died: SIGTERM to this process (a chain being sampled is saved), and exit
    if it is still alive :data:`GRACE_SECONDS` later."""
    while _parent_alive(parent_pid, direct):
        time.sleep(WATCH_SECONDS)
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(GRACE_SECONDS)
    os._exit(1)


def _exit_codes(executor) -> str:
    """How the broken executor's processes ended, e.g. ``killed by SIGKILL`` ("" if not known)."""
    processes = list((getattr(executor, "_processes", None) or {}).values())  # no public accessor
    for process in processes:
        process.join(timeout=1.0)  # its pipes close a moment before its exit status is known
    codes = sorted({process.exitcode for process in processes
                    if process.exitcode not in (None, 0)})
    words = []
    for code in codes:
        if code < 0:
            try:
                words.append(f"killed by {signal.Signals(-code).name}")
            except ValueError:
                words.append(f"killed by signal {-code}")
        else:
            words.append(f"exit status {code}")
    return ", ".join(words)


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
        self._executors = []

    def _new_executor(self, workers: int) -> ProcessPoolExecutor:
        executor = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker,
                                       initargs=(os.getpid(),))
        self._executors.append(executor)
        return executor

    def _close(self, executor, cancel: bool = False) -> None:
        executor.shutdown(wait=True, cancel_futures=cancel)
        self._executors.remove(executor)

    def __enter__(self) -> Self:
        self._new_executor(self.jobs)
        return self

    def __exit__(self, exception_type, exception, traceback) -> None:
        if exception_type is not None and issubclass(exception_type, KeyboardInterrupt):
            self.interrupt()
        for executor in list(self._executors):
            self._close(executor, cancel=exception_type is not None)

    def interrupt(self) -> None:
        """Send SIGINT to the worker processes (which defer it to their sampler)."""
        for executor in list(self._executors):
            processes = getattr(executor, "_processes", None) or {}  # no public accessor exists
            for process in list(processes.values()):
                try:
                    os.kill(process.pid, signal.SIGINT)
                except (ProcessLookupError, PermissionError):
                    pass

    def completed(self, function, argument_tuples, on_lost=None):
        """Run ``function(*arguments)`` for every tuple in the workers; yield results as they
        finish.

        A worker that dies takes every task of the pool with it; those tasks run once more, each in
        a process of its own (at most ``jobs`` at a time), so a task is lost only if its own worker
        dies again.

        Parameters
        ----------
        function : callable
            A picklable (module-level) function.
        argument_tuples : sequence of tuple
        on_lost : callable, optional
            ``on_lost(arguments, why)`` gives the result of a lost task (``why``: one phrase, such
            as ``killed by SIGKILL``). Without it a lost task raises :class:`WorkerLostError`.

        Yields
        ------
        (int, object)
            The position of the arguments in ``argument_tuples`` and the function's result.
        """
        argument_tuples = list(argument_tuples)
        executor = self._executors[0]
        futures = {executor.submit(function, *arguments): index
                   for index, arguments in enumerate(argument_tuples)}
        lost = []
        for future in as_completed(futures):
            try:
                result = future.result()
            except BrokenProcessPool:
                lost.append(futures[future])
                continue
            yield futures[future], result
        if lost:
            self._close(executor)
            yield from self._one_by_one(function, argument_tuples, sorted(lost), on_lost)

    def _one_by_one(self, function, argument_tuples, indices, on_lost):
        """Run the tasks ``indices`` each in a process of its own, ``jobs`` at a time (see
        :meth:`completed`)."""
        waiting = list(indices)
        running = {}
        while waiting or running:
            while waiting and len(running) < self.jobs:
                index = waiting.pop(0)
                executor = self._new_executor(1)
                running[executor.submit(function, *argument_tuples[index])] = (index, executor)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                index, executor = running.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    why = _exit_codes(executor) or "ended abruptly"
                    self._close(executor)
                    if on_lost is None:
                        raise WorkerLostError(f"the worker process running task {index + 1} died "
                                              f"twice ({why})") from None
                    result = on_lost(argument_tuples[index], why)
                else:
                    self._close(executor)
                yield index, result


def run_all(function, argument_tuples, jobs: int = 1, description: str = "",
            progress: bool = True, dask_scheduler: str | None = None) -> list:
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
    dask_scheduler : str, optional
        Address of a Dask distributed scheduler: the tasks run on its cluster instead
        (:func:`twitchfit.fit.cluster.dask_completed`), ``jobs`` is not used.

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
        if dask_scheduler is not None:
            from .cluster import dask_completed

            for index, result in dask_completed(dask_scheduler, function, argument_tuples):
                results[index] = result
                bar.update(1)
        elif jobs <= 1:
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
