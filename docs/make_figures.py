"""Draw the README's explanatory figures into this folder (a script, not a test).

Usage (from the repository root)::

    python docs/make_figures.py            # all figures
    python docs/make_figures.py latency    # one of: latency, family, noise, status, tetanus, fits

- ``latency.png``: Table 1 on the linear cascade's reachable cone, each unreachable row with the
  latency it would need (the shift of its t_c), and those latencies against the 2-4 ms measured for
  real twitches.
- ``model_family.png`` (``family``): each model's normalised twitch (linear and nonlinear) at the
  same t_c, and the t_half / t_c ratios each model reaches against those of Table 1.
- ``noise_models.png``: the two shipped synthetic traces (white and AR(1) noise): the pre-stimulus
  autocorrelation behind ``noise = "auto"``, the residual autocorrelation of the AR(1) trace under
  each noise model, and the posterior 90 % intervals of the two fits.
- ``status_check.png``: a fit whose prior fights its data ends ``check``: the target against its
  prior and posterior predictive distributions.

- ``tetanus.png``: the shipped synthetic tetanus (the cooperative model through a twitch and 15
  stimuli at 100 Hz) with the model's response, and the force-frequency curves of the cooperative
  model and the linear cascade.

- ``fit_times_only.png``, ``fit_trace.png`` and ``corner_trace.png`` (``fits``): the figures a fit
  writes, for a times-only fit (cat soleus) and the shipped synthetic trace.

The noise, status and fit figures run full fits (about two minutes in all).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LATENCY_MEASURED_MS = (2.0, 4.0)  # electromechanical latency of real twitches (issue 10)


def latency_figure():
    """Table 1 rows, the reachable cone and the latency each unreachable row needs."""
    from matplotlib.figure import Figure

    from twitchfit.inputs.literature import load_literature
    from twitchfit.model.feasibility import MINIMUM_RATIO
    from twitchfit.plots import draw_feasibility_map, literature_row_label

    table = load_literature()
    figure = Figure(figsize=(19.0, 6.4))
    left = figure.add_axes([0.04, 0.09, 0.29, 0.85])  # its legend takes the space to its right
    right = figure.add_axes([0.76, 0.09, 0.23, 0.85])
    draw_feasibility_map(left, table)
    for _, row in table[~table["feasible"]].iterrows():
        shifted = row["t_half_ms"] / MINIMUM_RATIO
        left.annotate("", (shifted, row["t_half_ms"]), (row["t_c_ms"], row["t_half_ms"]),
                      arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 0.8})
    left.set_title("Latency d moves a row left: the cascade need only reach (t_c - d, t_1/2)")
    rows = table[~table["feasible"]].sort_values("latency_needed_ms")
    positions = np.arange(len(rows))
    fraction = rows["latency_needed_ms"] / rows["t_c_ms"]
    # The README's classes: plausible up to 5 ms, 7-10 ms possible, implausible beyond 10 ms or
    # beyond a third of t_c.
    colours = ["tab:red" if d > 10.0 or f > 1 / 3 else
               ("tab:green" if d <= LATENCY_MEASURED_MS[1] + 1 else "tab:orange")
               for d, f in zip(rows["latency_needed_ms"], fraction)]
    right.barh(positions, rows["latency_needed_ms"], color=colours, label="needed")
    within = rows["latency_needed_2sd_ms"].fillna(rows["latency_needed_ms"])
    right.plot(within, positions, "k|", ms=10, label="needed within 2 reported spreads")
    right.axvspan(*LATENCY_MEASURED_MS, color="0.85", zorder=0,
                  label="measured in real twitches, 2-4 ms")
    right.set_yticks(positions, [literature_row_label(row) for _, row in rows.iterrows()],
                     fontsize=6.5)
    right.set_xscale("symlog", linthresh=1.0)
    right.set_xlabel("latency needed to be reachable (ms)")
    right.set_title("Unreachable rows: green plausible, orange 7-10 ms, red > 10 ms or > t_c/3",
                    fontsize=9)
    right.legend(fontsize=7, loc="lower right")
    return figure


def _spec_copy(name: str, directory: Path, **replace) -> Path:
    """A copy of fits/<name>.toml in ``directory`` with some lines replaced (paths kept valid)."""
    text = (ROOT / "fits" / f"{name}.toml").read_text(encoding="utf-8")
    text = text.replace('path = "../data/', f'path = "{(ROOT / "data").as_posix()}/')
    for old, new in replace.items():
        if old not in text:
            raise SystemExit(f"make_figures: {name}.toml has no line {old!r}")
        text = text.replace(old, new)
    path = directory / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _fit(path: Path):
    from twitchfit.fit.pipeline import run_fit
    from twitchfit.inputs.spec import load_spec

    return run_fit(load_spec(path), progress=False)


def _interval(result, name: str) -> tuple[float, float, float]:
    posterior = result.posterior
    values = (posterior.derived[name] if name in posterior.derived
              else posterior.samples[..., list(posterior.names).index(name)])
    low, median, high = np.quantile(np.ravel(values), [0.05, 0.5, 0.95])
    return float(low), float(median), float(high)


def noise_figure():
    """Pre-stimulus and residual autocorrelations, and the intervals of white and AR(1) fits."""
    from matplotlib.figure import Figure

    from twitchfit.fit.noise import AUTO_THRESHOLD_SE, autocorrelation, pre_stimulus_segment
    from twitchfit.model.parameters import PAPER_PARAMETERS

    with tempfile.TemporaryDirectory() as folder:
        white_trace = _fit(ROOT / "fits" / "frog_tibialis_10C_trace.toml")
        correlated = _spec_copy("frog_tibialis_10C_trace_ar1", Path(folder),
                                **{'noise = "auto"': 'noise = "ar1"'})
        forced_white = Path(folder) / "forced_white.toml"
        forced_white.write_text(correlated.read_text(encoding="utf-8").replace(
            'noise = "ar1"', 'noise = "white"'), encoding="utf-8")
        ar1 = _fit(correlated)
        white = _fit(forced_white)

    figure = Figure(figsize=(14.0, 4.2))
    axes = figure.subplots(1, 3)
    lags = 20
    for result, colour, label in ((white_trace, "tab:blue", "white-noise trace (1 kHz)"),
                                  (ar1, "tab:orange", "AR(1) trace (2 kHz)")):
        segment = pre_stimulus_segment(result.prepared.prepared_traces[0])
        k = np.arange(1, lags + 1)
        axes[0].plot(k, autocorrelation(segment, lags), "o-", ms=3, color=colour,
                     label=f"{label}, {segment.size} samples")
        threshold = AUTO_THRESHOLD_SE / np.sqrt(segment.size)
        axes[0].axhline(threshold, color=colour, lw=0.7, ls="--")
        axes[0].axhline(-threshold, color=colour, lw=0.7, ls="--")
    axes[0].set_title("pre-stimulus autocorrelation; dashed: auto's +-2.5/sqrt(n) at lag 1",
                      fontsize=9)
    axes[0].set_xlabel("lag (samples)")
    axes[0].set_ylabel("autocorrelation")
    axes[0].legend(fontsize=7)

    k = np.arange(1, 41)
    for result, colour, label in ((white, "tab:blue", "noise = white: data - model"),
                                  (ar1, "tab:orange", "noise = ar1: whitened residuals")):
        theta = np.asarray(result.least_squares.values, dtype=float)[None, :]
        residuals = result.prepared.problem.trace_residuals(theta, whitened=True)
        values = next(iter(residuals.values()))[0]
        axes[1].bar(k + (0.2 if colour == "tab:orange" else -0.2),
                    autocorrelation(values, k.size), width=0.4, color=colour, label=label)
        band = 2.0 / np.sqrt(values.size)
    axes[1].axhspan(-band, band, color="0.85", zorder=0, label="white noise +-2/sqrt(n)")
    axes[1].set_title("AR(1) trace: residuals the likelihood calls independent", fontsize=9)
    axes[1].set_xlabel("lag (samples)")
    axes[1].legend(fontsize=7)

    truths = {"k3": PAPER_PARAMETERS.k3, "t_c": 36.2, "t_half": 58.4}
    from twitchfit.model.features import twitch_features

    exact = twitch_features(**PAPER_PARAMETERS.as_dict())
    truths["t_c"], truths["t_half"] = float(exact.t_c), float(exact.t_half)
    for row, name in enumerate(truths):
        for offset, result, colour, label in ((-0.12, white, "tab:blue", "noise = white"),
                                              (0.12, ar1, "tab:orange", "noise = ar1")):
            low, median, high = _interval(result, name)
            scale = truths[name]
            axes[2].plot([low / scale, high / scale], [row + offset] * 2, color=colour, lw=3,
                         label=label if row == 0 else None)
            axes[2].plot([median / scale], [row + offset], "k|", ms=8)
            axes[2].annotate(f"{(high - low) / scale * 100:.1f} %", (high / scale, row + offset),
                             xytext=(4, -3), textcoords="offset points", fontsize=7)
    axes[2].axvline(1.0, color="black", lw=0.8, ls=":")
    axes[2].set_yticks(range(len(truths)), list(truths))
    axes[2].set_xlabel("posterior 90 % interval / truth (width in % of the truth)")
    axes[2].set_title("AR(1) trace: the white-noise fit is overconfident", fontsize=9)
    axes[2].legend(fontsize=7, loc="lower right")
    figure.tight_layout()
    return figure


STATUS_SPEC = """
name = "conflicting_prior"
title = "The paper's frog twitch times with rate priors three times too fast"
model = "biomimetic"

