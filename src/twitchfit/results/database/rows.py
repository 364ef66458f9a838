"""A result folder's summary as database rows, and the display order of parameters and quantities.

The summary is read and checked once, by :func:`twitchfit.results.summary.read_summary` (a 0.1
summary is migrated on read); the rows are built from the checked
:class:`~twitchfit.results.summary.Summary`. Parameter and derived-quantity order comes from the
fits' models (:func:`twitchfit.model.registry.get_model`), the fit's nuisance parameters following;
names no model declares come last, alphabetically.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from ...model.vocabulary import FEATURE_UNITS, NUISANCE_NAMES
from ..summary import (
    TARGET_QUANTITIES,
    Summary,
    combined_data_sha256,
    parse_summary_file,
    target_data_items,
)
from ..summary.file import read_summary_bytes

#: Summary-statistic keys of a posterior entry.
POSTERIOR_KEYS = ("mean", "sd", "median", "q05", "q95")


# -- display order ---------------------------------------------------------------------------------

def _models(model_names):
    from ...model.registry import get_model

    out = []
    for name in model_names:
        try:
            out.append(get_model(str(name)))
        except KeyError:
            continue
    return out


def parameter_order(model_names) -> tuple[str, ...]:
    """Display order of parameters: each model's own (in model order), then the nuisance
    parameters."""
    names = []
    for model in _models(model_names):
        names += [name for name in model.parameter_names if name not in names]
    return tuple(names) + tuple(name for name in NUISANCE_NAMES if name not in names)


def derived_order(model_names) -> tuple[str, ...]:
    """Display order of derived quantities: the twitch features, then each model's own."""
    names = list(FEATURE_UNITS)
    for model in _models(model_names):
        names += [name for name in model.derived_units if name not in names]
    return tuple(names)


def ordered(names, order) -> list:
    """``names`` sorted by their place in ``order``; others after, alphabetically."""
    rank = {name: i for i, name in enumerate(order)}
    return sorted(names, key=lambda name: (rank.get(name, len(rank)), name))


# -- rows ------------------------------------------------------------------------------------------

def data_sha256(summary) -> str | None:
    """The combined data hash of a summary (:func:`twitchfit.results.summary.combined_data_sha256`
    of its targets' data items).

    Parameters
    ----------
    summary : Summary or dict
        A checked summary, or plain JSON holding at least ``targets``.

    Returns
    -------
    str or None
        A SHA-256 hex digest, ``literature:<row id>``, or None when no target comes from a file or
        the literature table.
    """
    targets = summary.targets if isinstance(summary, Summary) else summary["targets"]
    return combined_data_sha256(target_data_items(targets))


@dataclass(frozen=True)
class LoadedResult:
    """One result folder's summary, checked and turned into rows."""

    folder: str
    name: str
    result_hash: str
    fit: dict
    parameters: list
    derived: list
    targets: list
    trace_noise: list = ()


def load_result(result_dir) -> LoadedResult:
    """Read and check one result folder's ``summary.json`` and build its database rows.

    Raises
    ------
    DataError
        If the folder has no ``summary.json``, it is not valid UTF-8 JSON, or a field is missing or
        of the wrong type (naming the file, the dotted field and the value).
    """
    folder = Path(result_dir)
    raw, path = read_summary_bytes(folder)
    summary = parse_summary_file(raw, path)
    result_hash = hashlib.sha256(raw).hexdigest()
    fit = _fit_row(summary, raw.decode("utf-8"), result_hash)
    return LoadedResult(str(folder), summary.name, result_hash, fit, _parameter_rows(summary),
                        _derived_rows(summary), _target_rows(summary), trace_noise_rows(summary))


