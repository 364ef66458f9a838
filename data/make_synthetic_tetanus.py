"""Write the synthetic tetanus shipped in this folder: the cooperative model through a twitch and
a 100 Hz train.

The force is the cooperative model's (``model = "cooperative"``: the paper's calcium stages with
Hill activation, ``twitchfit.model.cooperative``) response to the usual protocol of a twitch and a
tetanus: one stimulus at 0 and, from 100 ms, 15 stimuli at 100 Hz (100 to 240 ms), with k1 = 0.3,
k2 = 0.1, k3 = 0.05 1/ms, c50 = 1.0 ms, n_hill = 3, sampled at 1 kHz from 50 ms before the first
stimulus to 400 ms after it. The twitch is there because a fused tetanus alone hardly tells the
release rate k1 from the Hill coefficient and the removal rate k2 (its posterior is a long curved
ridge that reaches k1 = k2, on which no sampler converges in minutes: README, "Nonlinear models
and pulse trains (tetanus)", and ``validation/tetanus_mixing.py``); the twitch's shape pins the
calcium rates and the train the saturation. It is scaled so that its noiseless peak is 1.0 (the
amplitude below), and stationary AR(1) noise of lag-1 coefficient 0.8 per sample and marginal sd
0.01 (1 % of the peak; innovation sd 0.006) is added, drawn with seed 20261215: residuals correlated
over a few ms, as in a lever-system recording. The stimulus column marks every stimulus, so the fit
reads the train from the file.

Run from the repository root::

    python data/make_synthetic_tetanus.py                   # rewrites the file in data/
    python data/make_synthetic_tetanus.py --output-dir DIR  # writes into DIR instead

It writes ``synthetic_tetanus_cooperative.csv`` (columns ``time_ms``, ``force``, ``stimulus``).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.registry import get_model
from twitchfit.model.trains import regular_train

NAME = "synthetic_tetanus_cooperative"
SEED = 20261215
SAMPLE_RATE_HZ = 1000.0
PRE_STIMULUS_MS = 50.0
DURATION_MS = 400.0
FREQUENCY_HZ = 100.0
TRAIN_MS = 150.0
#: When the train starts, ms after the twitch's stimulus (the twitch has relaxed by then).
TRAIN_START_MS = 100.0
#: The cooperative model's parameters (amplitude set so that the noiseless peak is 1.0).
PARAMETERS = {"k1": 0.3, "k2": 0.1, "k3": 0.05, "c50": 1.0, "n_hill": 3.0}
AR1_COEFFICIENT = 0.8
NOISE_SD = 0.01
INNOVATION_SD = NOISE_SD * math.sqrt(1.0 - AR1_COEFFICIENT ** 2)


def stimuli(twitch: bool = True) -> np.ndarray:
    """The stimulus times after the first, ms: the twitch's, then the train's (``twitch=False``:
    the train alone from 0 ms, the record shipped before, for ``validation/tetanus_mixing.py``)."""
    if not twitch:
        return regular_train(FREQUENCY_HZ, TRAIN_MS)
    return np.concatenate([[0.0], TRAIN_START_MS + regular_train(FREQUENCY_HZ, TRAIN_MS)])


def noiseless(time_ms, twitch: bool = True) -> np.ndarray:
    """The cooperative model's force per unit amplitude at ``time_ms`` after the first stimulus."""
    model = get_model("cooperative")
    values = {name: np.array([value]) for name, value in PARAMETERS.items()}
    return model.train_matrix(np.asarray(time_ms, dtype=float), values, np.zeros(1),
                              stimuli(twitch))[0]


def amplitude(twitch: bool = True) -> float:
    """The amplitude that makes the noiseless peak 1.0 (1/ms^2)."""
    dense = np.arange(0.0, DURATION_MS, 0.01)
    return 1.0 / float(np.max(noiseless(dense, twitch)))


def make_trace(twitch: bool = True) -> pd.DataFrame:
    """The synthetic tetanus as a DataFrame (see the module docstring; ``twitch`` as for
    :func:`stimuli`)."""
    from scipy.signal import lfilter

    interval = 1000.0 / SAMPLE_RATE_HZ
    before = int(round(PRE_STIMULUS_MS / interval))
    after = int(round(DURATION_MS / interval))
    time = (np.arange(before + after + 1) - before) * interval
    force = amplitude(twitch) * noiseless(time, twitch)
    rng = np.random.default_rng(SEED)
    innovations = INNOVATION_SD * rng.standard_normal(time.size)
    innovations[0] = NOISE_SD * rng.standard_normal()
    noise = lfilter([1.0], [1.0, -AR1_COEFFICIENT], innovations)
    marker = np.zeros(time.size, dtype=int)
    marker[np.searchsorted(time, stimuli(twitch) - 1e-9)] = 1
    return pd.DataFrame({"time_ms": time + PRE_STIMULUS_MS, "force": force + noise,
                         "stimulus": marker})


def write_all(output_dir) -> list[Path]:
    """Write the CSV into ``output_dir``; return its path."""
    return [write_trace_csv(make_trace(), Path(output_dir) / f"{NAME}.csv")]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=Path(__file__).resolve().parent,
                        help="folder to write into (default: this data folder)")
    args = parser.parse_args(argv)
    for path in write_all(args.output_dir):
        print(f"wrote {path}")
    print(f"amplitude {amplitude():.9g} 1/ms^2 (noiseless peak 1.0)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
