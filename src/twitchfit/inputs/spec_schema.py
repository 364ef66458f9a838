"""The key table of a fit spec: every key, its type, unit, default and meaning, in one place.

:data:`SPEC_KEYS` is read by :mod:`twitchfit.inputs.spec` (the keys each table accepts, through
:func:`section_keys`) and by :mod:`twitchfit.inputs.spec_reference` (``docs/spec.md``), so the
reference lists exactly the keys the reader accepts. The rules across keys (which combinations are
required, the checks of values) are the reader's; a key's meaning here says them in short.
Times in ms, rates in 1/ms. Plain data; no reading.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SpecKey:
    """One key of a spec table.

    Attributes
    ----------
    section : str
        The table: ``""`` (top level), ``"condition"``, ``"targets.features"``,
        ``"targets.trace"``, ``"parameters.NAME"``, ``"constraints"``, ``"mechanics"``,
        ``"least_squares"`` or ``"mcmc"``.
    key : str
    type : str
        TOML type, e.g. ``"string"``, ``"float"``, ``"array of 2 floats"``.
    unit : str
        ``""`` where it has none.
    default : str
        ``"required"``, ``"optional"`` (no default: absent means not used) or the default value.
        The ``[least_squares]`` and ``[mcmc]`` defaults are those of the settings classes
        (:class:`~twitchfit.inputs.spec_types.McmcSettings`), filled in by the reference.
    meaning : str
    """

    section: str
    key: str
    type: str
    unit: str
    default: str
    meaning: str


_K = SpecKey

#: Every key of every spec table, in the order the reader lists them.
SPEC_KEYS = (
    _K("", "name", "string", "", "required",
       "1-200 characters from A-Z a-z 0-9 _ . -; names the output folder"),
    _K("", "title", "string", "", "required", "a title for reports"),
    _K("", "model", "string", "", "required",
       "a registered model: `biomimetic`; the linear `chain_2` ... `chain_8` (a chain of n "
       "stages, n in the name: declare `rate_1` ... `rate_n`), `two_component`, `raikova`, "
       "`fuglevand`"),
    _K("", "description", "string", "", "optional", "free text, kept in the summary"),
    _K("", "condition", "table", "", "optional", "the experimental condition, `[condition]`"),
    _K("", "targets", "array of tables", "", "required",
       "one or more `[[targets]]`: twitch times (`kind = \"features\"`) or recorded traces "
       "(`kind = \"trace\"`)"),
    _K("", "parameters", "table", "", "required", "one `[parameters.NAME]` table per parameter"),
    _K("", "constraints", "table", "", "optional", "`[constraints]`: the rate order"),
    _K("", "mechanics", "table", "", "optional", "`[mechanics]`: the viscoelastic reading"),
    _K("", "least_squares", "table", "", "optional", "`[least_squares]`: the optimiser"),
    _K("", "mcmc", "table", "", "optional", "`[mcmc]`: the emcee sampler"),
    _K("", "temperature", "table", "", "optional",
       "`[temperature]`: the rates as functions of each target's temperature (a multi-condition "
       "fit)"),
    _K("", "pooling", "table", "", "optional",
       "`[pooling]`: rates per recording, pooled across the targets' recordings"),
    _K("condition", "muscle", "string", "", "optional", "the muscle"),
    _K("condition", "species", "string", "", "optional", "the species"),
    _K("condition", "temperature_c", "float", "degrees C", "optional", "the temperature"),
    _K("condition", "literature", "string", "", "optional",
       "a literature row id (`twitchfit literature`; checked)"),
    _K("targets.features", "kind", "string", "", "required", "`\"features\"`"),
    _K("targets.features", "t_c", "float", "ms", "required unless literature",
       "contraction time, stimulus to peak (so it includes the latency `onset`)"),
    _K("targets.features", "t_c_sd", "float > 0", "ms", "required unless literature",
       "its spread; with literature it overrides or fills in the table's"),
    _K("targets.features", "t_half", "float", "ms", "required unless literature",
       "half-relaxation time, peak to half of peak"),
    _K("targets.features", "t_half_sd", "float > 0", "ms", "required unless literature",
       "its spread; with literature it overrides or fills in the table's"),
    _K("targets.features", "f_peak", "float", "force unit", "optional",
       "peak force; with f_peak_sd (both or neither)"),
    _K("targets.features", "f_peak_sd", "float > 0", "force unit", "optional", "its spread"),
    _K("targets.features", "literature", "string", "", "optional",
       "a literature row id instead of t_c and t_half: times and spreads from the table"),
    _K("targets.features", "temperature_c", "float", "degrees C",
       "the literature row's (middle of its range)",
       "with `[temperature]` only: the temperature of this target"),
    _K("targets.features", "recording", "string", "", "required with [pooling]",
       "with `[pooling]` only: the recording (or animal) these times come from"),
    _K("targets.trace", "kind", "string", "", "required", "`\"trace\"`"),
    _K("targets.trace", "path", "string", "", "required",
       "the recording, relative to the spec file's folder"),
    _K("targets.trace", "format", "string", "", "required", "`\"csv\"` or `\"ddf\"`"),
    _K("targets.trace", "time_column", "string", "", "required for csv",
       "csv only: the time column"),
    _K("targets.trace", "signal_column", "string", "", "required for csv",
       "csv only: the signal column"),
    _K("targets.trace", "stimulus_column", "string", "", "optional",
       "csv only: the stimulus-marker column (zero except at the stimulus; its first rising "
       "edge is the stimulus)"),
    _K("targets.trace", "channel", "string", "", "the one force (or calcium) channel",
       "ddf only: the analog input, e.g. `\"AI1\"`"),
    _K("targets.trace", "time_unit", "string", "", "required for csv",
       "csv only: `\"ms\"` or `\"s\"` (a ddf's clock is its Sample Frequency header)"),
    _K("targets.trace", "signal", "string", "", "required", "`\"force\"` or `\"calcium\"`"),
    _K("targets.trace", "stimulus_time", "float", "ms", "the marker's",
       "the stimulus time on the record's clock; overrides the marker, required without one"),
    _K("targets.trace", "stimuli", "array of floats", "ms", "the file's stimuli",
       "a pulse train: stimulus times after the first (which is time zero), starting with 0 and "
       "strictly increasing; overrides the file's markers (`[0]`: fit one twitch)"),
    _K("targets.trace", "window", "array of 2 floats", "ms", "the whole record",
       "`[start, end]` after the stimulus, start < end; a window past the record is clipped to "
       "it (with a warning); without it pre-stimulus samples are fitted too"),
    _K("targets.trace", "read_window", "array of 2 floats", "ms", "every row",
       "`[start, end]` after the file's first stimulus, start < 0 < end, holding `window`: only "
       "these rows are read (in bounded memory, for long records) and the baseline is the mean "
       "of those before the stimulus; needs the stimulus marker"),
    _K("targets.trace", "downsample", "integer >= 1", "", "1",
       "average blocks of this many samples before fitting"),
    _K("targets.trace", "noise_sd", "float > 0", "signal unit", "optional",
       "the noise sd (of the innovations for AR noise); omit to fit it (then declare "
       "`[parameters.noise_sd]`)"),
    _K("targets.trace", "signal_unit", "string", "", "from the column name",
       "csv only: the signal's unit (FORCE_UNITS or CALCIUM_UNITS); by default the `(unit)` or "
       "`[unit]` suffix of signal_column, else unspecified; both given must agree"),
    _K("targets.trace", "noise", "string", "", "\"auto\"",
       "`\"white\"`, `\"ar1\"`, `\"ar\"` or `\"auto\"` (white, AR(1) or AR(p), chosen from the "
       "pre-stimulus segment)"),
    _K("targets.trace", "noise_order", "integer 1..40", "", "by AIC",
       "with noise `\"ar\"` or `\"auto\"`: the AR(p) order"),
    _K("targets.trace", "normalise", "string", "", "optional",
       "force only: `\"stress\"` fits force / cross-sectional area in kPa (1 mN/mm^2); the area "
       "is a ddf header's Reference Area or, for csv, reference_area_mm2; noise_sd, baseline and "
       "amplitude are then in kPa too"),
    _K("targets.trace", "reference_area_mm2", "float > 0", "mm^2", "required with normalise (csv)",
       "csv only: the cross-sectional area"),
    _K("targets.trace", "temperature_c", "float", "degrees C", "required with [temperature]",
       "with `[temperature]` only: the temperature of this recording"),
    _K("targets.trace", "recording", "string", "", "required with [pooling]",
       "with `[pooling]` only: the recording's (or animal's) id, letters, digits and _"),
    _K("parameters.NAME", "value", "float", "the parameter's", "required",
       "initial value, or the fixed value with vary = false"),
    _K("parameters.NAME", "min", "float", "the parameter's", "required when varied",
       "lower bound; > 0 for rates, p0, amplitude, scale, noise_sd; >= 0 for heterogeneity"),
    _K("parameters.NAME", "max", "float", "the parameter's", "required when varied",
       "upper bound, > min"),
    _K("parameters.NAME", "vary", "boolean", "", "true", "fit it (true) or hold it at value"),
    _K("parameters.NAME", "prior", "inline table", "",
       "uniform over [min, max], with a warning (summary: prior_defaulted); for heterogeneity "
       "half-normal of scale 0.15 on [min, max]",
       "e.g. `{ dist = \"lognormal\", median = 0.16, sigma = 0.5 }`; see "
       "twitchfit.inputs.priors"),
    _K("parameters.NAME", "per", "string", "", "shared by every target",
       "`\"target\"`, `\"temperature\"` (with `[temperature]`) or `\"recording\"` (with "
       "`[pooling]`): one copy per target, temperature or recording, named `NAME_target0`, "
       "`NAME_5c` (`4p5c` for 4.5 degrees C) or `NAME_<recording>`, each with this table's value, "
       "bounds and prior; varied parameters only, not a rate of `[temperature]` or `[pooling]`"),
    _K("constraints", "order", "array of strings", "", "optional",
       "rate names, fastest first: e.g. `{order}` means {inequality}; varied rates only, no "
       "repeats; without it every mode has six permutation copies (the fit warns)"),
    _K("mechanics", "stiffness", "float > 0", "force per length", "required",
       "series stiffness k"),
    _K("mechanics", "dforce_dcalcium", "float > 0", "force per calcium unit", "required", "dF/dC"),
    _K("temperature", "reference_c", "float", "degrees C", "required",
       "T_ref: the rates declared in `[parameters]` are those at T_ref"),
    _K("temperature", "form", "string", "", "\"q10\"",
       "`\"q10\"`: k(T) = k(T_ref) Q10^((T - T_ref)/10), coefficients `q10_RATE` "
       "(dimensionless); `\"arrhenius\"`: k(T) = k(T_ref) exp(-E_a/R (1/T - 1/T_ref)), "
       "coefficients `activation_energy_RATE` (kJ/mol)"),
    _K("temperature", "rates", "array of strings", "", "every varied rate (unit 1/ms)",
       "the rates that depend on temperature; the others are the same at every temperature"),
    _K("temperature", "shared", "boolean", "", "false",
       "one coefficient (`q10` or `activation_energy`) for every rate: the twitch then keeps its "
       "shape (t_half/t_c) at every temperature"),
    _K("pooling", "mode", "string", "", "required",
       "`\"partial\"`: log k_r ~ Normal(log k, spread_k), spread_k fitted; `\"none\"`: "
       "independent rates per recording; `\"complete\"`: one set of rates for all"),
    _K("pooling", "parameterisation", "string", "", "\"centred\"",
       "partial only: `\"centred\"` samples each recording's k_r; `\"non_centred\"` "
       "standard-normal offsets z_r, log k_r = log k + spread_k z_r (the same model; centred "
       "mixes where each recording pins its rates, README \"Pooling recordings\")"),
    _K("pooling", "rates", "array of strings", "", "every varied rate (unit 1/ms)",
       "the rates that differ between recordings; the others are shared"),
    _K("pooling", "spread_prior_sd", "float > 0", "log units", "0.3",
       "partial only: scale of the half-normal prior on each spread (sd of log k between "
       "recordings)"),
    _K("least_squares", "method", "string", "", "",
       "an lmfit method (LEAST_SQUARES_METHODS in twitchfit.inputs.spec)"),
    _K("least_squares", "n_starts", "integer >= 1", "", "", "seeded multi-start inside the bounds"),
    _K("least_squares", "seed", "integer >= 0", "", "", "seed of the starts"),
    _K("mcmc", "nwalkers", "integer", "", "", "even and >= 2 x the number of varied parameters"),
    _K("mcmc", "max_steps", "integer >= 1", "", "", "the most steps sampled"),
    _K("mcmc", "seed", "integer >= 0", "", "", "seed of the sampler"),
    _K("mcmc", "min_tau_multiple", "float > 0", "", "",
       "converged: the chain is longer than this many autocorrelation times ..."),
    _K("mcmc", "tau_rtol", "float > 0", "", "", "... and tau changed by less than this fraction"),
    _K("mcmc", "check_every", "integer >= 1", "", "",
       "steps between convergence checks, <= max_steps"),
    _K("mcmc", "progress", "boolean", "", "", "show a progress bar"),
    _K("mcmc", "moves", "string", "", "",
       "emcee's moves: `\"stretch\"` (the affine-invariant stretch move) or `\"de_snooker\"` "
       "(differential evolution 0.8 and its snooker variant 0.2)"),
)

#: The sections in the reference's order, with their headings.
SECTIONS = {
    "": "Top level", "condition": "[condition]", "targets.features": "[[targets]] features",
    "targets.trace": "[[targets]] trace", "parameters.NAME": "[parameters.NAME]",
    "constraints": "[constraints]", "mechanics": "[mechanics]", "temperature": "[temperature]",
    "pooling": "[pooling]",
    "least_squares": "[least_squares]", "mcmc": "[mcmc]",
}


def section_keys(section: str) -> tuple[str, ...]:
    """The keys of one section, in the table's order (what the reader accepts there)."""
    keys = tuple(entry.key for entry in SPEC_KEYS if entry.section == section)
    if not keys:
        raise KeyError(section)
    return keys
