"""``summary.json`` on disk: its name, its format version, and its bytes read and parsed as JSON.

The contents are checked and migrated by :mod:`twitchfit.results.summary`; this module only reads
the file and refuses one written by a newer twitchfit.
"""
from __future__ import annotations

import json
from pathlib import Path

from ...errors import DataError
from ...version import __version__
from ..contents import result_member

SUMMARY_FILE = "summary.json"
#: Version of the result-folder format (``format_version`` in summary.json). Readers refuse newer
#: ones.
FORMAT_VERSION = 2


#: How deep a summary's JSON may nest (a summary written by twitchfit nests about 6 levels).
MAX_DEPTH = 64
_INT64 = (-2**63, 2**63 - 1)


def _check_plain_values(summary: dict, path) -> None:
    """Refuse what no summary written by twitchfit holds and what readers (HTML, SQL) cannot take:
    nesting deeper than :data:`MAX_DEPTH`, integers beyond 64 bits, and text with lone surrogates
    (``"\\ud800"``: not Unicode, so it cannot be written as UTF-8). Iterative, not recursive."""
    stack = [("", summary, 1)]
    while stack:
        key, value, depth = stack.pop()
        where = key or "(top level)"
        if depth > MAX_DEPTH:
            raise DataError(f"nested more than {MAX_DEPTH} levels deep", file=str(path),
                            field=where, value=None)
        if isinstance(value, dict):
            for name, item in value.items():
                _check_text(name, path, where)
                stack.append((f"{key}.{name}" if key else name, item, depth + 1))
        elif isinstance(value, list):
            stack.extend((f"{key}.{index}", item, depth + 1) for index, item in enumerate(value))
        elif isinstance(value, str):
            _check_text(value, path, where)
        elif isinstance(value, int) and not isinstance(value, bool) and not (
                _INT64[0] <= value <= _INT64[1]):
            raise DataError("is an integer beyond 64 bits (|n| >= 2^63)", file=str(path),
                            field=where, value=None)


def _check_text(text: str, path, where: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as error:
        raise DataError(f"holds a lone surrogate ({text[error.start]!r}), which is not Unicode "
                        "text", file=str(path), field=where, value=None) from None


def _reject_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def parse_summary(raw: bytes, path) -> dict:
    """Parse the bytes of a ``summary.json`` and check that this version can read it.

    Raises
    ------
    DataError
        If the bytes are not UTF-8 JSON (NaN and Infinity are not JSON), the top level is not an
        object, or ``format_version`` is missing from a summary that names a version this twitchfit
        does not know (a result folder written by a newer version).
    """
    try:
        summary = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except RecursionError:
        raise DataError(f"invalid JSON: nested too deeply (at most {MAX_DEPTH} levels)",
                        file=str(path), field=SUMMARY_FILE, value=None) from None
    except UnicodeDecodeError as error:
        raise DataError(f"not UTF-8 text ({error.reason} at byte {error.start})", file=str(path),
                        field=SUMMARY_FILE, value=None) from None
    except json.JSONDecodeError as error:
        raise DataError(f"invalid JSON: {error.msg} at line {error.lineno}", file=str(path),
                        field=SUMMARY_FILE, value=None) from None
    except ValueError as error:
        raise DataError(f"invalid JSON: {error}", file=str(path), field=SUMMARY_FILE,
                        value=None) from None
    if not isinstance(summary, dict):
        raise DataError("must be a JSON object", file=str(path), field="(top level)",
                        value=type(summary).__name__)
    _check_plain_values(summary, path)
    version = summary.get("format_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise DataError("must be a positive integer", file=str(path), field="format_version",
                        value=version)
    if version > FORMAT_VERSION:
        raise DataError(f"written by a newer twitchfit (result format {version}; this version "
                        f"{__version__} reads up to {FORMAT_VERSION}): upgrade twitchfit to read "
                        "it",
                        file=str(path), field="format_version", value=version)
    return summary


def read_summary_bytes(result_dir) -> tuple[bytes, Path]:
    """The bytes of a result folder's ``summary.json`` and its path.

    Raises
    ------
    DataError
        If the folder has no ``summary.json`` file, or it cannot be read (permissions, I/O error),
        or it is not a regular file inside the folder of at most 64 MiB
        (:func:`twitchfit.results.contents.result_member`).
    """
    path = Path(result_dir) / SUMMARY_FILE
    if not path.is_file():
        raise DataError("not a twitchfit result folder (no summary.json)", file=str(result_dir),
                        field=SUMMARY_FILE, value=None)
    resolved = result_member(result_dir, SUMMARY_FILE, "json", SUMMARY_FILE)
    try:
        return resolved.read_bytes(), path
    except OSError as error:
        raise DataError(f"cannot read the file ({error.strerror or error})", file=str(path),
                        field=SUMMARY_FILE, value=None) from None


def read_summary_json(result_dir) -> dict:
    """Read ``summary.json`` of a result folder as parsed JSON, its format checked
    (:func:`parse_summary`).

    Readers of a summary's contents use :func:`twitchfit.results.summary.read_summary`, which checks
    every field and migrates older formats.

    Raises
    ------
    DataError
        If the folder or its summary is missing, unreadable, not valid JSON or from a newer version.
    """
    return parse_summary(*read_summary_bytes(result_dir))
