"""The result summary (``summary.json``, format 2): written, read, checked and migrated in one
place.

A fit's summary is the single source of numbers and words for its report, the parameter database,
the up-to-date check of ``twitchfit fit --resume`` and the command line. It is held as a frozen
:class:`Summary`; :meth:`Summary.to_json` gives the plain-JSON object written as ``summary.json``
and :meth:`Summary.from_json` (or :func:`read_summary` for a result folder) reads one back, checking
every field the readers rely on, so that a malformed file is refused once, here, with one
:class:`~twitchfit.errors.DataError` naming the file, the dotted field and the value.

Format 2 (this version) differs from format 1 (twitchfit 0.1) by dropping duplicate keys: a prior
entry has ``description`` (not also ``describe``) and ``q05``/``q95`` (not also ``interval_90``),
and the provenance names ``least_squares_seed`` and ``mcmc_seed`` (not also ``seed``). A format-1
summary is migrated on read (:func:`migrate_format1`); :attr:`Summary.read_format` says which format
the file had.

Units: times in ms, rates in 1/ms, as everywhere in twitchfit; every parameter's unit is in
:attr:`Summary.units`.

"Which data made this fit" is one rule, :func:`twitchfit.results.fingerprint.inputs_fingerprint`
(re-exported here): the spec's SHA-256, the combined data hash and the twitchfit version.
"""
from __future__ import annotations

from ..fingerprint import combined_data_sha256, inputs_fingerprint, target_data_items
from .build import FROM_PRIOR_WIDTH_RATIO, build_summary
from .core import TARGET_QUANTITIES, Summary, parse_summary_file, read_summary
from .file import FORMAT_VERSION, SUMMARY_FILE, parse_summary, read_summary_bytes, read_summary_json
from .migrate import migrate_format1
from .parts import (
    CheckResult,
    Condition,
    ParameterEntry,
    PriorEntry,
    Provenance,
    lookup,
    prior_entry,
)

__all__ = ["FORMAT_VERSION", "FROM_PRIOR_WIDTH_RATIO", "SUMMARY_FILE", "TARGET_QUANTITIES",
           "CheckResult", "Condition", "ParameterEntry", "PriorEntry", "Provenance", "Summary",
           "build_summary",
           "combined_data_sha256", "inputs_fingerprint", "lookup", "migrate_format1",
           "parse_summary", "parse_summary_file", "prior_entry", "read_summary",
           "read_summary_bytes", "read_summary_json", "target_data_items"]
