"""Force and calcium traces from instruments: reading and preprocessing.

Two readers return a :class:`Trace`, one signal on the record's own clock in physical units:

- :func:`read_csv_trace` (:mod:`.csv`) reads a CSV with a time column, a signal column and
  optionally a stimulus-marker column.
- :func:`read_ddf` (:mod:`.ddf`) reads the text export (``.ddf``) of Aurora Scientific's Dynamic
  Muscle Control software. Volts are turned into physical units with the file's calibration table,
  ``physical = (volts - offset) * scale``. The stimulus is the first rising edge of the ``Stim``
  column.

:func:`read_trace` chooses between them. :func:`preprocess` (:mod:`.preprocess`) turns a
:class:`Trace` into a :class:`PreparedTrace` ready for fitting: time zero at the stimulus, the
pre-stimulus mean (the passive force) subtracted, an optional window, the no-twitch rule and
down-sampling by block averaging. The writers :func:`write_trace_csv` and :func:`write_ddf` make
test data and the shipped examples.

The modules: :mod:`.types` (the trace types and signal units), :mod:`.text` (what the readers
share), :mod:`.csv`, :mod:`.ddf`, :mod:`.windowed` (a window of a long record, in bounded memory),
:mod:`.preprocess` and :mod:`.timing` (model-free set-point
times of a trace as read, with workloopR's ``isometric_timing`` definitions).

Times are in ms. Every problem with a file or an argument raises
:class:`~twitchfit.errors.DataError` naming the file, the field (column, header row or argument) and
the offending value. This package does no fitting and no plotting.
"""
from __future__ import annotations

import inspect
from pathlib import Path

from ...errors import DataError
from .csv import CSV_FLOAT_FORMAT, read_csv_trace, write_trace_csv
from .ddf import DDF_CALIBRATION_FORMULA, read_ddf, write_ddf
from .preprocess import TWITCH_MIN_RISE_SD, preprocess
from .types import (
    CALCIUM_UNITS,
    FORCE_UNITS,
    SIGNAL_KINDS,
    SIGNAL_UNITS,
    PreparedTrace,
    Trace,
)

__all__ = [
    "CALCIUM_UNITS", "CSV_FLOAT_FORMAT", "DDF_CALIBRATION_FORMULA", "FORCE_UNITS", "SIGNAL_KINDS",
    "SIGNAL_UNITS", "TRACE_FORMATS", "TWITCH_MIN_RISE_SD", "PreparedTrace", "Trace", "preprocess",
    "read_csv_trace", "read_ddf", "read_trace", "write_ddf", "write_trace_csv",
]

#: The formats :func:`read_trace` dispatches on.
TRACE_FORMATS = ("csv", "ddf")


def read_trace(path, format=None, read_window=None, **options) -> Trace:
    """Read a trace with the reader for ``format``.

    Parameters
    ----------
    path : str or path-like
        The file.
    format : {"csv", "ddf"}, optional
        The file format; by default taken from the file's suffix (``.csv`` or ``.ddf``).
    read_window : (float, float), optional, ms
        Keep only the rows within ``[start, end]`` ms of the file's first stimulus (``start < 0 <
        end``), read in bounded memory (:func:`~.windowed.read_trace_window`); by default every row.
    **options
        Passed on to :func:`read_csv_trace` (``time_column``, ``signal_column``, ...) or
        :func:`read_ddf` (``channel``, ``signal``, ``stimulus_column``).

    Raises
    ------
    DataError
        If the format is unknown, an option is not one the reader takes, or the reader raises.
    """
    label = str(path)
    if format is None:
        format = Path(path).suffix.lower().lstrip(".")
    readers = {"csv": read_csv_trace, "ddf": read_ddf}
    if format not in readers:
        raise DataError(f"unknown trace format; expected one of {', '.join(TRACE_FORMATS)}",
                        file=label, field="format", value=format)
    reader = readers[format]
    try:
        inspect.signature(reader).bind(path, **options)
    except TypeError as error:
        raise DataError(f"bad options for the {format} reader: {error}", file=label,
                        field="options", value=sorted(options)) from None
    if read_window is not None:
        from .windowed import read_trace_window

        return read_trace_window(path, format, read_window, **options)
    return reader(path, **options)
