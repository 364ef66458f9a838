"""Writing files so that a failed command leaves nothing behind, and plain-JSON values.

Every output of twitchfit is written under a temporary name and renamed into place when
complete (:func:`atomic_path`, :func:`partial_folder` and :func:`publish_folder` for whole
folders, safe when several processes publish one folder), and output paths are checked before any
work starts (:func:`check_output_path`, :func:`resolve_path`). Output names may not look like the
temporary ones (:func:`reserved_name_reason`), and only temporary folders that record a dead owner
are cleaned up. JSON has no NaN or infinity: :func:`json_ready` and :func:`finite_or_none` turn
them into null.
"""
from __future__ import annotations

import ctypes
import errno
import glob
import json
import math
import os
import shutil
import sys
import uuid
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import DataError


def finite_or_none(value):
    """``float(value)``, or None where it is not a finite number (JSON has no NaN or infinity)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def json_ready(value):
    """Replace non-finite floats by None and NumPy scalars and arrays by plain types,
    recursively."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    return value


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` to write to; it replaces ``path`` when the block ends.

    The temporary name is hidden (``.NAME.<pid>.<random>.partial.SUFFIX``, keeping the suffix so
    writers that choose a format by it still work) and in the same folder, so the final rename is
    atomic: ``path`` is either the old file or the whole new one, never a partial write. If the
    block raises, the temporary file is removed and ``path`` is left as it was; an OSError (disk
    full, no permission) becomes a :class:`~twitchfit.errors.DataError` naming ``path``. The parent
    folder is created if missing.
    """
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
                               f".partial{path.suffix}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield temporary
        os.replace(temporary, path)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise DataError(f"cannot write the file ({error.strerror or error})", file=str(path),
                        value=str(path)) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


#: Free space kept besides the estimated size of a large write (HDF5 metadata), bytes.
FREE_SPACE_MARGIN = 1 << 20


def check_free_space(path, size_bytes: float, what: str) -> None:
    """Refuse, before writing it, a file of about ``size_bytes`` that the disk cannot hold.

    For the HDF5 writers (the chain checkpoint, ``posterior.nc``): HDF5 on a full disk can leave a
    broken file or even crash the process, so the free space of ``path``'s folder (its nearest
    existing parent) must exceed the estimate by 20 % plus :data:`FREE_SPACE_MARGIN`.

    Parameters
    ----------
    path : path
        The file to be written.
    size_bytes : float
        Its estimated size, bytes (the uncompressed size of the arrays in it).
    what : str
        What the file is, for the message (``"the chain checkpoint"``).

    Raises
    ------
    DataError
        Naming ``path``, the estimate and the free space, in MB.
    """
    path = Path(path)
    folder = path.parent if path.parent.exists() else _existing_ancestor(path)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # no figure to compare with: the write itself reports a failure
    needed = 1.2 * float(size_bytes) + FREE_SPACE_MARGIN
    if free < needed:
        raise DataError(f"not enough free space for {what}: it needs about "
                        f"{needed / 1e6:.1f} MB, {free / 1e6:.1f} MB are free in {str(folder)!r}",
                        file=str(path), value=str(path))


def resolve_path(path, field: str | None = None, *, error_class=DataError,
                 expand_user: bool = True) -> Path:
    """``path`` with ``~`` expanded (unless not ``expand_user``) and symlinks resolved, or one
    clear error.

    Raises
    ------
    DataError (or ``error_class``)
        Naming the path and ``field``, where it holds a NUL character, names the home folder of a
        user that does not exist (``~nosuchuser``), or is a symlink loop.
    """
    text = os.fspath(path)
    shown = text.replace("\x00", "\\0")

    def refused(why: str):
        return error_class(f"the path {why}", file=shown, field=field, value=shown)

    if "\x00" in text:
        raise refused("contains a NUL character")
    try:
        expanded = Path(text).expanduser() if expand_user else Path(text)
    except RuntimeError:  # no such user, or no home folder
        raise refused("starts with '~' but that home folder is unknown") from None
    try:
        return expanded.resolve()
    except RuntimeError:  # how Python < 3.13 reports a symlink loop
        raise refused("is a symlink loop") from None
    except OSError as failure:
        if failure.errno == errno.ELOOP:
            raise refused("is a symlink loop") from None
        raise refused(f"cannot be resolved ({failure.strerror or failure})") from None


def _existing_ancestor(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (the working folder at the latest)."""
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path.cwd()  # pragma: no cover - the root always exists


def check_output_path(path, field: str, *, folder: bool = False) -> Path:
    """Check, before anything is computed or written, that ``path`` can be an output file (or
    folder).

    A file may not be an existing folder, a folder may not be an existing file, the nearest
    existing parent must be a folder (not a file), and the folder written in (an existing output
    folder, else that parent) must be writable by this user (``os.access``; a read-only file system
    too), so that a long computation does not end in an error at the last step.

    Raises
    ------
    DataError
        Naming ``path`` and ``field`` (the option, e.g. ``--plot``).
    """
    resolve_path(path, field, expand_user=False)  # a NUL or a symlink loop: one line
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise DataError("is a file, not a folder", file=str(path), field=field, value=str(path))
    if not folder and path.is_dir():
        raise DataError("is a folder; give a file name", file=str(path), field=field,
                        value=str(path))
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        raise DataError(f"cannot write here: {str(ancestor)!r} is a file, not a folder",
                        file=str(path), field=field, value=str(path))
    # Files are written inside an output folder, and beside an output file (then renamed).
    written_in = path if folder and path.is_dir() else ancestor
    if not os.access(written_in, os.W_OK | os.X_OK):
        raise DataError(f"cannot write here: no permission to create files in "
                        f"{str(written_in)!r}", file=str(path), field=field, value=str(path))
    return path


def write_text_atomic(path, text: str) -> Path:
    """Write UTF-8 text to ``path`` through :func:`atomic_path`; return the path."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(payload, path) -> None:
    """Write plain JSON (NaN and inf as null), atomically (:func:`atomic_path`)."""
    write_text_atomic(path, json.dumps(json_ready(payload), indent=2, allow_nan=False) + "\n")


#: Parts of the temporary names twitchfit writes beside an output (``.NAME.partial-*`` and
#: ``.NAME.old-*`` folders, ``.NAME.<pid>.<random>.partial.SUFFIX`` files, and the checkpoint
#: ``NAME.chain.h5`` of :mod:`twitchfit.fit.checkpoint`): a fit's name may contain none of them.
RESERVED_NAME_PARTS = (".partial", ".old-", ".chain.h5")
#: The file inside a temporary folder recording its owner: ``"<pid> <token>\n"``, the PID and
#: token of its name. Removed just before the folder is published.
OWNER_FILE = ".twitchfit-owner"
#: Tokens of this process's temporary folders still being written or published.
_ACTIVE_TOKENS: set[str] = set()


def reserved_name_reason(name: str) -> str | None:
    """Why ``name`` cannot name an output folder (it could collide with a temporary name), or None.

    A name may not start with ``.`` (every temporary name does) and may not contain any of
    :data:`RESERVED_NAME_PARTS`.
    """
    if name.startswith("."):
        return "must not start with '.' (twitchfit's temporary names do)"
    for part in RESERVED_NAME_PARTS:
        if part in name:
            return f"must not contain {part!r} (a part of twitchfit's temporary names)"
    return None


def partial_folder(final) -> Path:
    """A fresh temporary folder next to ``final``, ``.name.partial-PID-TOKEN``, for
    :func:`publish_folder`.

    The folder records its owner (:data:`OWNER_FILE`), and temporary folders of the same name left
    by writers that no longer run are removed first (:func:`_remove_stale`).
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(final.parent, final.name)
    token = uuid.uuid4().hex
    partial = final.parent / f".{final.name}.partial-{os.getpid()}-{token}"
    partial.mkdir()
    _claim(partial, token)
    return partial


def _claim(folder: Path, token: str) -> None:
    """Record this process as the owner of the temporary ``folder`` (its name holds ``token``)."""
    _ACTIVE_TOKENS.add(token)
    (folder / OWNER_FILE).write_text(f"{os.getpid()} {token}\n", encoding="ascii")


def _token_of(folder: Path) -> str:
    return folder.name.rsplit("-", 1)[-1]


def publish_folder(partial, final) -> None:
    """Move the complete folder ``partial`` (from :func:`partial_folder`) to ``final``, replacing an
    older ``final``; the last of several concurrent writers wins.

    Writers into one parent folder take turns (an exclusive ``flock`` on the parent folder, held for
    the renames only). Where Linux's ``renameat2(RENAME_EXCHANGE)`` is available the two folders
    are swapped in one step, so ``final`` is at every moment the old or the new folder; elsewhere
    the old one is first moved aside (two renames). The old folder is then removed.
    """
    partial, final = Path(partial), Path(final)
    token = _token_of(partial)
    (partial / OWNER_FILE).unlink(missing_ok=True)
    old = None
    try:
        with _folder_lock(final.parent):
            if not (final.exists() or final.is_symlink()):
                os.rename(partial, final)
            elif _exchange(partial, final):
                old = partial  # now holds the old folder
            else:
                old = final.parent / f".{final.name}.old-{os.getpid()}-{token}"
                os.rename(final, old)
                os.rename(partial, final)
            if old is not None and old.is_symlink():  # the old ``final`` was a link: drop it
                old.unlink()
                old = None
            if old is not None:
                _claim(old, token)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        _ACTIVE_TOKENS.discard(token)


@contextmanager
def _folder_lock(folder: Path):
    """Hold an exclusive ``flock`` on ``folder`` (nothing where the platform or file system has
    none: then concurrent writers are as safe as their renames)."""
    try:
        import fcntl

        descriptor = os.open(folder, os.O_RDONLY)
    except (ImportError, OSError):
        yield
        return
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX)
        except OSError:
            pass
        yield
    finally:
        os.close(descriptor)  # releases the lock


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(first: Path, second: Path) -> bool:
    """Swap two paths atomically with Linux's ``renameat2(RENAME_EXCHANGE)``; False where the
    C library, kernel or file system does not offer it (nothing is changed then)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint)
    renameat2.restype = ctypes.c_int
    if renameat2(_AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second),
                 _RENAME_EXCHANGE) == 0:
        return True
    number = ctypes.get_errno()
    if number in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(number, os.strerror(number), str(first), None, str(second))


def _remove_stale(out_dir: Path, name: str) -> None:
    """Remove temporary folders of output ``name`` that are known to be stale.

    A folder ``.name.partial-PID-TOKEN`` or ``.name.old-PID-TOKEN`` is removed only if its
    :data:`OWNER_FILE` holds exactly that PID and token, and that process has exited (or is this
    one and no longer writes it). Anything else that merely looks like a temporary folder, even of
    a writer that has exited, is left alone: it may be someone's data.
    """
    for pattern in (f".{glob.escape(name)}.partial-*", f".{glob.escape(name)}.old-*"):
        for folder in out_dir.glob(pattern):
            owner = folder.name[len(f".{name}."):].split("-", 1)[-1]
            pid_text, _, token = owner.partition("-")
            if not (pid_text.isdigit() and token) or folder.is_symlink():
                continue
            try:
                recorded = (folder / OWNER_FILE).read_text(encoding="ascii")
            except (OSError, UnicodeDecodeError):
                continue
            if recorded != f"{pid_text} {token}\n":
                continue
            pid = int(pid_text)
            if (pid == os.getpid() and token not in _ACTIVE_TOKENS) or (
                    pid != os.getpid() and not _running(pid)):
                shutil.rmtree(folder, ignore_errors=True)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
