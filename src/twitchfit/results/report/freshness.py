"""Whether a result folder's ``report.html`` is current: a digest of everything the report is made
from, written into the report and compared before it is made again.

A report is a pure function of its result folder (``summary.json``, ``posterior.nc``, the
figures), of twitchfit's code and of the plotting library that draws its figures. The digest is a
SHA-256 over all of them: every entry of the folder (a regular file by name and bytes, a symbolic
link by name and target, never followed) but the report itself, the draws it writes beside it and
the owner record of a folder being written (:data:`twitchfit.files.OWNER_FILE`, removed when it is
published), the source of every module of the installed twitchfit package and its shipped data, and
the versions of matplotlib, numpy and Python. ``report --index`` of a folder whose reports carry the
digest of their folder as it is now skips them: the report it would write is the one already there,
byte for byte. Any change to an input, to twitchfit's code or to those versions makes a new digest,
and the report is made again.

The digest is an HTML comment on the report's second line, ``<!-- twitchfit report inputs
sha256:<64 hex digits> -->``; nothing else in the report depends on it.
"""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import stat
from importlib import metadata
from pathlib import Path

#: What a report writes beside itself (:data:`.interactive.DRAWS_FILE`), not one of its inputs.
REPORT_OUTPUT = "draws.csv"
_PREFIX = "<!-- twitchfit report inputs sha256:"
_SUFFIX = " -->"
#: Bytes of a report read to find its digest (the doctype line and the comment).
_HEAD_BYTES = 256


def _update_with_file(digest, path: Path) -> None:
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)


@functools.cache
def _code_digest() -> str:
    """SHA-256 of twitchfit's installed sources and data and of the libraries that draw."""
    import twitchfit

    digest = hashlib.sha256()
    for name in ("matplotlib", "numpy", "plotly"):
        digest.update(f"{name} {metadata.version(name)}\n".encode())
    digest.update(f"python {platform.python_version()}\n".encode())
    root = Path(twitchfit.__file__).resolve().parent
    for path in sorted(root.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            digest.update(f"{path.relative_to(root).as_posix()}\n".encode())
            _update_with_file(digest, path)
    return digest.hexdigest()


def inputs_digest(result_dir, report_name: str, variant: str = "") -> str:
    """The digest of what the report of ``result_dir`` is made from.

    Parameters
    ----------
    result_dir : path
        A result folder.
    report_name : str
        The report's file name in the folder (left out of the digest, as is ``draws.csv``, which
        the report writes beside itself).
    variant : str
        How the report is made (where it gets its JavaScript), part of the digest.

    Returns
    -------
    str
        64 lowercase hexadecimal digits.
    """
    from ...files import OWNER_FILE

    digest = hashlib.sha256(_code_digest().encode())
    digest.update(f"variant {variant}\n".encode())
    folder = Path(result_dir)
    for entry in sorted(os.scandir(folder), key=lambda item: item.name):
        # the owner record of a folder being written goes when it is published
        if entry.name in (report_name, REPORT_OUTPUT, OWNER_FILE):
            continue
        status = entry.stat(follow_symlinks=False)
        if stat.S_ISLNK(status.st_mode):
            digest.update(f"link {entry.name} {os.readlink(entry.path)}\n".encode())
        elif stat.S_ISREG(status.st_mode):
            digest.update(f"file {entry.name} {status.st_size}\n".encode())
            _update_with_file(digest, Path(entry.path))
        else:
            digest.update(f"other {entry.name} {stat.S_IFMT(status.st_mode)}\n".encode())
    return digest.hexdigest()


def with_related(digest: str, related) -> str:
    """``digest`` combined with the digests of the other folders a report draws on (its model
    comparison's); ``digest`` itself where there are none."""
    related = list(related)
    if not related:
        return digest
    return hashlib.sha256("\n".join([digest, *related]).encode()).hexdigest()


def stamped(text: str, digest: str) -> str:
    """The report ``text`` (an HTML document starting with its doctype line) with the digest
    comment as its second line."""
    first, newline, rest = text.partition("\n")
    return f"{first}{newline}{_PREFIX}{digest}{_SUFFIX}\n{rest}"


def is_current(report_path, digest: str) -> bool:
    """Whether ``report_path`` is a regular file (not a link) whose digest comment is ``digest``."""
    try:
        status = os.lstat(report_path)
        if not stat.S_ISREG(status.st_mode):
            return False
        with open(report_path, "rb") as handle:
            head = handle.read(_HEAD_BYTES)
    except OSError:
        return False
    return f"\n{_PREFIX}{digest}{_SUFFIX}\n".encode() in head
