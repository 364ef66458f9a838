"""Write four synthetic twitch recordings of one frog anterior tibialis, for the pooled fits.

Each recording's rates k1, k2, k3 are drawn from a known log-normal population around the paper's
frog anterior tibialis rates at about 10 degrees C (Neidhard-Doll et al. 2004;
``twitchfit.PAPER_PARAMETERS``): ``log k_r = log k_paper + SPREAD * z_r`` with ``z_r`` standard
normal, SPREAD = 0.15 (log units), drawn with seed POPULATION_SEED (draws breaking k1 >= k2 >= k3
are redrawn; none were). k1_star, k2_star and p0 are the paper's, so every recording has the same
amplitude; the force is scaled so that the noiseless peak of the paper's twitch is 1.0. Each is
sampled at 500 Hz from 20 ms before the stimulus to 300 ms after it, with white Gaussian noise of
SD 0.01 drawn with its own seed (NOISE_SEEDS). Onset delay and baseline are 0.

The recordings' true rates (1/ms, rounded here; :func:`recording_rates` gives them exactly):

=========== ======= ======= =======
recording   k1      k2      k3
=========== ======= ======= =======
twitch_1    0.2064  0.0445  0.0188
twitch_2    0.1426  0.0639  0.0219
twitch_3    0.1504  0.0672  0.0156
twitch_4    0.1651  0.0891  0.0220
=========== ======= ======= =======

Run from the repository root::

    python data/make_synthetic_recordings.py                   # rewrites the files in data/
    python data/make_synthetic_recordings.py --output-dir DIR  # writes into DIR instead

It writes ``synthetic_frog_tibialis_twitch_<n>.csv`` (n = 1..4; columns ``time_ms``, ``force``,
``stimulus``), fitted by ``fits/frog_tibialis_pooled.toml`` and ``validation/pooling_*.toml``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS
from twitchfit.model.synthetic import synthetic_twitch

#: The pooled rates (the twitch's shape depends on these alone).
POOLED_RATES = ("k1", "k2", "k3")
#: SD of log k between recordings.
SPREAD = 0.15
POPULATION_SEED = 20261215
NOISE_SEEDS = (20261301, 20261302, 20261303, 20261304)
RECORDINGS = tuple(f"twitch_{n}" for n in range(1, len(NOISE_SEEDS) + 1))
SAMPLE_RATE_HZ = 500.0
PRE_STIMULUS_MS = 20.0
DURATION_MS = 300.0
NOISE_SD = 0.01


def population_offsets() -> np.ndarray:
    """The standard-normal offsets z, shape (recordings, rates), in the order of
    :data:`RECORDINGS` and :data:`POOLED_RATES`."""
    rng = np.random.default_rng(POPULATION_SEED)
    paper = np.array([getattr(PAPER_PARAMETERS, rate) for rate in POOLED_RATES])
    rows = []
    while len(rows) < len(RECORDINGS):
        z = rng.standard_normal(len(POOLED_RATES))
        rates = paper * np.exp(SPREAD * z)
        if np.all(np.diff(rates) <= 0.0):  # k1 >= k2 >= k3
            rows.append(z)
    return np.array(rows)


def recording_rates() -> dict[str, dict[str, float]]:
    """Each recording's true rates, 1/ms: ``{recording: {rate: value}}``."""
    paper = np.array([getattr(PAPER_PARAMETERS, rate) for rate in POOLED_RATES])
    return {recording: dict(zip(POOLED_RATES, (paper * np.exp(SPREAD * z)).tolist()))
            for recording, z in zip(RECORDINGS, population_offsets())}


def make_recording(recording: str):
    """One recording as a DataFrame (see the module docstring)."""
    peak = float(twitch_features(**PAPER_PARAMETERS.as_dict()).f_peak)
    parameters = {**PAPER_PARAMETERS.as_dict(), **recording_rates()[recording]}
    seed = NOISE_SEEDS[RECORDINGS.index(recording)]
    return synthetic_twitch(parameters, sample_rate_hz=SAMPLE_RATE_HZ, duration_ms=DURATION_MS,
                            pre_stimulus_ms=PRE_STIMULUS_MS, onset_ms=0.0, scale=1.0 / peak,
                            baseline=0.0, noise_sd=NOISE_SD, seed=seed)


def write_all(output_dir) -> list[Path]:
    """Write the four CSVs into ``output_dir``; return their paths."""
    output_dir = Path(output_dir)
    return [write_trace_csv(make_recording(recording),
                            output_dir / f"synthetic_frog_tibialis_{recording}.csv")
            for recording in RECORDINGS]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=Path(__file__).resolve().parent, type=Path,
                        help="folder to write into (default: this script's folder)")
    arguments = parser.parse_args(argv)
    for path in write_all(arguments.output_dir):
        print(f"wrote {path}")
    for recording, rates in recording_rates().items():
        print(recording, " ".join(f"{name} {value:.4f}" for name, value in rates.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
