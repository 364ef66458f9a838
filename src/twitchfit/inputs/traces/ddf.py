"""Aurora Scientific DMC text files (``.ddf``): :func:`read_ddf` reads, :func:`write_ddf` writes.

The layout is that of the text export of Aurora Scientific's Dynamic Muscle Control software (the
layout that ropensci/workloopR's ``read_ddf`` also parses): header lines, a ``Calibration Data:``
table, ``Test Comments:``, a ``Protocol Array:`` and ``Test Data in Volts:``. The reader turns volts
into physical units with the file's calibration table, ``physical = (volts - offset) * scale``
(:data:`DDF_CALIBRATION_FORMULA`); the stimulus is the first rising edge of the ``Stim`` column. The
writer applies the inverse, ``volts = physical / scale + offset``; it makes test data and the
shipped example ``data/synthetic_frog_tibialis_10C.ddf``.

Times are in ms. Every problem with a file raises :class:`~twitchfit.errors.DataError` naming the
file, the field (header line, calibration row or column) and the offending value; a bad argument of
:func:`write_ddf` raises :class:`~twitchfit.errors.ParameterError`.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ...checks import check_integer, check_number, parse_number
from ...errors import DataError, ParameterError
from ..tables import check_cell_counts, delimiter_hint
from .normalise import LENGTH_TO_MILLIMETRE
from .text import (
    check_increasing,
    numeric_column,
    read_text,
    rising_edges,
    trailing_zero_rows,
    uniform_rate_hz,
)
from .types import SIGNAL_UNITS, Trace, check_signal_kind

#: How :func:`read_ddf` turns a channel's volts into physical units (recorded in the trace
#: metadata).
DDF_CALIBRATION_FORMULA = "(volts - offset) * scale"


# --------------------------------------------------------------------------------------------------
# Reading


def _find_line(lines, prefix, start=0):
    for index in range(start, len(lines)):
        if lines[index].strip().startswith(prefix):
            return index
    return None


def _parse_ddf_sections(lines, label):
    """Split a ddf file into header, calibration, comments, protocol and the data block."""
    first = lines[0].strip() if lines else ""
    if not re.match(r"DM[CA]", first):
        raise DataError("not an Aurora Scientific DMC data file: the first line should start with "
                        "'DMC' (e.g. 'DMCv5.3 Data File')", file=label, field="line 1", value=first)
    calibration_at = _find_line(lines, "Calibration Data")
    if calibration_at is None:
        raise DataError("no 'Calibration Data:' section", file=label, field="Calibration Data",
                        value=None)
    header = {}
    for line in lines[1:calibration_at]:
        if ":" in line:
            key, _, value = line.partition(":")
            header[key.strip()] = value.strip()
    calibration_rows = {}
    index = calibration_at + 1
    while index < len(lines):
        line = lines[index]
        stripped = line.strip()
        if (not stripped or stripped.startswith(("Test Comments", "Comments", "Protocol Array",
                                                 "Test Data"))):
            break
        cells = line.split("\t")
        calibration_rows[cells[0].strip()] = [cell.strip() for cell in cells[1:]]
        index += 1
    data_at = _find_line(lines, "Test Data", index)
    if data_at is None:
        raise DataError("no 'Test Data in Volts:' section", file=label, field="Test Data in Volts",
                        value=None)
    comments_at = _find_line(lines[:data_at], "Test Comments", index)
    protocol_at = _find_line(lines[:data_at], "Protocol Array", index)
    comments = ""
    if comments_at is not None:
        end = protocol_at if protocol_at is not None and protocol_at > comments_at else data_at
        comments = "\n".join(lines[comments_at + 1:end]).strip()
    protocol = []
    if protocol_at is not None:
        for line in lines[protocol_at + 1:data_at]:
            if line.strip():
                cells = [cell.strip() for cell in line.split("\t")]
                while cells and not cells[-1]:
                    cells.pop()
                protocol.append(cells)
    return header, calibration_rows, comments, protocol, data_at


def _calibration_row(rows, prefix, label):
    for name, values in rows.items():
        if name.startswith(prefix):
            return name, values
    raise DataError(f"the calibration table has no {prefix!r} row; it has rows "
                    f"{', '.join(map(repr, rows))}", file=label, field=prefix, value=None)


def _ddf_sample_rate(header, label):
    for key, value in header.items():
        if key.startswith("Sample Frequency"):
            rate = parse_number(value)
            if rate is None or not rate > 0:
                raise DataError("the sample frequency must be a positive number", file=label,
                                field=key, value=value)
            return rate
    raise DataError("no 'Sample Frequency (Hz):' header line", file=label,
                    field="Sample Frequency (Hz)", value=None)


#: The reference header lines of a DMC file: metadata key -> header key.
DDF_REFERENCE_LINES = {"area": "Reference Area", "force": "Reference Force",
                       "length": "Reference Length"}


def _ddf_references(header) -> dict:
    """The reference area, force and length of the header, ``{"area": {"value", "unit"}, ...}``.

    DMC writes ``Reference Area: 1.5 sq. mm`` (``NaN`` where none was entered). A value that is not
    a finite number, or a line that is missing, gives ``value`` None; the unit is kept as written.
    Nothing is refused: the references do not enter the fit.
    """
    references = {}
    for name, key in DDF_REFERENCE_LINES.items():
        text = header.get(key)
        if text is None:
            references[name] = {"value": None, "unit": None, "text": None}
            continue
        number, _, unit = text.strip().partition(" ")
        value = parse_number(number)
        references[name] = {"value": value, "unit": unit.strip() or None, "text": text}
    return references


def _channel_listing(names, units):
    return ", ".join(f"{name} [{units.get(name) or 'no unit'}]" for name in names)


def _choose_channel(names, units, channel, signal, label):
    allowed = SIGNAL_UNITS[signal]
    if channel is not None:
        if channel not in names:
            raise DataError(f"no channel {channel!r}; the file has "
                            f"{_channel_listing(names, units)}", file=label, field="channel",
                            value=channel)
        unit = units.get(channel, "")
        if unit not in allowed:
            raise DataError(f"channel {channel} has unit {unit!r}, which is not a {signal} unit "
                            f"(known: {', '.join(allowed)})", file=label, field="Units", value=unit)
        return channel
    # The analog inputs (AI...) are the measurements; the AO channels are command outputs, which in
    # DMC files carry the same units (AO1 is the force command, in mN).
    inputs = [name for name in names if name.startswith("AI")] or list(names)
    candidates = [name for name in inputs if units.get(name, "") in allowed]
    if len(candidates) == 1:
        return candidates[0]
    how_many = "none" if not candidates else f"{len(candidates)} ({', '.join(candidates)})"
    raise DataError(f"cannot tell which channel is the {signal}: {how_many} of the input channels "
                    f"have a {signal} unit ({', '.join(allowed)}); the channels are "
                    f"{_channel_listing(names, units)}; name one with channel=", file=label,
                    field="channel", value=candidates or None)


def _calibration_number(values, index, row_name, channel, label):
    raw = values[index] if index < len(values) else ""
    number = parse_number(raw)
    if number is None:
        raise DataError(f"calibration of channel {channel}: not a finite number: {raw!r}",
                        file=label, field=row_name, value=raw)
    return number


def _length_channel(names, units, rows, table, chosen, label) -> dict | None:
    """The first analog input in a length unit (not the one read), in physical units: ``channel``,
    ``unit``, and ``first``, ``min``, ``max``, ``mean`` over the rows read; None without one.

    The values describe the record (for :func:`.normalise.normalised_length`), they are not fitted:
    a channel whose calibration or values cannot be read gives ``note`` instead of numbers.
    """
    name = next((name for name in names if name.startswith("AI") and name != chosen
                 and units.get(name) in LENGTH_TO_MILLIMETRE and name in table.columns), None)
    if name is None:
        return None
    out = {"channel": name, "unit": units[name]}
    try:
        position = names.index(name)
        scale_row, scale_values = _calibration_row(rows, "Scale", label)
        offset_row, offset_values = _calibration_row(rows, "Offset", label)
        scale = _calibration_number(scale_values, position, scale_row, name, label)
        offset = _calibration_number(offset_values, position, offset_row, name, label)
        volts = numeric_column(table[name], label, name, row_name="data row")
    except DataError as error:
        return {**out, "note": error.message}
    length = (volts - offset) * scale
    return {**out, "first": float(length[0]), "min": float(length.min()),
            "max": float(length.max()), "mean": float(length.mean())}


def read_ddf(path, channel=None, signal="force", stimulus_column="Stim") -> Trace:
    """Read one channel of an Aurora Scientific DMC text data file (``.ddf``).

    The file holds header lines (``DMCv5.x Data File``, ``Sample Frequency (Hz): 10000``, ...), a
    ``Calibration Data:`` table (tab-separated rows ``Channel``, ``Units``, ``Scale (units/V)``,
    ``Offset (volts)``, perhaps more such as ``TADs``, over channels ``AI0 AI1 ... AO0 AO1``),
    ``Test Comments:``, a ``Protocol Array:`` and then ``Test Data in Volts:`` with a tab-separated
    table headed ``Sample AI0 AI1 ... Stim``.

    Parameters
    ----------
    path : str or path-like
        The ``.ddf`` file.
    channel : str, optional
        The channel to read, e.g. ``"AI1"``. By default, the one analog input (``AI...``) whose unit
        is a force unit (:data:`FORCE_UNITS`), or a calcium unit (:data:`CALCIUM_UNITS`) for
        ``signal="calcium"``. The ``AO`` command channels are not considered, because DMC gives them
        the same units as the inputs.
    signal : {"force", "calcium"}
        What the channel holds.
    stimulus_column : str or None
        The stimulus-marker column (``"Stim"``); its first rising edge is the stimulus. None reads
        no stimulus (then :func:`preprocess` needs one given explicitly).

    Returns
    -------
    Trace
        ``time_ms = Sample / sample_rate * 1000``, and ``signal = (volts - offset) * scale`` in the
        channel's unit. The metadata hold the header, the whole calibration table (rows not applied,
        such as ``TADs``, included), the comments, the protocol, all stimulus times and the
        header's reference area, force and length (``metadata["reference"]``: ``{"area": {"value":
        1.5, "unit": "sq. mm", "text": ...}, "force": ..., "length": ...}``, value None where DMC
        wrote ``NaN`` or nothing), and the range of the first analog input in a length unit
        (``metadata["length_channel"]``, None without one).

    Raises
    ------
    DataError
        If the file is missing or not a DMC file, a section or row is missing, the sample frequency
        or the channel's calibration is not a number, the channel cannot be chosen (none or several
        match, or the one named does not exist or has a unit of another kind), the data table is
        empty or holds an empty or non-numeric value in a column used, the samples do not increase,
        or there is no stimulus column or no stimulus in it.
    """
    label = str(path)
    check_signal_kind(signal, label)
    label, text, digest = read_text(path)
    return ddf_trace_from_text(label, text, digest, channel, signal, stimulus_column)


def ddf_data_header_line(lines) -> int | None:
    """Index in ``lines`` of the ``Sample\tAI0\t...`` header of the test data: the first line that
    is not blank after the ``Test Data`` line; None without one."""
    calibration_at = _find_line(lines, "Calibration Data")
    data_at = None if calibration_at is None else _find_line(lines, "Test Data", calibration_at)
    if data_at is None:
        return None
    return next((i for i in range(data_at + 1, len(lines)) if lines[i].strip()), None)


def ddf_trace_from_text(label, text, digest, channel=None, signal="force",
                        stimulus_column="Stim") -> Trace:
    """:func:`read_ddf` of a file's text already read (``label``, ``text`` and ``digest`` as
    :func:`~.text.read_text` returns them); the other arguments as for :func:`read_ddf`, the
    signal kind already checked."""
    lines = text.splitlines()
    header, rows, comments, protocol, data_at = _parse_ddf_sections(lines, label)
    sample_rate = _ddf_sample_rate(header, label)
    channel_row, names = _calibration_row(rows, "Channel", label)
    while names and not names[-1]:
        names.pop()
    if not names:
        raise DataError("the calibration table's Channel row names no channels (DMC files are "
                        f"tab-separated){delimiter_hint([channel_row], chr(9))}", file=label,
                        field="Channel", value=channel_row[:80])
    _, unit_values = _calibration_row(rows, "Units", label)
    units = {name: (unit_values[i] if i < len(unit_values) else "") for i, name in enumerate(names)}
    scale_row, scale_values = _calibration_row(rows, "Scale", label)
    offset_row, offset_values = _calibration_row(rows, "Offset", label)
    chosen = _choose_channel(names, units, channel, signal, label)
    position = names.index(chosen)
    scale = _calibration_number(scale_values, position, scale_row, chosen, label)
    offset = _calibration_number(offset_values, position, offset_row, chosen, label)
    if scale == 0.0:
        raise DataError(f"calibration of channel {chosen}: the scale is 0", file=label,
                        field=scale_row, value=scale)

    header_at = next((i for i in range(data_at + 1, len(lines)) if lines[i].strip()), None)
    if header_at is None or not lines[header_at].strip().startswith("Sample"):
        found = None if header_at is None else lines[header_at].strip()[:80]
        raise DataError("the test data should start with a header row 'Sample\\tAI0\\t...'",
                        file=label, field="Test Data in Volts", value=found)
    block = "\n".join(lines[header_at:])
    check_cell_counts(block, label, delimiter="\t", first_line=header_at + 1, row_name="data row")
    try:
        table = pd.read_csv(io.StringIO(block), sep="\t", dtype=str, keep_default_na=False,
                            index_col=False)
    except (pd.errors.ParserError, ValueError) as error:
        raise DataError(f"the test data table is malformed: {error}", file=label,
                        field="Test Data in Volts", value=None) from None
    table.columns = [str(column).strip() for column in table.columns]
    if len(table) == 0:
        raise DataError("the test data table has a header but no rows", file=label,
                        field="Test Data in Volts", value=None)
    needed = ["Sample", chosen] + ([] if stimulus_column is None else [stimulus_column])
    for column in needed:
        if column not in table.columns:
            raise DataError(f"the test data have no {column!r} column; they have "
                            f"{', '.join(table.columns)}", file=label, field=column, value=None)
    # A final row (or rows) that is exactly zero in every column is an export artifact of DMC: it is
    # left out of the trace and recorded, and preprocess() lists it as a step.
    zero_rows = trailing_zero_rows(table)
    artifact = None
    if zero_rows:
        artifact = {"n_rows": zero_rows, "data_rows": [len(table) - zero_rows + 1, len(table)],
                    "rule": "final rows exactly zero in every column"}
        table = table.iloc[:len(table) - zero_rows]
    # Data rows are numbered from 1 (row 1 is the first sample after the header line).
    sample = numeric_column(table["Sample"], label, "Sample", row_name="data row")
    check_increasing(sample, label, "Sample", row_name="data row")
    volts = numeric_column(table[chosen], label, chosen, row_name="data row")
    time_ms = sample / sample_rate * 1000.0
    values = (volts - offset) * scale

    calibration = {name: {row: (cells[i] if i < len(cells) else "") for row, cells in rows.items()
                          if row != "Channel"} for i, name in enumerate(names)}
    metadata = {
        "format": "ddf", "software": lines[0].strip(), "header": header,
        "sample_frequency_hz": sample_rate, "calibration": calibration,
        "calibration_formula": DDF_CALIBRATION_FORMULA, "scale": scale, "offset_volts": offset,
        "comments": comments, "protocol": protocol, "data_columns": list(table.columns),
        "stimulus_column": stimulus_column, "n_samples": len(table),
        "reference": _ddf_references(header),
        "length_channel": _length_channel(names, units, rows, table, chosen, label),
    }
    if artifact is not None:
        metadata["trailing_zero_rows"] = artifact
    stimulus_ms = None
    if stimulus_column is not None:
        marker = numeric_column(table[stimulus_column], label, stimulus_column, row_name="data row")
        edges = rising_edges(marker)
        if edges.size == 0:
            raise DataError(f"no stimulus found: the {stimulus_column} column is zero in every row",
                            file=label, field=stimulus_column, value=None)
        stimulus_ms = float(time_ms[edges[0]])
        metadata.update({"stimulus_from": f"{stimulus_column} column",
                         "stimulus_times_ms": [float(t) for t in time_ms[edges]]})
    return Trace(time_ms=time_ms, signal=values, unit=units[chosen], signal_kind=signal,
                 stimulus_ms=stimulus_ms, sample_rate_hz=uniform_rate_hz(time_ms), source=label,
                 sha256=digest, channel=chosen, metadata=metadata)


# --------------------------------------------------------------------------------------------------
# Writing


def _format_number(value) -> str:
    """DMC writes six decimals; use more only where six would change the value."""
    text = f"{value:.6f}"
    return text if float(text) == value else f"{value:.17g}"


def _sample_array(name, values, length=None):
    """A non-empty 1-D float array of finite numbers (``length`` samples if given)."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError("must be an array of numbers", field=name, value=None) from None
    if array.ndim != 1 or array.shape[0] == 0:
        raise ParameterError("must be a non-empty 1-D array", field=name, value=array.shape)
    if length is not None and array.shape[0] != length:
        raise ParameterError(f"must have {length} samples like force, got {array.shape[0]}",
                             field=name, value=array.shape[0])
    if not np.isfinite(array).all():
        raise ParameterError("must hold finite numbers only", field=name,
                             value=float(array[~np.isfinite(array)][0]))
    return array


