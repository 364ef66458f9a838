"""The files a result folder names, checked before they are read: inside the folder, of their kind.

A result folder received from someone else is input like any other. Its ``summary.json`` names the
figures (``files.figures``), and ``summary.json`` and ``posterior.nc`` are in it by name. Every
command reads such a file only through :func:`result_member`, which requires that its path, symlinks
resolved, lies inside the (resolved) folder, that it is a regular file (not a folder, FIFO or
device), not larger than its kind allows, and that its first bytes are those of its kind. So a
folder whose summary names ``/home/you/.ssh/id_rsa.png`` or ``../../secret.png``, or whose
``fit.png`` is a symlink leaving it, cannot make ``twitchfit report`` embed a file of the reader's.

:func:`files_read` lists a folder's files as a command's inputs, so that an output that would
replace one of them (``report R --out R/summary.json``) can be refused.

Not for files a user names on the command line or in a spec (those are the user's own choice).
"""
from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path

from ..errors import DataError
from ..files import resolve_path


@dataclass(frozen=True)
class FileKind:
    """What a file of a result folder must look like.

    Attributes
    ----------
    description : str
        For messages ("a PNG image").
    signatures : tuple of bytes
        Accepted first bytes (empty: any).
    max_bytes : int or None
        Largest size read, bytes (None: no limit).
    """

    description: str
    signatures: tuple = ()
    max_bytes: int | None = None


_MiB = 1024 * 1024
#: The kinds of file a result folder holds.
KINDS = {
    "png": FileKind("a PNG image", (b"\x89PNG\r\n\x1a\n",), 64 * _MiB),
    # NetCDF-4 is HDF5; the classic formats (CDF1, CDF2, CDF5) are accepted too
    "netcdf": FileKind("a NetCDF (HDF5) file",
                       (b"\x89HDF\r\n\x1a\n", b"CDF\x01", b"CDF\x02", b"CDF\x05")),
    "json": FileKind("a JSON file", (), 64 * _MiB),
    "csv": FileKind("a CSV file", (), 256 * _MiB),
}


def result_member(folder, name, kind: str, field: str, *, in_summary: bool = False
                  ) -> Path | None:
    """The resolved path of the file ``name`` of result folder ``folder``, checked; None if absent.

    Parameters
    ----------
    folder : path
        The result folder.
    name : str
        The file's name as the folder gives it (relative to the folder).
    kind : {"png", "netcdf", "json", "csv"}
        What the file must be (:data:`KINDS`).
    field : str
        What names the file, for messages: a key of ``summary.json`` (``files.figures.fit``) or the
        file's fixed name (``posterior.nc``).
    in_summary : bool
        ``field`` is a key of ``summary.json``: messages name that file, the key and ``name``;
        otherwise they name ``folder / name``.

    Returns
    -------
    Path or None
        The path with symlinks resolved (read this one, not ``folder / name``), or None when nothing
        is there, so that the caller can say the file is missing.

    Raises
    ------
    DataError
        Naming the file and ``field``: ``name`` is not a file name, its path leaves the
        folder or loops, or the file is not a regular file, is too large or not of its kind.
    """
    folder = Path(folder)
    expected = KINDS[kind]
    if not isinstance(name, str) or not name or "\x00" in name:
        raise DataError(f"must be the name of a file in the result folder, got {name!r}",
                        file=str(folder / "summary.json") if in_summary else str(folder),
                        field=field, value=name)
    if in_summary:
        shown, what = str(folder / "summary.json"), f"{name!r} "
    else:
        shown, what = str(folder / name), ""

    def refused(message: str) -> DataError:
        return DataError(what + message, file=shown, field=field, value=name)

    try:
        root = resolve_path(folder, expand_user=False)
        path = resolve_path(folder / name, expand_user=False)
    except DataError as error:
        raise refused(f"cannot be resolved: {error.message}") from None
    if not path.is_relative_to(root):
        raise refused(f"leads outside the result folder {str(folder)!r}; a result folder may only "
                      "name files inside it")
    try:
        status = os.stat(path)
        if not stat.S_ISREG(status.st_mode):
            raise refused(f"is not a regular file; expected {expected.description}")
        if expected.max_bytes is not None and status.st_size > expected.max_bytes:
            raise refused(f"is {status.st_size} bytes, more than {expected.description} of a "
                          f"result folder may be ({expected.max_bytes} bytes)")
        if expected.signatures:
            with open(path, "rb") as handle:
                start = handle.read(max(len(signature) for signature in expected.signatures))
            if not start.startswith(expected.signatures):
                raise refused(f"is not {expected.description}")
    except FileNotFoundError:
        return None
    except OSError as error:
        raise refused(f"cannot read the file ({error.strerror or error})") from None
    return path


def files_read(folders, besides=()) -> dict[Path, Path]:
    """Every regular file in the result folders ``folders`` but those named ``besides``: what a
    command reading the folders takes as input, keyed by its resolved path.

    Parameters
    ----------
    folders : iterable of path
        Result folders.
    besides : iterable of str
        File names that are the command's own output (``report.html``), not input.

    Returns
    -------
    dict of Path to Path
        Resolved path -> the path as inside its folder (for messages).
    """
    found = {}
    for folder in folders:
        try:
            children = list(Path(folder).iterdir())
        except OSError:
            continue  # reported by the reader
        for child in children:
            if child.name not in besides and child.is_file():
                found[child.resolve()] = child
    return found