def _fit_row(summary: Summary, text: str, result_hash: str) -> dict:
    diagnostics = summary.diagnostics or {}
    least = summary.least_squares
    provenance = summary.provenance
    condition = summary.condition
    return {
        "name": summary.name, "title": summary.title, "muscle": condition.muscle,
        "species": condition.species, "temperature_c": condition.temperature_c,
        "literature": condition.literature, "model": summary.model, "status": summary.status,
        "feasible": summary.feasible, "converged": diagnostics.get("converged"),
        "n_draws": diagnostics.get("n_draws"),
        "ls_chisqr": least.get("chisqr"), "ls_redchi": least.get("redchi"),
        "ls_aic": least.get("aic"), "ls_bic": least.get("bic"), "ls_n_data": least.get("n_data"),
        "ls_success": least.get("success"),
        "spec_path": provenance.spec_path, "spec_sha256": provenance.spec_sha256,
        "data_sha256": summary.inputs_fingerprint()["data_sha256"],
        "twitchfit_version": provenance.twitchfit_version, "seed": provenance.mcmc_seed,
        "least_squares_seed": provenance.least_squares_seed, "summary_format": summary.read_format,
        "result_hash": result_hash, "summary_json": text,
    }


def _statistics(block: dict, name: str) -> dict:
    """Posterior statistics of one entry (all None when absent)."""
    entry = block.get(name) or {}
    row = {key: entry.get(key) for key in POSTERIOR_KEYS}
    row["n_draws"] = entry.get("n")
    row["n_non_finite"] = entry.get("n_non_finite")
    return row


def _parameter_rows(summary: Summary) -> list:
    least = summary.least_squares["parameters"]
    posterior = (summary.posterior or {}).get("parameters") or {}
    rows = []
    for name, entry in summary.parameters.items():
        if name in least:
            ls_value, ls_stderr = least[name].get("value"), least[name].get("stderr")
        else:
            ls_value, ls_stderr = entry.value, None
        prior = entry.prior
        width = summary.prior_vs_posterior.get(name) or {}
        rows.append({
            "parameter": name, "unit": entry.unit, "vary": entry.vary, "initial": entry.value,
            "lower": entry.min, "upper": entry.max, "ls_value": ls_value, "ls_stderr": ls_stderr,
            **_statistics(posterior, name),
            "prior": None if prior is None else prior.description,
            "prior_dist": None if prior is None else prior.dist,
            "from_prior": width.get("from_prior"),
        })
    return rows


def _derived_rows(summary: Summary) -> list:
    least = summary.least_squares_derived
    posterior = (summary.posterior or {}).get("derived") or {}
    units = summary.units.get("derived") or {}
    return [{"quantity": name, "unit": units.get(name), "ls_value": least.get(name),
             **_statistics(posterior, name)}
            for name in ordered(set(least) | set(posterior), derived_order([summary.model]))]


def target_temperatures(summary_json: dict) -> list:
    """Each target's temperature (degrees C) in a multi-condition fit's plain-JSON summary (its
    spec's ``[temperature]``), else an empty list."""
    provenance = summary_json.get("provenance") if isinstance(summary_json, dict) else None
    spec = provenance.get("spec") if isinstance(provenance, dict) else None
    temperature = spec.get("temperature") if isinstance(spec, dict) else None
    values = temperature.get("target_temperatures_c") if isinstance(temperature, dict) else None
    if not isinstance(values, list):
        return []
    return [float(value) if isinstance(value, (int, float)) and not isinstance(value, bool)
            else None for value in values]


#: The condition columns of a ``targets`` row (layout 5), each the target's own or the fit's.
TARGET_CONDITION_COLUMNS = ("temperature_c", "recording", "species", "muscle")


def target_conditions(summary_json: dict) -> list:
    """The condition of each target of a plain-JSON summary: a dict of
    :data:`TARGET_CONDITION_COLUMNS` per target, in order.

    ``temperature_c`` (degrees C) is the target's own in a multi-condition fit
    (:func:`target_temperatures`), else the fit's ``[condition]`` one; ``recording`` the target's
    recording id in a pooled fit, else None; ``species`` and ``muscle`` the fit's ``[condition]``.
    Any of them may be None; a summary without a list of targets gives an empty list.
    """
    targets = summary_json.get("targets") if isinstance(summary_json, dict) else None
    if not isinstance(targets, list):
        return []
    condition = summary_json.get("condition")
    condition = condition if isinstance(condition, dict) else {}
    spec = (summary_json.get("provenance") or {}).get("spec")
    pooling = spec.get("pooling") if isinstance(spec, dict) else None
    recordings = pooling.get("target_recordings") if isinstance(pooling, dict) else None
    recordings = recordings if isinstance(recordings, list) else []
    temperatures = target_temperatures(summary_json)
    fit_temperature = condition.get("temperature_c")
    if not isinstance(fit_temperature, (int, float)) or isinstance(fit_temperature, bool):
        fit_temperature = None
    out = []
    for index in range(len(targets)):
        own = temperatures[index] if index < len(temperatures) else None
        recording = recordings[index] if index < len(recordings) else None
        out.append({
            "temperature_c": own if own is not None else fit_temperature,
            "recording": recording if isinstance(recording, str) else None,
            **{key: condition.get(key) if isinstance(condition.get(key), str) else None
               for key in ("species", "muscle")}})
    return out


