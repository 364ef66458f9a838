"""Result folders: writing a fit's outputs atomically and reading them back.

``DIR/<name>/`` holds ``summary.json`` (plain JSON, the single source for reports and the database;
its contents are :class:`twitchfit.results.summary.Summary`),
``posterior.nc`` (ArviZ InferenceData in NetCDF, see :mod:`twitchfit.results.posterior`: posterior,
prior, observed data, pointwise log-likelihood, posterior predictive and sample stats), and the
figures ``fit.png``, ``corner.png`` and ``chains.png``. Everything is written into a temporary
folder that is renamed into place when complete, so a result folder that exists is always whole.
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

from .. import __version__
from ..errors import DataError
from .posterior import inference_data

SUMMARY_FILE = "summary.json"
POSTERIOR_FILE = "posterior.nc"
FIGURES = ("fit.png", "corner.png", "chains.png")
#: Version of the result-folder format (``format_version`` in summary.json). Readers refuse newer
#: ones.
FORMAT_VERSION = 2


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


def write_result(result, out_dir) -> Path:
    """Write ``out_dir/<name>/`` atomically and return its path.

    Parameters
    ----------
    result : twitchfit.fit.pipeline.FitResult
    out_dir : path
        The parent folder (created if missing).
    """
    from ..plots import chains_figure, corner_figure, fit_figure, save_figure
    from .summary import build_summary

    final = Path(out_dir) / result.spec.name
    partial = partial_folder(final)
    try:
        summary = build_summary(result)
        files = {"summary": SUMMARY_FILE, "posterior": None, "figures": {}}
        units = summary.units["parameters"]
        problem = result.prepared.problem
        least = result.least_squares
        save_figure(fit_figure(problem, result.prepared.prepared_traces, least.values,
                               result.posterior, title=f"{result.spec.title} [{result.status}]"),
                    partial / "fit.png")
        files["figures"]["fit"] = "fit.png"
        if result.posterior is not None:
            save_figure(corner_figure(result.posterior, least.values, units),
                        partial / "corner.png")
            save_figure(chains_figure(result.posterior, units), partial / "chains.png")
            files["figures"].update({"corner": "corner.png", "chains": "chains.png"})
            inference_data(result, summary.units).to_netcdf(str(partial / POSTERIOR_FILE))
            files["posterior"] = POSTERIOR_FILE
        write_json(summary.with_files(files).to_json(), partial / SUMMARY_FILE)
        publish_folder(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final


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


def find_result_dirs(parent, field: str = "result folder") -> list[Path]:
    """The result folders directly inside ``parent`` (subfolders holding a ``summary.json``).

    Hidden folders (the ``.name.partial-*`` folders of writes in progress) are skipped. Sorted by
    name.

    Raises
    ------
    DataError
        If ``parent`` is not a folder (``field`` names the argument in the message).
    """
    parent = Path(parent)
    if not parent.is_dir():
        raise DataError("not a folder", file=str(parent), field=field, value=str(parent))
    return sorted(child for child in parent.iterdir()
                  if child.is_dir() and not child.name.startswith(".")
                  and (child / SUMMARY_FILE).is_file())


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
        If the folder has no ``summary.json`` file, or it cannot be read (permissions, I/O error).
    """
    path = Path(result_dir) / SUMMARY_FILE
    if not path.is_file():
        raise DataError("not a twitchfit result folder (no summary.json)", file=str(result_dir),
                        field=SUMMARY_FILE, value=None)
    try:
        return path.read_bytes(), path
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