[[targets]]
kind = "features"
t_c = 36.2
t_c_sd = 2.0
t_half = 58.4
t_half_sd = 3.0
f_peak = 1.0
f_peak_sd = 0.05

[parameters.k1]
value = 0.47
min = 0.001
max = 10.0
prior = { dist = "lognormal", median = 0.47, sigma = 0.25 }

[parameters.k2]
value = 0.19
min = 0.001
max = 10.0
prior = { dist = "lognormal", median = 0.19, sigma = 0.25 }

[parameters.k3]
value = 0.052
min = 0.001
max = 10.0
prior = { dist = "lognormal", median = 0.052, sigma = 0.25 }

[parameters.amplitude]
value = 0.0166
min = 0.0001
max = 10.0
prior = { dist = "loguniform", lower = 0.0001, upper = 10.0 }

[constraints]
order = ["k1", "k2", "k3"]

[mcmc]
seed = 1234
"""


def status_figure():
    """Target, prior predictive and posterior predictive of a fit that ends ``check``."""
    from matplotlib.figure import Figure

    from twitchfit.fit.prior_draws import PRIOR_CHECK_STREAM, draws_from_prior, seeded_generator

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "conflicting_prior.toml"
        path.write_text(STATUS_SPEC, encoding="utf-8")
        result = _fit(path)
    problem = result.prepared.problem
    prior = draws_from_prior(problem, seeded_generator(result.spec.mcmc.seed, PRIOR_CHECK_STREAM),
                             4000)
    with np.errstate(all="ignore"):
        prior_features = problem.predicted_features(problem.full_parameters(prior))
    target = problem.features[0]
    rng = np.random.default_rng(0)
    figure = Figure(figsize=(11.0, 3.8))
    axes = figure.subplots(1, 2)
    for ax, quantity, value, spread in zip(axes, ("t_c", "t_half"), target.values(),
                                           target.spreads()):
        prior_draws = np.ravel(prior_features[quantity])
        posterior_draws = np.ravel(result.posterior.derived[quantity])
        for draws, colour, label in ((prior_draws, "tab:gray", "prior predictive"),
                                     (posterior_draws, "tab:orange", "posterior predictive")):
            draws = draws[np.isfinite(draws)]
            noisy = draws + rng.normal(0.0, spread, size=draws.size)
            ax.hist(noisy, bins=60, density=True, alpha=0.55, color=colour, label=label)
        ax.axvspan(value - spread, value + spread, color="tab:blue", alpha=0.25,
                   label="target +- spread")
        ax.axvline(value, color="tab:blue", lw=1.5)
        failed = [check for check in result.checks
                  if check.subject.endswith(f".{quantity}") and not check.passed]
        ax.set_title(f"{quantity}: " + ("; ".join(f"{c.name} tail {c.value:.2g}" for c in failed)
                                        or "all checks pass"), fontsize=9)
        ax.set_xlabel(f"{quantity} (ms)")
        ax.legend(fontsize=7)
    figure.suptitle(f"Rate priors 3x too fast for the frog's times: status {result.status}",
                    fontsize=10)
    figure.tight_layout()
    return figure


FIT_FIGURES = {"table1_cat_soleus_37c_hatcher1985": ("fit.png", "fit_times_only.png"),
               "frog_tibialis_10C_trace": ("fit.png", "fit_trace.png")}


def tetanus_figure():
    """The shipped tetanus with its model, and force-frequency curves of two models."""
    import importlib.util

    from matplotlib.figure import Figure

    from twitchfit.inputs.traces import read_csv_trace
    from twitchfit.model.parameters import PAPER_PARAMETERS
    from twitchfit.model.registry import get_model
    from twitchfit.model.trains import force_frequency

    location = ROOT / "data" / "make_synthetic_tetanus.py"
    spec = importlib.util.spec_from_file_location("make_synthetic_tetanus", location)
    generator = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generator)
    trace = read_csv_trace(ROOT / "data" / f"{generator.NAME}.csv", "time_ms", "force",
                           "stimulus")
    time = trace.time_ms - trace.stimulus_ms
    dense = np.arange(time[0], time[-1], 0.1)
    truth = generator.amplitude() * generator.noiseless(dense)
    figure = Figure(figsize=(11.0, 3.8))
    left = figure.add_subplot(1, 2, 1)
    left.plot(time, trace.signal, ".", ms=2.5, color="0.5", label="synthetic record (AR(1) noise)")
    left.plot(dense, truth, color="tab:red", lw=1.3, label="cooperative model through the train")
    stimuli = generator.stimuli()
    left.plot(stimuli, np.full(stimuli.size, -0.08), "|", color="black", ms=8,
              label="a twitch, then 15 stimuli at 100 Hz")
    left.set_xlabel("time after the first stimulus (ms)")
    left.set_ylabel("force (peak 1)")
    left.set_title("data/synthetic_tetanus_cooperative.csv", fontsize=9)
    left.legend(fontsize=7, frameon=False)
    right = figure.add_subplot(1, 2, 2)
    frequencies = [1, 2, 5, 10, 20, 30, 50, 70, 100, 150, 200]
    cooperative = get_model("cooperative")
    values = cooperative.complete(dict(generator.PARAMETERS, amplitude=1.0))
    cascade = get_model("biomimetic")
    for model, parameters, colour in (
            (cooperative, values, "tab:red"),
            (cascade, cascade.complete(PAPER_PARAMETERS.as_dict()), "tab:blue")):
        curve = force_frequency(model, parameters, frequencies, 500.0, step_ms=0.5)
        ratio = np.array(curve.peak_force) / curve.twitch_peak
        right.semilogx(frequencies, ratio, "o-", ms=4, color=colour,
                       label=f"{model.short_title} ({model.name})")
    right.set_xlabel("stimulation frequency (Hz), 500 ms trains")
    right.set_ylabel("peak force / twitch peak force")
    right.set_title("force-frequency: saturation against linear summation", fontsize=9)
    right.legend(fontsize=7, frameon=False)
    figure.tight_layout()
    return figure


def fit_figures() -> list[Path]:
    """A times-only fit (cat soleus: F / F_peak with the targets) and a trace fit (with its
    residual panel) and the trace fit's corner plot (log axes for the rates), as the fit writes
    them."""
    from twitchfit.fit.batch import run_batch

    written = []
    with tempfile.TemporaryDirectory() as folder:
        specs = [ROOT / "fits" / f"{name}.toml" for name in FIT_FIGURES]
        for item in run_batch(specs, folder, progress=False):
            if item.status == "failed":
                raise SystemExit(f"make_figures: {item.spec_path}: {item.error}")
        for name, (source, target) in FIT_FIGURES.items():
            pairs = [(source, target)]
            if name == "frog_tibialis_10C_trace":
                pairs.append(("corner.png", "corner_trace.png"))
            for source_name, target_name in pairs:
                destination = DOCS / target_name
                destination.write_bytes((Path(folder) / name / source_name).read_bytes())
                written.append(destination)
    return written


#: The shapes of docs/model_family.png: (label, model, parameters before scaling to the common t_c).
FAMILY_SHAPES = (
    ("biomimetic (the paper's frog twitch)", "biomimetic",
     {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172, "amplitude": 1.0}),
    ("chain_2, unequal rates (0.2, 0.02)", "chain_2", {"rate_1": 0.2, "rate_2": 0.02,
                                                       "amplitude": 1.0}),
    ("chain_8, equal rates (its narrowest)", "chain_8",
     {**{f"rate_{i}": 0.1 for i in range(1, 9)}, "amplitude": 1.0}),
    ("two_component (reference: slow k3 / 3)", "two_component", None),
    ("raikova, m = 5", "raikova", {"power": 5.0, "rate": 0.1, "peak_force": 1.0}),
    ("fuglevand (its only shape)", "fuglevand", {"contraction_time": 40.0, "peak_force": 1.0}),
    ("cooperative, n_hill 4, c50 5 (nonlinear)", "cooperative",
     {"k1": 0.1, "k2": 0.04, "k3": 0.03, "c50": 5.0, "n_hill": 4.0, "amplitude": 1.0}),
    ("ding2003, published values (nonlinear)", "ding2003",
     {"scaling_factor": 1.0, "tau1": 50.957, "tau2": 60.0, "km": 0.103, "tau_c": 20.0,
      "r0_offset": 1.04}),
)
FAMILY_T_C_MS = 40.0


def family_figure():
    """Each model's normalised twitch at the same t_c, and the t_half / t_c each reaches against
    Table 1's ratios.

    Every model's single twitch scales in time: multiplying its 1/ms parameters by s and dividing
    its ms parameters by s gives the force of time s t (the nonlinear models' Hill or saturating
    activation acts on levels whose unit carries the same scaling), so each shape is stretched to
    :data:`FAMILY_T_C_MS` and normalised by its peak.
    """
    from matplotlib.figure import Figure

    from twitchfit.inputs.literature import load_literature
    from twitchfit.model.registry import get_model

    figure = Figure(figsize=(13, 5.2))
    left = figure.add_axes([0.06, 0.11, 0.42, 0.8])
    right = figure.add_axes([0.62, 0.11, 0.36, 0.8])
    time = np.linspace(0.0, 6.0 * FAMILY_T_C_MS, 1201)
    for label, name, values in FAMILY_SHAPES:
        model = get_model(name)
        if values is None:
            values = model.reference_values(FAMILY_T_C_MS)
            values.update(model.gain_for_peak(values, 1.0))
        arrays = {key: np.array([value], dtype=float) for key, value in values.items()}
        features = model.shape_features(arrays)
        # every model's twitch scales in time: stretch it to the common t_c
        scaled = dict(arrays)
        stretch = features["t_c"][0] / FAMILY_T_C_MS
        for info in model.parameters:
            if info.name not in arrays:
                continue
            if info.unit == "1/ms":
                scaled[info.name] = arrays[info.name] * stretch
            elif info.unit == "ms":
                scaled[info.name] = arrays[info.name] / stretch
        shape = model.shape_matrix(time, scaled, np.zeros(1))[0]
        left.plot(time, shape / shape.max(), lw=1.4, label=label)
    left.axvline(FAMILY_T_C_MS, color="0.6", lw=0.7, ls=":")
    left.set_xlabel("time after the model's start (ms)")
    left.set_ylabel("F / F_peak")
    left.set_title(f"The model family at t_c = {FAMILY_T_C_MS:g} ms")
    left.legend(fontsize=8, frameon=False)
    rows = [(f"chain_{n}", f"chain_{n}") for n in range(2, 9)] + [
        ("biomimetic, two_component", "biomimetic"), ("fuglevand", "fuglevand"),
        ("raikova", "raikova"), ("cooperative (grid)", "cooperative"),
        ("ding2003 (grid)", "ding2003")]
    for position, (_, name) in enumerate(rows):
        low, high = get_model(name).reachable_boundary()
        low = 0.3 if low is None else low
        high = 4.0 if high is None else high
        if low == high:  # a single ratio
            right.plot([low], [position], "d", color="tab:green", ms=8)
        else:
            right.plot([low, high], [position, position], lw=8, color="tab:green",
                       solid_capstyle="butt")
    ratios = load_literature()["ratio"].to_numpy(dtype=float)
    for ratio in ratios:
        right.axvline(ratio, color="tab:red", lw=0.6, alpha=0.6)
    right.set_yticks(range(len(rows)), [label for label, _ in rows], fontsize=8)
    right.set_xscale("log")
    right.set_xlim(0.3, 4.0)
    ticks = [0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0]
    right.set_xticks(ticks, [f"{tick:g}" for tick in ticks])
    right.minorticks_off()
    right.set_xlabel("t_1/2 / t_c reached (green; red: the 18 rows of Table 1)")
    right.set_title("Reachable ratios")
    return figure


FIGURES = {"latency": ("latency.png", latency_figure),
           "family": ("model_family.png", family_figure),
           "noise": ("noise_models.png", noise_figure),
           "status": ("status_check.png", status_figure),
           "tetanus": ("tetanus.png", tetanus_figure)}


def main(argv=None) -> int:
    from twitchfit.plots import save_figure

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = [*FIGURES, "fits"]
    parser.add_argument("figures", nargs="*", help=f"any of {', '.join(names)} (default: all)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.figures) - set(names))
    if unknown:
        parser.error(f"unknown figure(s) {', '.join(unknown)}; choose from {', '.join(names)}")
    for name in args.figures or names:
        if name == "fits":
            for path in fit_figures():
                print(f"wrote {path}", file=sys.stderr)
            continue
        file_name, draw = FIGURES[name]
        path = save_figure(draw(), DOCS / file_name)
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
