"""The figure of ``twitchfit predict --plot``: twitch times against temperature.

The numbers come from :class:`twitchfit.results.prediction.TemperatureDraws`; this module only
draws them: the posterior median and 5-95 % band of t_c and t_half over a temperature range, the
fitted targets with their reported spreads, and the asked temperature marked.
"""
from __future__ import annotations

import numpy as np

#: Colours of t_c and t_half.
COLOURS = {"t_c": "tab:blue", "t_half": "tab:red"}
#: Posterior draws used for the band.
BAND_DRAWS = 4000


def temperature_grid(draws, temperature_c: float, n: int = 61) -> np.ndarray:
    """Temperatures (degrees C) spanning the targets, the reference and ``temperature_c``, with 2
    degrees either side."""
    points = [temperature_c, draws.temperature.reference_c,
              *(target["temperature_c"] for target in draws.targets)]
    return np.linspace(min(points) - 2.0, max(points) + 2.0, n)


def temperature_band(draws, temperatures, seed: int = 0,
                     n_draws: int = BAND_DRAWS) -> dict[str, np.ndarray]:
    """5 %, 50 % and 95 % quantiles of t_c and t_half at each temperature, arrays (3, n), from
    ``n_draws`` posterior draws chosen at random (all of them where there are fewer)."""
    rng = np.random.default_rng(seed)
    keep = rng.choice(draws.n_draws, size=min(n_draws, draws.n_draws), replace=False)
    subset = type(draws)(draws.name, draws.model, draws.temperature,
                         {name: (value[keep] if np.ndim(value) else value)
                          for name, value in draws.values.items()}, draws.targets)
    out = {name: np.empty((3, len(temperatures))) for name in COLOURS}
    with np.errstate(all="ignore"):
        for column, temperature in enumerate(temperatures):
            moved = subset.features(float(temperature))
            for name in COLOURS:
                out[name][:, column] = np.nanquantile(moved[name], [0.05, 0.5, 0.95])
    return out


def temperature_figure(draws, temperature_c: float, seed: int = 0):
    """The figure (a matplotlib Figure, not attached to pyplot)."""
    from matplotlib.figure import Figure

    temperatures = temperature_grid(draws, temperature_c)
    band = temperature_band(draws, temperatures, seed)
    figure = Figure(figsize=(6.4, 4.2))
    ax = figure.add_subplot()
    for name, colour in COLOURS.items():
        low, median, high = band[name]
        ax.fill_between(temperatures, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.plot(temperatures, median, color=colour, label=f"{name}: posterior median, 5-95 %")
        shown = [t for t in draws.targets if t.get(name) is not None]
        ax.errorbar([t["temperature_c"] for t in shown], [t[name] for t in shown],
                    yerr=[t[f"{name}_sd"] for t in shown], fmt="o", color=colour, capsize=3,
                    markeredgecolor="black", label=f"{name}: fitted targets")
    ax.axvline(temperature_c, color="grey", linestyle=":", label=f"{temperature_c:g} °C")
    ax.set_xlabel("temperature (°C)")
    ax.set_ylabel("twitch time (ms)")
    ax.set_title(f"{draws.name}: twitch times against temperature")
    ax.legend(fontsize="small")
    return figure
