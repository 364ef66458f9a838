"""Benchmark of the linear models' exact features and trace shapes, against baselines measured in
the same run.

Prints, for each model (chain_3, chain_4, chain_8, two_component, raikova, fuglevand):

(a) microseconds per call of ``shape_features`` for a batch of 32 parameter sets (an emcee
    ensemble), median of repeated calls, and the ratio to the paper's cascade
    (``biomimetic``, its specialised three-rate kernels) measured alongside;
(b) microseconds per call of the trace shape on a 1,500-sample uniform grid for 32 walkers,
    ``shape_matrix_uniform`` against the same model's closed-form ``shape_matrix`` (ratio);
(c) for chain_4, the baseline of reading the features off a scipy ``solve_ivp`` solution (DOP853,
    rtol 1e-8) on a 0.1 ms grid, seconds per parameter set, and the speed-up of (a).

Rates log-uniform in [0.01, 0.5] 1/ms (seed 1). Serial numba kernels: one core.

Usage::

    python benchmarks/bench_linear_models.py          # about half a minute
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from twitchfit.model.registry import get_model

MODELS = ("biomimetic", "chain_3", "chain_4", "chain_8", "two_component", "raikova", "fuglevand")
WALKERS = 32


def ensemble(model, rng, walkers=WALKERS) -> dict:
    """Random parameter sets of ``model``: rates log-uniform in [0.01, 0.5] 1/ms, powers in
    [0.5, 8], times in [10, 100] ms, force scales in [0.1, 10]."""
    values = {}
    for info in model.parameters:
        low, high = {"1/ms": (0.01, 0.5), "1": (0.5, 8.0), "ms": (10.0, 100.0)}.get(
            info.unit, (0.1, 10.0))
        values[info.name] = np.exp(rng.uniform(np.log(low), np.log(high), walkers))
    return model.complete(values)


def median_time(function, repeats=200) -> float:
    function()  # compile / warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def ode_features(rates, step=0.1, t_max=2000.0):
    """Baseline: t_c and t_half of the chain read off a DOP853 solution on a ``step`` grid."""
    from scipy.integrate import solve_ivp

    rates = np.asarray(rates)
    n = rates.size

    def rhs(_, x):
        out = np.empty(n)
        out[0] = -rates[0] * x[0]
        out[1:] = x[:-1] - rates[1:] * x[1:]
        return out

    grid = np.arange(0.0, t_max, step)
    force = solve_ivp(rhs, (0.0, t_max), np.eye(n)[0], method="DOP853", rtol=1e-8, atol=1e-14,
                      t_eval=grid).y[-1]
    peak = int(np.argmax(force))
    half = peak + int(np.argmax(force[peak:] < 0.5 * force[peak]))
    return grid[peak], grid[half] - grid[peak]


def main() -> None:
    rng = np.random.default_rng(1)
    time_grid = np.arange(1500) * 0.1
    onset = np.zeros(WALKERS)
    base = None
    print(f"{'model':>14s}  features us/call  vs cascade  uniform us  closed us  ratio")
    for name in MODELS:
        model = get_model(name)
        values = ensemble(model, rng)
        features = median_time(lambda m=model, v=values: m.shape_features(v)) * 1e6
        base = features if base is None else base
        uniform = median_time(lambda m=model, v=values: m.shape_matrix_uniform(
            time_grid, 0.1, v, onset), repeats=20) * 1e6
        closed = median_time(lambda m=model, v=values: m.shape_matrix(time_grid, v, onset),
                             repeats=20) * 1e6
        print(f"{name:>14s}  {features:16.1f}  {features / base:10.2f}  {uniform:10.0f}  "
              f"{closed:9.0f}  {closed / uniform:5.1f}")
    chain = get_model("chain_4")
    values = ensemble(chain, rng, walkers=5)
    start = time.perf_counter()
    for i in range(5):
        ode_features([values[f"rate_{j}"][i] for j in range(1, 5)])
    baseline = (time.perf_counter() - start) / 5
    exact = median_time(lambda: chain.shape_features(ensemble(chain, rng))) / WALKERS
    print(f"chain_4 ODE-and-grid baseline: {baseline:.3g} s per parameter set; exact features "
          f"{exact * 1e6:.2f} us per set: {baseline / exact:.3g}x")


if __name__ == "__main__":
    main()