def _target_rows(summary: Summary) -> list:
    units = summary.units.get("derived") or {}
    rows = []
    conditions = target_conditions({"targets": list(summary.targets),
                                    "condition": summary.condition.to_json(),
                                    "provenance": {"spec": summary.provenance.spec}})
    for index, target in enumerate(summary.targets):
        kind = target["kind"]
        base = {"target_index": index, "kind": kind, "value": None, "sd": None, "sd_origin": None,
                "unit": None, "signal": None, "literature": None, "source": None, "path": None,
                "sha256": None, **conditions[index]}
        if kind == "features":
            base["literature"] = target.get("literature")
            base["source"] = target.get("source")
            for quantity in TARGET_QUANTITIES:
                value = target.get(quantity)
                if value is None:
                    continue
                rows.append({**base, "quantity": quantity, "value": value,
                             "sd": target.get(f"{quantity}_sd"),
                             "sd_origin": target.get(f"{quantity}_sd_origin") or "spec",
                             "unit": FEATURE_UNITS[quantity] if quantity != "f_peak"
                             else units.get("f_peak")})
        else:
            data = target["data"]
            noise = target.get("noise_sd")
            rows.append({**base, "quantity": "trace", "sd": noise,
                         "sd_origin": "spec" if noise is not None else "fitted",
                         "unit": data.get("unit"), "signal": target.get("signal"),
                         "path": data["source"], "sha256": data["sha256"]})
    return rows


#: The reason recorded for a trace target whose summary has no noise model (twitchfit 0.1).
UNRECORDED_NOISE_REASON = ("not recorded: the summary was written before noise models were "
                           "(twitchfit 0.1 fitted independent Gaussian noise)")


def trace_noise_rows(summary: Summary) -> list:
    """One ``trace_noise`` row per trace target: its noise model and the fitted AR(1) coefficient.

    ``model``, ``requested``, ``reason``, ``pre_stimulus_lag1``, ``pre_stimulus_n`` and
    ``threshold`` are the target's ``noise`` entry in the summary
    (:func:`twitchfit.fit.noise.choose_noise_model`); for an AR(1) trace the ``ar1_*`` columns hold
    the least-squares value and posterior statistics of ``noise_ar1`` (dimensionless, per sample),
    else None. A summary without a noise entry (twitchfit 0.1) gives ``model`` ``white`` and
    :data:`UNRECORDED_NOISE_REASON`.
    """
    least = summary.least_squares["parameters"]
    posterior = (summary.posterior or {}).get("parameters") or {}
    rows = []
    for index, target in enumerate(summary.targets):
        if target["kind"] != "trace":
            continue
        noise = target.get("noise")
        if not isinstance(noise, dict):
            noise = {"model": "white", "reason": UNRECORDED_NOISE_REASON}
        ar1 = noise.get("model") == "ar1" and "noise_ar1" in summary.parameters
        statistics = _statistics(posterior if ar1 else {}, "noise_ar1")
        ls_value = None
        if ar1:
            ls_value = (least["noise_ar1"].get("value") if "noise_ar1" in least
                        else summary.parameters["noise_ar1"].value)
        rows.append({"target_index": index, "model": noise.get("model"),
                     "requested": noise.get("requested"), "reason": noise.get("reason"),
                     "pre_stimulus_lag1": noise.get("pre_stimulus_lag1"),
                     "pre_stimulus_n": noise.get("n"), "threshold": noise.get("threshold"),
                     "ar1_ls_value": ls_value,
                     **{f"ar1_{key}": statistics[key] for key in POSTERIOR_KEYS}})
    return rows
