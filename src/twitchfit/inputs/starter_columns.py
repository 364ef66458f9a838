"""Which columns of a CSV recording are time, force and stimulus, and in which units.

As a person would, :func:`guess_csv_columns` decides by the header's names: the time column is
named ``time`` or ``t`` (any case, with a unit suffix ``_ms``/``_s`` or in parentheses/brackets,
``time (s)``; without a unit, seconds where the record spans less than :data:`SECONDS_BELOW` of
its units, else ms); the stimulus column's name contains ``stim``, ``trig``, ``marker`` or
``ttl``; the force column's name contains ``force`` or ``tension``, else it is the one column
left. Every guess is returned as a sentence, so ``twitchfit init`` can say what it assumed. Used
by :mod:`twitchfit.inputs.starter`; the readers check the data.
"""
from __future__ import annotations

import re

from ..errors import DataError
from .traces.csv import _unit_from_column
from .traces.text import read_text

#: Name patterns (lowercase, searched) of each role, in order of preference.
_TIME_NAMES = (r"^(time|t)\b", r"time")
_STIMULUS_NAMES = (r"stim", r"trig", r"marker", r"ttl")
_FORCE_NAMES = (r"force", r"tension")
#: Time-unit suffixes of a column name (``time_ms``).
_TIME_SUFFIX = re.compile(r"[_ ](ms|s)$")


#: A time column without a unit that spans less than this is taken to be in seconds (a twitch
#: record lasts 0.1-2 s, i.e. 100-2000 ms).
SECONDS_BELOW = 10.0


def _duration(text: str, column: int) -> float | None:
    """Last minus first time of the file (in its own unit), or None where the cells are not
    numbers (the reader then says which)."""
    rows = [line.split(",") for line in text.splitlines()[1:] if line.strip()]
    try:
        return float(rows[-1][column]) - float(rows[0][column])
    except (IndexError, ValueError):
        return None


def _find(names, patterns, taken=()):
    for pattern in patterns:
        found = [name for name in names if name not in taken and re.search(pattern, name.lower())]
        if found:
            return found[0]
    return None


def guess_csv_columns(path, time_column=None, signal_column=None,
                      stimulus_column=None) -> tuple[dict, list[str]]:
    """The reader options of a CSV recording (a spec trace target's keys), guessed from its header.

    Parameters
    ----------
    path : str or path-like
        The CSV file.
    time_column, signal_column, stimulus_column : str, optional
        Columns the user named; only the others are guessed.

    Returns
    -------
    (dict, list of str)
        ``time_column``, ``signal_column``, ``stimulus_column`` and ``time_unit`` (``"ms"`` or
        ``"s"``); and one sentence per guess.

    Raises
    ------
    DataError
        If the file cannot be read, or no column can be taken for time, force or stimulus (naming
        the file, the role and the columns there are).
    """
    label, text, _ = read_text(path)
    header = text.splitlines()[0] if text.strip() else ""
    names = [cell.strip().strip('"') for cell in header.split(",") if cell.strip()]
    notes = []

    def fail(role, option):
        raise DataError(f"cannot tell which column is the {role}; the file has columns "
                        f"{', '.join(repr(name) for name in names) or 'none'} (name it with "
                        f"{option})", file=label, field=option, value=None)

    if time_column is None:
        time_column = _find(names, _TIME_NAMES) or fail("time", "--time-column")
        notes.append(f"time column: {time_column!r} (its name)")
    if stimulus_column is None:
        stimulus_column = _find(names, _STIMULUS_NAMES, (time_column,))
        if stimulus_column is None:
            raise DataError("no stimulus column (a name with 'stim', 'trig', 'marker' or 'ttl'); "
                            "init counts time from the stimulus; the file has columns "
                            f"{', '.join(repr(name) for name in names)} (name the marker with "
                            "--stimulus-column)", file=label, field="--stimulus-column",
                            value=None)
        notes.append(f"stimulus column: {stimulus_column!r} (its name; the stimulus is its first "
                     "rising edge)")
    if signal_column is None:
        taken = (time_column, stimulus_column)
        signal_column = _find(names, _FORCE_NAMES, taken)
        rest = [name for name in names if name not in taken]
        if signal_column is None and len(rest) == 1:
            signal_column = rest[0]
        if signal_column is None:
            fail("force", "--signal-column")
        how = "its name" if re.search("force|tension", signal_column.lower()) else "the one left"
        notes.append(f"force column: {signal_column!r} ({how})")
    unit = _unit_from_column(time_column)
    suffix = _TIME_SUFFIX.search(time_column.lower())
    if unit in ("ms", "s"):
        time_unit = unit
    elif suffix:
        time_unit = suffix.group(1)
    else:
        duration = _duration(text, names.index(time_column)) if time_column in names else None
        time_unit = "s" if duration is not None and duration < SECONDS_BELOW else "ms"
        notes.append(f"time unit: {time_unit} assumed (the name {time_column!r} gives none; the "
                     f"record spans {duration:g} of its units, "
                     f"{'less' if time_unit == 's' else 'not less'} than {SECONDS_BELOW:g}); "
                     "change time_unit if that is wrong" if duration is not None else
                     f"time unit: ms assumed (the name {time_column!r} gives none)")
    if unit in ("ms", "s") or suffix:
        notes.append(f"time unit: {time_unit} (from the name {time_column!r})")
    force_unit = _unit_from_column(signal_column)
    notes.append(f"force unit: {force_unit} (from the name)" if force_unit else
                 "force unit: unspecified (the column name has no '(unit)'; set signal_unit, "
                 "e.g. \"mN\", to have reports say it)")
    return ({"time_column": time_column, "signal_column": signal_column,
             "stimulus_column": stimulus_column, "time_unit": time_unit}, notes)