def write_ddf(path, force, stimulus, *, sample_rate_hz, units="mN", scale=500.0, offset=0.0,
              position=None, position_units="mm", position_scale=1.0, position_offset=0.0,
              decimals=6, comments="", reference_area_mm2=None, reference_force=None,
              reference_length_mm=None) -> Path:
    """Write a force record as an Aurora Scientific DMC text data file (``.ddf``).

    The layout follows DMC v5.3 exports: header lines, a ``Calibration Data:`` table over the
    channels ``AI0`` (position), ``AI1`` (force), ``AO0`` and ``AO1`` (the length and force
    commands, written as 0 V, with the same units as the inputs, as DMC does), ``Test Comments:``, a
    ``Protocol Array:`` with one ``Stimulus-Twitch`` line per stimulus, and ``Test Data in Volts:``
    with columns ``Sample AI0 AI1 AO0 AO1 Stim``. Volts are ``physical / scale + offset``, the
    inverse of :func:`read_ddf`'s ``(volts - offset) * scale``. Sample ``k`` is at
    time ``k / sample_rate_hz``.

    Parameters
    ----------
    path : str or path-like
        File to write (its folder must exist).
    force : array_like, shape (n,)
        Force in ``units``.
    stimulus : array_like, shape (n,)
        Stimulus marker, 0 or 1 per sample (written as integers).
    sample_rate_hz : float, Hz
        Sampling rate, written as ``Sample Frequency (Hz)``.
    units : str
        Unit of the force channel.
    scale : float, units per volt
        Calibration scale of the force channel (nonzero).
    offset : float, V
        Calibration offset of the force channel.
    position : array_like, shape (n,), optional
        Position in ``position_units`` (default: zeros).
    position_units, position_scale, position_offset
        Unit and calibration of the position channel.
    decimals : int
        Decimals of the volts (DMC writes 6). A value is then off by at most
        ``0.5 * 10**-decimals * |scale|`` in physical units.
    comments : str
        Text for the ``Test Comments:`` section.
    reference_area_mm2, reference_force, reference_length_mm : float, optional
        The header's ``Reference Area`` (sq. mm), ``Reference Force`` (in ``units``) and
        ``Reference Length`` (mm, as ``position_units`` usually are); ``NaN`` when not given, as
        DMC writes them.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ParameterError
        If an array is empty, not 1-D, of the wrong length or not finite, the marker holds values
        other than 0 and 1, or a calibration value or the rate is not a finite number (or a scale
        is 0).
    """
    force = _sample_array("force", force)
    count = force.shape[0]
    marker = _sample_array("stimulus", stimulus, count)
    if not np.isin(marker, (0.0, 1.0)).all():
        raise ParameterError("must hold 0 or 1 per sample", field="stimulus",
                             value=float(marker[~np.isin(marker, (0.0, 1.0))][0]))
    position = np.zeros(count) if position is None else _sample_array("position", position, count)
    sample_rate_hz = check_number(sample_rate_hz, "sample_rate_hz", positive=True,
                                  error=ParameterError)
    for name, value in (("scale", scale), ("position_scale", position_scale)):
        if check_number(value, name, error=ParameterError) == 0.0:
            raise ParameterError(f"must be nonzero, got {value!r}", field=name, value=value)
    scale, position_scale = float(scale), float(position_scale)
    offset = check_number(offset, "offset", error=ParameterError)
    position_offset = check_number(position_offset, "position_offset", error=ParameterError)
    decimals = check_integer(decimals, "decimals", minimum=0, error=ParameterError)
    references = []
    for name, value in (("reference_area_mm2", reference_area_mm2),
                        ("reference_force", reference_force),
                        ("reference_length_mm", reference_length_mm)):
        references.append("NaN" if value is None else
                          f"{check_number(value, name, positive=True, error=ParameterError):g}")

    force_volts = force / scale + offset
    position_volts = position / position_scale + position_offset
    whole_rate = sample_rate_hz == int(sample_rate_hz)
    rate_text = f"{int(sample_rate_hz)}" if whole_rate else repr(sample_rate_hz)
    lines = [
        "DMCv5.3 Data File",
        f"Sample Frequency (Hz): {rate_text}",
        f"Reference Area: {references[0]} sq. mm",
        f"Reference Force: {references[1]} {units}",
        f"Reference Length: {references[2]} mm",
        "Calibration Data:",
        "Channel\tAI0\tAI1\tAO0\tAO1",
        f"Units\t{position_units}\t{units}\t{position_units}\t{units}",
        "Scale (units/V)\t" + "\t".join(_format_number(v) for v in
                                         (position_scale, scale, position_scale, scale)),
        "Offset (volts)\t" + "\t".join(_format_number(v) for v in
                                        (position_offset, offset, 0.0, 0.0)),
        "TADs\t" + "\t".join(["0.000000"] * 4),
        "Test Comments:",
        *str(comments).splitlines(),
        "",
        "Protocol Array:",
        "",
    ]
    on = marker != 0
    edges = np.flatnonzero(on & ~np.concatenate(([False], on[:-1])))
    for edge in edges:
        width = int(np.argmin(on[edge:])) if not on[edge:].all() else int(count - edge)
        lines.append(f"0.000000\tStimulus-Twitch\tStimulator\t{edge / sample_rate_hz:g},"
                     f"{width * 1000.0 / sample_rate_hz:g}\t")
    last = edges[-1] if edges.size else 0
    lines += [f"{(count - last) / sample_rate_hz:.6f}\tStop\t\t\t", "", "", "Test Data in Volts:",
              "", "Sample\tAI0\tAI1\tAO0\tAO1\tStim"]
    zero = f"{0.0:.{decimals}f}"
    for index in range(count):
        lines.append(f"{index}\t{position_volts[index]:.{decimals}f}"
                     f"\t{force_volts[index]:.{decimals}f}\t{zero}\t{zero}\t{int(marker[index])}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
