"""Small fit specs written by tests (one place for the TOML text the test modules share)."""
from __future__ import annotations

from pathlib import Path

#: The order constraint of every small spec.
ORDER = '''
[constraints]
order = ["k1", "k2", "k3"]
'''

#: The shape rates of every small spec: k1, k2 and k3 varied (log-normal priors on k1 and k2 at the
#: paper's values, log-uniform on k3).
RATES = '''
[parameters.k1]
value = 0.1578
min = 0.001
max = 10.0
prior = {{ dist = "lognormal", median = 0.1578, sigma = 0.5 }}

[parameters.k2]
value = 0.0628
min = 0.001
max = 10.0
prior = {{ dist = "lognormal", median = 0.0628, sigma = 0.5 }}

[parameters.k3]
value = 0.0172
min = 0.0001
max = 10.0
prior = {{ dist = "loguniform", lower = 0.0001, upper = 10.0 }}
'''

FEATURES_SPEC = '''name = "{name}"
title = "{name}"
model = "biomimetic"
{extra}
[[targets]]
kind = "features"
t_c = {t_c}
t_c_sd = {t_c_sd}
t_half = {t_half}
t_half_sd = {t_half_sd}
''' + RATES + '''
[parameters.k1_star]
value = 0.29
vary = false

[parameters.k2_star]
value = 0.0572
vary = false

[parameters.p0]
value = 1.0
vary = false
''' + ORDER

#: The [least_squares] and [mcmc] sections of small test specs: 16 walkers.
STAGES = '''
[least_squares]
n_starts = {n_starts}
seed = 1

[mcmc]
nwalkers = 16
max_steps = {max_steps}
seed = 1234
check_every = {check_every}
progress = false
'''


def features_spec(folder: Path, name: str, t_c, t_c_sd, t_half, t_half_sd, *, max_steps=2000,
                  check_every=500, n_starts=4, extra="") -> Path:
    """Write ``folder/name.toml``: a features target, k1, k2, k3 varied (log-normal priors on k1 and
    k2 at the paper's values, log-uniform on k3), order k1 >= k2 >= k3, 16 walkers."""
    text = FEATURES_SPEC.format(name=name, extra=extra, t_c=t_c, t_c_sd=t_c_sd, t_half=t_half,
                                t_half_sd=t_half_sd)
    return _write_spec(folder, name, text, n_starts=n_starts, max_steps=max_steps,
                       check_every=check_every)


def _write_spec(folder: Path, name: str, text: str, **stages) -> Path:
    """Write ``text`` and the :data:`STAGES` sections as ``folder/name.toml``; return the path."""
    path = Path(folder) / f"{name}.toml"
    path.write_text(text + STAGES.format(**stages), encoding="utf-8")
    return path


TRACE_SPEC = '''name = "{name}"
title = "{name}"
model = "biomimetic"

[[targets]]
kind = "trace"
{target}''' + RATES + '''
[parameters.amplitude]
value = 0.02
min = 0.0001
max = 10.0

[parameters.noise_sd]
value = 0.02
min = 0.0001
max = 1.0
''' + ORDER

#: The target keys of the shipped CSV trace (data/synthetic_frog_tibialis_10C.csv) and .ddf export.
CSV_TARGET = {"format": "csv", "time_column": "time_ms", "signal_column": "force",
              "stimulus_column": "stimulus", "time_unit": "ms", "signal": "force"}
DDF_TARGET = {"format": "ddf", "signal": "force"}


def _toml_value(value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    return repr(value)


def trace_spec(folder: Path, name: str, path, target=None, *, base=None, max_steps=2000,
               check_every=500, n_starts=2) -> Path:
    """Write ``folder/name.toml``: one trace target at ``path``, the rates of :data:`RATES`,
    amplitude and noise_sd varied (uniform priors), order k1 >= k2 >= k3, 16 walkers.

    The target's keys are ``base`` (default :data:`CSV_TARGET`) updated with ``target``; a value
    None in ``target`` drops that key.
    """
    keys = {"path": str(path), **(CSV_TARGET if base is None else base), **(target or {})}
    keys = {key: value for key, value in keys.items() if value is not None}
    lines = "".join(f"{key} = {_toml_value(value)}\n" for key, value in keys.items())
    return _write_spec(folder, name, TRACE_SPEC.format(name=name, target=lines), n_starts=n_starts,
                       max_steps=max_steps, check_every=check_every)
