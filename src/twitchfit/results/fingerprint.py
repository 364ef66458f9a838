"""Which inputs made a fit: one definition, used by the summary, the database, the up-to-date check
of ``twitchfit fit --resume`` and the checkpoint of a chain.

The fingerprint is the spec file's SHA-256, one combined hash of the data
(:func:`combined_data_sha256` of the data items, :func:`target_data_items`) and the twitchfit
version.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from ..errors import DataError


def combined_data_sha256(items) -> str | None:
    """One hash for a fit's data items (trace file SHA-256s and ``literature:<row id>``, spec
    order).

    No items: None. One item: that item itself (so a single trace's value is ``sha256sum`` of its
    file). Several: the SHA-256 hex of the items, each followed by a newline, in order.
    """
    items = [str(item) for item in items]
    if not items:
        return None
    if len(items) == 1:
        return items[0]
    return hashlib.sha256("".join(item + "\n" for item in items).encode("utf-8")).hexdigest()


def target_data_items(targets) -> list[str]:
    """The data items of a fit's targets (plain-JSON target entries, spec order).

    A trace contributes its file's SHA-256 (``data.sha256``), a features target taken from the
    literature table ``literature:<row id>``; features typed into the spec contribute nothing (the
    spec hash covers them).
    """
    items = []
    for target in targets:
        if target.get("kind") == "trace":
            items.append((target.get("data") or {}).get("sha256"))
        elif target.get("literature") is not None:
            items.append(f"literature:{target['literature']}")
    return items


def inputs_fingerprint(spec_sha256: str, data_items, version: str) -> dict:
    """What a fit was made from: the only definition used to compare fits with their inputs.

    Parameters
    ----------
    spec_sha256 : str
        SHA-256 hex of the spec file's bytes.
    data_items : iterable of str
        The data items in spec order (see :func:`target_data_items`).
    version : str
        The twitchfit version.

    Returns
    -------
    dict
        ``spec_sha256``, ``data_sha256`` (:func:`combined_data_sha256`) and ``twitchfit_version``.
    """
    return {"spec_sha256": spec_sha256, "data_sha256": combined_data_sha256(data_items),
            "twitchfit_version": version}


def spec_data_items(spec) -> list[str]:
    """The data items of a spec's targets (:func:`target_data_items`), read
    from the files themselves: a trace's file is hashed, not read as a trace or preprocessed.

    Raises
    ------
    DataError
        If a trace's file cannot be read.
    """
    from ..inputs.spec import FeaturesTarget

    items = []
    for target in spec.targets:
        if isinstance(target, FeaturesTarget):
            if target.literature is not None:
                items.append(f"literature:{target.literature}")
            continue
        try:
            items.append(hashlib.sha256(Path(target.path).read_bytes()).hexdigest())
        except OSError as error:
            raise DataError(f"cannot read the file ({error.strerror or error})",
                            file=str(target.path), value=str(target.path)) from None
    return items
