"""The stimulus train of a prepared trace: every stimulus time after its time zero.

A record with several stimuli (a doublet, a tetanus, a train at any frequencies) is fitted as the
model's response to the whole train. Its stimulus times come from the spec's ``stimuli`` (ms after
time zero) where given, else from the file's markers (the ``.ddf`` reader's stimulus lines, a CSV
stimulus column's rising edges: ``metadata["stimulus_times_ms"]`` on the record's clock). Time
zero, the stimulus :func:`~twitchfit.inputs.traces.preprocess` put there, is always the first.
"""
from __future__ import annotations

from ...errors import DataError

#: Marker times within this of time zero are time zero (ms; clock rounding).
_TOLERANCE_MS = 1e-9


def train_times(ready, declared=None, *, field: str = "stimuli") -> tuple:
    """Stimulus times of ``ready`` in ms after its time zero, 0 first.

    Parameters
    ----------
    ready : PreparedTrace
    declared : sequence of float, optional
        The spec's ``stimuli`` (0 first, increasing; checked by the spec reader).
    field : str
        The spec key named by errors.

    Returns
    -------
    tuple of float
        ``(0.0,)`` for a single twitch.

    Raises
    ------
    DataError
        If a declared stimulus lies after the record's last sample.
    """
    last = float(ready.trace.time_ms[-1]) - ready.stimulus_ms
    if declared is not None:
        late = [t for t in declared if t > last + _TOLERANCE_MS]
        if late:
            raise DataError(f"stimulus at {late[0]:g} ms lies after the record's end "
                            f"({last:g} ms after the first stimulus)", file=ready.trace.source,
                            field=field, value=list(declared))
        return tuple(float(t) for t in declared)
    marks = ready.trace.metadata.get("stimulus_times_ms") or []
    times = [float(t) - ready.stimulus_ms for t in marks]
    later = [t for t in times if t > _TOLERANCE_MS]
    return (0.0, *later)
