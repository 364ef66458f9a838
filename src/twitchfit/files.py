"""Writing files so that a failed command leaves nothing behind, and plain-JSON values.

Every output of twitchfit is written under a temporary name and renamed into place when
complete (:func:`atomic_path`, :func:`partial_folder` and :func:`publish_folder` for whole
folders), and output paths are checked before any work starts (:func:`check_output_path`). JSON
has no NaN or infinity: :func:`json_ready` and :func:`finite_or_none` turn them into null.
"""
from __future__ import annotations

import json
import math
import os
import shutil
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


def _existing_ancestor(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (the working folder at the latest)."""
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path.cwd()  # pragma: no cover - the root always exists


def check_output_path(path, field: str, *, folder: bool = False) -> Path:
    """Check, before anything is computed or written, that ``path`` can be an output file (or
    folder).

    A file may not be an existing folder, a folder may not be an existing file, and the nearest
    existing parent must be a folder (not a file), so that a long computation does not end in an
    error at the last step.

    Raises
    ------
    DataError
        Naming ``path`` and ``field`` (the option, e.g. ``--plot``).
    """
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
    return path


def write_text_atomic(path, text: str) -> Path:
    """Write UTF-8 text to ``path`` through :func:`atomic_path`; return the path."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(payload, path) -> None:
    """Write plain JSON (NaN and inf as null), atomically (:func:`atomic_path`)."""
    write_text_atomic(path, json.dumps(json_ready(payload), indent=2, allow_nan=False) + "\n")


def partial_folder(final) -> Path:
    """A fresh temporary folder next to ``final`` (``.name.partial-PID``), for
    :func:`publish_folder`."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(final.parent, final.name)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir()
    return partial


def publish_folder(partial, final) -> None:
    """Move the complete folder ``partial`` to ``final``, replacing an older ``final``.

    Two renames: the old folder is moved aside, then the new one into place, so ``final`` is at
    every moment either the old or the new folder, never a mixture.
    """
    partial, final = Path(partial), Path(final)
    if final.exists():
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, old)
        os.replace(partial, final)
        shutil.rmtree(old)
    else:
        os.replace(partial, final)


def _remove_stale(out_dir: Path, name: str) -> None:
    """Remove temporary folders of this fit left by writers that no longer run (a crash, a kill)."""
    for pattern in (f".{name}.partial-*", f".{name}.old-*"):
        for folder in out_dir.glob(pattern):
            pid_text = folder.name.rsplit("-", 1)[-1]
            if pid_text.isdigit() and int(pid_text) != os.getpid() and not _running(int(pid_text)):
                shutil.rmtree(folder, ignore_errors=True)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
