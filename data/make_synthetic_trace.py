"""Write the synthetic frog anterior tibialis twitch shipped in this folder.

The trace is the model twitch with the paper's parameters (Neidhard-Doll et al. 2004, frog anterior
tibialis at about 10 degrees C; ``twitchfit.PAPER_PARAMETERS``), sampled at 1 kHz from 20 ms before
the stimulus to 400 ms after it. The force is scaled so that the noiseless peak is 1.0, and Gaussian
noise of SD 0.01 (1 % of the peak) is added, drawn with seed 20040101. Onset delay and baseline
are 0.

Run from the repository root::

    python data/make_synthetic_trace.py                   # rewrites the files in data/
    python data/make_synthetic_trace.py --output-dir DIR  # writes into DIR instead

It writes ``synthetic_frog_tibialis_10C.csv`` (columns ``time_ms``, ``force``, ``stimulus``) and the
same trace as an Aurora DMC text file, ``synthetic_frog_tibialis_10C.ddf`` (force channel AI1 in mN,
so a peak of 1 mN, calibration 1 mN/V with offset 0 V, volts to 6 decimals).

It also writes ``synthetic_frog_tibialis_10C_ar1.csv``: the same twitch as an instrument with
correlated noise records it, sampled at 2 kHz from 50 ms before the stimulus to 400 ms after it,
with stationary AR(1) noise of lag-1 coefficient 0.9 per sample and SD 0.01 (innovation SD
0.01 * sqrt(1 - 0.81) = 0.004359), drawn with seed 20040102. Its residuals are correlated over about
5 ms (0.9^10 = 0.35 at 5 ms), as in a lever-system recording.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from twitchfit.inputs.traces import write_ddf, write_trace_csv
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS
from twitchfit.model.synthetic import synthetic_twitch

NAME = "synthetic_frog_tibialis_10C"
SEED = 20040101
SAMPLE_RATE_HZ = 1000.0
PRE_STIMULUS_MS = 20.0
DURATION_MS = 400.0
NOISE_SD = 0.01

AR1_NAME = "synthetic_frog_tibialis_10C_ar1"
AR1_SEED = 20040102
AR1_SAMPLE_RATE_HZ = 2000.0
AR1_PRE_STIMULUS_MS = 50.0
AR1_COEFFICIENT = 0.9
AR1_INNOVATION_SD = NOISE_SD * math.sqrt(1.0 - AR1_COEFFICIENT ** 2)


def make_trace():
    """The synthetic trace as a DataFrame (see the module docstring)."""
    peak = float(twitch_features(**PAPER_PARAMETERS.as_dict()).f_peak)
    return synthetic_twitch(PAPER_PARAMETERS, sample_rate_hz=SAMPLE_RATE_HZ,
                            duration_ms=DURATION_MS, pre_stimulus_ms=PRE_STIMULUS_MS, onset_ms=0.0,
                            scale=1.0 / peak, baseline=0.0, noise_sd=NOISE_SD, seed=SEED)


def make_ar1_trace():
    """The synthetic trace with AR(1) noise as a DataFrame (see the module docstring)."""
    peak = float(twitch_features(**PAPER_PARAMETERS.as_dict()).f_peak)
    return synthetic_twitch(PAPER_PARAMETERS, sample_rate_hz=AR1_SAMPLE_RATE_HZ,
                            duration_ms=DURATION_MS, pre_stimulus_ms=AR1_PRE_STIMULUS_MS,
                            onset_ms=0.0, scale=1.0 / peak, baseline=0.0,
                            noise_sd=AR1_INNOVATION_SD, seed=AR1_SEED,
                            noise_ar1=AR1_COEFFICIENT)


def write_all(output_dir) -> list[Path]:
    """Write the CSVs and the .ddf into ``output_dir``; return their paths."""
    output_dir = Path(output_dir)
    frame = make_trace()
    csv_path = write_trace_csv(frame, output_dir / f"{NAME}.csv")
    ddf_path = write_ddf(output_dir / f"{NAME}.ddf", frame["force"], frame["stimulus"],
                         sample_rate_hz=SAMPLE_RATE_HZ, units="mN", scale=1.0, offset=0.0,
                         comments="Synthetic twitch written by twitchfit "
                                  f"(data/make_synthetic_trace.py); paper parameters, noise SD "
                                  f"{NOISE_SD} mN, seed {SEED}.")
    ar1_path = write_trace_csv(make_ar1_trace(), output_dir / f"{AR1_NAME}.csv")
    return [csv_path, ddf_path, ar1_path]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=Path(__file__).resolve().parent, type=Path,
                        help="folder to write into (default: this script's folder)")
    arguments = parser.parse_args(argv)
    for path in write_all(arguments.output_dir):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
