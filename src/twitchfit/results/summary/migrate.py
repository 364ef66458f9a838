"""Summaries written by twitchfit 0.1 (format 1) as format 2: the duplicate keys dropped."""
from __future__ import annotations

from .file import FORMAT_VERSION


def _migrate_prior(prior):
    if not isinstance(prior, dict):
        return prior
    prior = dict(prior)
    describe = prior.pop("describe", None)
    if prior.get("description") is None and describe is not None:
        prior["description"] = describe
    interval = prior.pop("interval_90", None)
    if isinstance(interval, list) and len(interval) == 2:
        prior.setdefault("q05", interval[0])
        prior.setdefault("q95", interval[1])
    return prior


def migrate_format1(data: dict) -> dict:
    """A format-1 summary (twitchfit 0.1) as format 2: the duplicate keys dropped.

    Prior entries keep ``description`` (from ``describe`` where only that was written) and
    ``q05``/``q95`` (from ``interval_90`` where only that was written); the provenance keeps
    ``mcmc_seed`` (from ``seed`` where only that was written). Nothing else changes.
    """
    data = dict(data)
    data["format_version"] = FORMAT_VERSION
    parameters = data.get("parameters")
    if isinstance(parameters, dict):
        data["parameters"] = {name: ({**entry, "prior": _migrate_prior(entry.get("prior"))}
                                     if isinstance(entry, dict) else entry)
                              for name, entry in parameters.items()}
    provenance = data.get("provenance")
    if isinstance(provenance, dict):
        provenance = dict(provenance)
        seed = provenance.pop("seed", None)
        if provenance.get("mcmc_seed") is None and seed is not None:
            provenance["mcmc_seed"] = seed
        spec = provenance.get("spec")
        if isinstance(spec, dict) and isinstance(spec.get("parameters"), dict):
            provenance["spec"] = {**spec, "parameters": {
                name: ({**entry, "prior": _migrate_prior(entry.get("prior"))}
                       if isinstance(entry, dict) else entry)
                for name, entry in spec["parameters"].items()}}
        data["provenance"] = provenance
    return data
