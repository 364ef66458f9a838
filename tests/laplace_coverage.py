"""Laplace-interval hits of a least-squares fit of a trace, for the noise models' coverage tests."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec

TRACE_SPEC = Path(__file__).resolve().parents[1] / "fits" / "frog_tibialis_10C_trace.toml"
#: The parameters whose intervals are checked, in the order of the returned hits.
NAMES = ("k1", "k2", "k3", "amplitude")


def laplace_hits(folder: Path, csv: Path, model: str, window_ms: float, truth) -> np.ndarray:
    """Whether each 90 % Laplace interval of a least-squares fit covers the truth.

    The shipped trace spec (n_starts 2) on ``csv`` with ``noise = model`` and window
    ``[0, window_ms]``; intervals are the estimate +- 1.645 standard errors in log k1, log k2,
    log k3, log amplitude.

    Parameters
    ----------
    folder : Path
        Where the spec is written (next to ``csv``).
    csv : Path
    model : str
        The spec's ``noise``.
    window_ms : float, ms
    truth : array_like, shape (4,)
        log k1, log k2, log k3 (1/ms), log amplitude.

    Returns
    -------
    ndarray of bool, shape (4,)
    """
    template = TRACE_SPEC.read_text(encoding="utf-8").replace("n_starts = 8", "n_starts = 2")
    text = re.sub(r'^path = ".*"$', f'path = "{csv.name}"\nnoise = "{model}"', template,
                  flags=re.MULTILINE).replace("window = [0.0, 400.0]",
                                              f"window = [0.0, {float(window_ms)!r}]")
    spec = folder / f"spec_{csv.stem}_{model}.toml"
    spec.write_text(text, encoding="utf-8")
    problem = build_problem(load_spec(spec)).problem
    fit = fit_least_squares(problem, n_starts=2, seed=1)
    index = [list(fit.names).index(name) for name in NAMES]
    z = (np.log(fit.values[index]) - np.asarray(truth)) / (fit.stderr[index] / fit.values[index])
    return np.abs(z) < 1.645
