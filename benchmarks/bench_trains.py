"""Benchmark of the nonlinear models' train integrator against the cascade's and against scipy.

Prints, for an emcee-sized ensemble (32 walkers) on a 1 kHz, 400 ms record (the shipped tetanus's
grid), the milliseconds per call of

(a) the cascade's shape on the uniform grid (one twitch; the transition-matrix recurrence), the
    baseline every ratio is against;
(b) the cascade through a 15-stimulus train (superposition of the closed form);
(c) the cooperative and the Ding 2003 model through the same train
    (:mod:`twitchfit.model.pulse_integration`);
(d) scipy's LSODA (rtol 1e-8) for one walker of the cooperative model, times 32.

Usage::

    python benchmarks/bench_trains.py            # about half a minute
"""
from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from twitchfit.model.registry import get_model

WALKERS = 32
TIME = np.arange(0.0, 401.0, 1.0)
STIMULI = np.arange(0.0, 141.0, 10.0)


def _median_ms(call, repeats=30) -> float:
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def _ensemble(values) -> dict:
    rng = np.random.default_rng(1)
    return {name: value * np.exp(0.05 * rng.standard_normal(WALKERS)) for name, value in
            values.items()}


def main() -> int:
    onset = np.zeros(WALKERS)
    cascade = get_model("biomimetic")
    rates = _ensemble({"k1": 0.3, "k2": 0.1, "k3": 0.05})
    rates["amplitude"] = 1.0
    baseline = _median_ms(lambda: cascade.shape_matrix_uniform(TIME, 1.0, rates, onset))
    rows = [("cascade, one twitch, uniform grid (baseline)", baseline),
            ("cascade, 15-stimulus train (superposition)",
             _median_ms(lambda: cascade.train_matrix(TIME, rates, onset, STIMULI)))]
    cooperative = get_model("cooperative")
    values = _ensemble({"k1": 0.3, "k2": 0.1, "k3": 0.05, "c50": 1.0, "n_hill": 3.0})
    values["amplitude"] = 1.0
    rows.append(("cooperative, 15-stimulus train",
                 _median_ms(lambda: cooperative.train_matrix(TIME, values, onset, STIMULI))))
    ding = get_model("ding2003")
    published = _ensemble({"tau1": 50.957, "tau2": 60.0, "km": 0.103})
    published.update(scaling_factor=3.009, tau_c=20.0, r0_offset=1.04)
    rows.append(("ding2003, 15-stimulus train",
                 _median_ms(lambda: ding.train_matrix(TIME, published, onset, STIMULI))))

    def scipy_walker():
        def rhs(_, y):
            x = max(y[1], 0.0)
            return [-0.3 * y[0], y[0] - 0.1 * y[1], x ** 3 / (1 + x ** 3) - 0.05 * y[2]]

        state = np.zeros(3)
        edges = list(STIMULI) + [TIME[-1]]
        for start, stop in zip(edges[:-1], edges[1:]):
            state = state + np.array([1.0, 0.0, 0.0])
            state = solve_ivp(rhs, (start, stop), state, method="LSODA", rtol=1e-8,
                              atol=1e-12).y[:, -1]

    rows.append(("scipy LSODA rtol 1e-8, cooperative, x 32 walkers",
                 WALKERS * _median_ms(scipy_walker, repeats=3)))
    print(f"{WALKERS} walkers, {TIME.size} samples, {STIMULI.size} stimuli; ms per call "
          "(median) and ratio to the baseline")
    for label, milliseconds in rows:
        print(f"  {label:52s} {milliseconds:10.3f} ms  {milliseconds / baseline:8.1f} x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
