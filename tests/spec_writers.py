"""Small fit specs written by tests (one place for the TOML text the test modules share)."""
from __future__ import annotations

from pathlib import Path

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

[parameters.k1_star]
value = 0.29
vary = false

[parameters.k2_star]
value = 0.0572
vary = false

[parameters.p0]
value = 1.0
vary = false

[constraints]
order = ["k1", "k2", "k3"]
'''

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
    """Write ``folder/name.toml``: a features target, k1, k2, k3 varied (log-normal priors on k1 and k2
    at the paper's values, log-uniform on k3), order k1 >= k2 >= k3, 16 walkers."""
    text = FEATURES_SPEC.format(name=name, extra=extra, t_c=t_c, t_c_sd=t_c_sd, t_half=t_half,
                                t_half_sd=t_half_sd)
    text += STAGES.format(n_starts=n_starts, max_steps=max_steps, check_every=check_every)
    path = Path(folder) / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path
