"""Tasks on a Dask distributed cluster: connecting to its scheduler and collecting results.

The batch of fits (:func:`twitchfit.fit.batch.run_batch`) and the calibration studies
(:func:`twitchfit.fit.workers.run_all`, used by :func:`twitchfit.fit.calibration.run_study`) send
the same module-level function and argument tuples to a Dask cluster as to local worker processes
(``--jobs``); only where they run differs. Nothing here schedules: the cluster's scheduler does
(a ``distributed.LocalCluster``, or a lab's ``dask scheduler`` at ``tcp://HOST:PORT``). Dask is
optional (``pip install twitchfit[dask]``) and imported on first use.
"""
from __future__ import annotations

from ..errors import DataError

#: Seconds to wait for a Dask scheduler (``--dask-scheduler``) before giving up.
DASK_CONNECT_TIMEOUT_S = 10.0


def dask_client(address: str, timeout: float | None = None):
    """A ``distributed.Client`` connected to the scheduler at ``address``.

    Raises
    ------
    DataError
        Naming ``--dask-scheduler`` and the address, if no scheduler answers within ``timeout``
        seconds (default :data:`DASK_CONNECT_TIMEOUT_S`) or the address is malformed; or if Dask
        is not installed.
    """
    timeout = DASK_CONNECT_TIMEOUT_S if timeout is None else timeout
    try:
        from distributed import Client
    except ImportError:
        raise DataError("needs Dask: pip install 'twitchfit[dask]'", field="--dask-scheduler",
                        value=address) from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, ValueError, TypeError) as error:
        raise DataError(f"cannot reach the Dask scheduler within {timeout:g} s "
                        f"({type(error).__name__}: {error}); check the address "
                        "(tcp://HOST:PORT) and that the scheduler runs",
                        field="--dask-scheduler", value=address) from None


def dask_completed(address: str, function, argument_tuples, timeout: float | None = None):
    """Run ``function(*arguments)`` for every tuple on the cluster; yield results as they finish.

    Parameters
    ----------
    address : str
        The scheduler's address.
    function : callable
        A module-level function (the workers import it by name).
    argument_tuples : sequence of tuple
    timeout : float, s
        How long to wait for the scheduler (:func:`dask_client`).

    Yields
    ------
    (int, object)
        The position of the arguments in ``argument_tuples`` and the function's result, as
        :meth:`twitchfit.fit.workers.WorkerPool.completed` yields them.
    """
    from distributed import as_completed

    with dask_client(address, timeout) as client:
        futures = {client.submit(function, *arguments, pure=False): index
                   for index, arguments in enumerate(argument_tuples)}
        for future in as_completed(list(futures)):
            yield futures[future], future.result()
