"""The block bootstrap of the least-squares stage (``twitchfit validate bootstrap``).

References: the circular block bootstrap's variance of the mean, computed exactly from the
series (every block start is equally likely, so the resampled mean of ``k = n / L`` blocks has
variance ``(1/k) * mean((block mean - series mean)^2)`` over the ``n`` circular blocks); the
long-run variance ``sigma^2 / ((1 - phi)^2 n)`` of the mean of AR(1) noise; and the limit of the
automatic block length for AR(1) noise, ``(6 phi^2 / (1 - phi^2)^2)^(1/3) n^(1/3)`` (Politis &
White 2004, with G = 2 sigma_x^2 phi / (1 - phi)^2 and g(0) = sigma_x^2 (1 + phi) / (1 - phi)).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from twitchfit.cli.main import main
from twitchfit.fit.bootstrap import (
    automatic_block_length,
    block_lengths,
    circular_block_indices,
    compare_quantities,
    resampled_problem,
    run_bootstrap,
    run_replicate,
)
from twitchfit.fit.calibration import prepared_spec

ROOT = Path(__file__).resolve().parents[1]
AR1_SPEC = ROOT / "fits" / "frog_tibialis_10C_trace_ar1.toml"
FEATURES_SPEC = ROOT / "fits" / "frog_tibialis_10C.toml"


def _ar1(phi: float, n: int, seed: int) -> np.ndarray:
    """Stationary AR(1) noise with unit innovations (first value from the stationary law)."""
    eps = np.random.default_rng(seed).standard_normal(n)
    eps[0] /= math.sqrt(1.0 - phi * phi)
    return lfilter([1.0], [1.0, -phi], eps)


def _exact_cbb_variance_of_mean(x: np.ndarray, block: int) -> float:
    """The circular block bootstrap's variance of the mean, exactly, for ``n`` a multiple of
    ``block``."""
    n = x.size
    assert n % block == 0
    wrapped = np.concatenate([x, x[:block - 1]])
    sums = np.convolve(wrapped, np.ones(block), mode="valid")[:n]
    block_means = sums / block
    return float(np.mean((block_means - x.mean()) ** 2) / (n // block))


def test_circular_block_indices_are_wrapped_runs_of_the_block_length():
    rng = np.random.default_rng(5)
    indices = circular_block_indices(10, 4, rng)
    starts = np.random.default_rng(5).integers(0, 10, size=3)
    expected = np.concatenate([(s + np.arange(4)) % 10 for s in starts])[:10]
    np.testing.assert_array_equal(indices, expected)
    assert circular_block_indices(7, 1, rng).shape == (7,)
    rotation = circular_block_indices(9, 9, rng)  # one block: a rotation of the series
    np.testing.assert_array_equal(np.sort(rotation), np.arange(9))
    assert np.all(np.diff(rotation) % 9 == 1)
    for bad in (0, 11):
        with pytest.raises(ValueError, match="block length"):
            circular_block_indices(10, bad, rng)


def test_resampled_means_have_the_exact_circular_block_variance():
    """Monte Carlo over 4000 resamples against the exact variance: the relative sd of a variance
    estimated from R draws is sqrt(2 / (R - 1)) = 2.2 %, tolerance 10 % (4.5 sd)."""
    x = _ar1(0.9, 2000, seed=11)
    block = 40
    rng = np.random.default_rng(12)
    means = np.array([x[circular_block_indices(x.size, block, rng)].mean() for _ in range(4000)])
    assert abs(means.mean() - x.mean()) < 4 * means.std() / math.sqrt(means.size)
    assert means.var(ddof=1) == pytest.approx(_exact_cbb_variance_of_mean(x, block), rel=0.10)


def test_block_variance_of_the_mean_approaches_the_long_run_variance_and_iid_underestimates():
    """AR(1), phi 0.9, n = 10^6. With blocks of L = 400 the bootstrap variance of the mean is the
    Bartlett sum sum_{|k|<L} (1 - |k|/L) R(k) / n: expected ratio to the long-run variance
    sigma^2 / ((1 - phi)^2 n) computed below (0.976), relative sd sqrt(4 L / (3 n)) = 2.3 %
    (Kuensch 1989); tolerance 10 %. The iid bootstrap (L = 1) gives var(x) / n: the ratio
    (1 - phi) / (1 + phi) = 0.0526, relative sd of a sample variance here under 0.5 %; tolerance
    5 %."""
    phi, n = 0.9, 1_000_000
    x = _ar1(phi, n, seed=3)
    long_run = 1.0 / ((1.0 - phi) ** 2 * n)
    block = 400
    k = np.arange(1, block)
    bartlett = (1.0 + 2.0 * np.sum((1.0 - k / block) * phi ** k)) / (1.0 - phi * phi) / n
    assert bartlett / long_run == pytest.approx(0.976, abs=0.001)
    assert _exact_cbb_variance_of_mean(x, block) == pytest.approx(bartlett, rel=0.10)
    iid = _exact_cbb_variance_of_mean(x, 1)
    assert iid / long_run == pytest.approx((1.0 - phi) / (1.0 + phi), rel=0.05)


def test_automatic_block_length_tends_to_its_ar1_limit():
    """phi 0.5, n 200000: limit 81.1 samples. Over 20 seeds the estimate had mean 80.3 and sd 3.3
    (4 %); tolerance 15 %."""
    phi, n = 0.5, 200_000
    limit = (6 * phi ** 2 / (1 - phi ** 2) ** 2) ** (1 / 3) * n ** (1 / 3)
    assert limit == pytest.approx(81.10, abs=0.01)
    rule = automatic_block_length(_ar1(phi, n, seed=0))
    assert rule["estimate"] == pytest.approx(limit, rel=0.15)
    assert rule["samples"] == round(rule["estimate"])
    assert rule["lag1_autocorrelation"] == pytest.approx(phi, abs=0.01)
    white = automatic_block_length(np.random.default_rng(1).standard_normal(5000))
    assert white["samples"] <= 3
    constant = automatic_block_length(np.ones(50))
    assert constant["samples"] == 1
    capped = automatic_block_length(_ar1(0.999, 300, seed=2))
    assert capped["samples"] <= capped["b_max"] == math.ceil(min(3 * math.sqrt(300), 100))


def test_compare_quantities_widths_and_ratio():
    posterior = {"k3": np.linspace(0.0, 1.0, 101)}       # q05 0.05, q95 0.95: width 0.9
    boot = {"k3": np.linspace(0.0, 2.0, 101)}            # q05 0.1, q95 1.9: width 1.8
    entry = compare_quantities({"k3": 0.5}, posterior, boot)["k3"]
    assert entry["posterior_width_90"] == pytest.approx(0.9)
    assert entry["bootstrap_width_90"] == pytest.approx(1.8)
    assert entry["width_ratio"] == pytest.approx(2.0)
    assert entry["bootstrap"]["n"] == 101 and entry["bootstrap"]["median"] == pytest.approx(1.0)
    alone = compare_quantities({"k3": 0.5}, None, boot)["k3"]
    assert alone["posterior"] is None and alone["width_ratio"] is None


def test_a_replicate_is_the_fit_plus_resampled_residuals():
    spec, prepared = prepared_spec(str(AR1_SPEC))
    problem = prepared.problem
    theta = np.array([problem.varied[j].value for j in range(problem.ndim)])
    trace = problem.traces[0]
    fitted = problem.predicted_trace(problem.full_parameters(theta[None, :]), trace)[0]
    residuals = trace.signal - fitted
    residuals -= residuals.mean()
    n = trace.signal.size
    rotated = resampled_problem(problem, theta, [n], np.random.default_rng(4)).traces[0]
    shift = np.random.default_rng(4).integers(0, n, size=1)[0]
    np.testing.assert_allclose(rotated.signal - fitted, np.roll(residuals, -shift), atol=1e-15)
    np.testing.assert_array_equal(rotated.time_ms, trace.time_ms)
    blocks = block_lengths(problem, theta, block_ms=10.2)   # 2 kHz: 20.4 samples -> 20
    assert blocks[0].samples == 20 and blocks[0].ms == pytest.approx(10.0)
    assert blocks[0].chosen_by == "--block-ms" and blocks[0].automatic["samples"] >= 1


def test_same_seed_and_index_same_replicate():
    spec, prepared = prepared_spec(str(AR1_SPEC))
    theta = [p.value for p in prepared.problem.varied]
    first = run_replicate(AR1_SPEC, theta, (30,), 1, 0)
    assert first.error is None and set(first.values) == set(prepared.problem.varied_names)
    assert {"t_c", "t_half", "f_peak", "impulse"} <= set(first.derived)
    assert run_replicate(AR1_SPEC, theta, (30,), 1, 0) == first
    assert run_replicate(AR1_SPEC, theta, (30,), 1, 1).values != first.values
    assert run_replicate(AR1_SPEC, theta, (30,), 2, 0).values != first.values


@pytest.mark.parametrize(("argv", "needle"), [
    (["validate", "bootstrap", str(FEATURES_SPEC), "--out", "{out}"], "no trace target"),
    (["validate", "bootstrap", str(AR1_SPEC), "--n", "0", "--out", "{out}"], "--n"),
    (["validate", "bootstrap", str(AR1_SPEC), "--block-ms", "-2", "--out", "{out}"],
     "--block-ms"),
    (["validate", "bootstrap", str(AR1_SPEC), "--block-ms", "abc", "--out", "{out}"],
     "--block-ms"),
    (["validate", "bootstrap", str(AR1_SPEC), "--block-ms", "500", "--out", "{out}"],
     "--block-ms"),   # the fitted record is 400.5 ms
    (["validate", "bootstrap", str(AR1_SPEC), "--jobs", "0", "--out", "{out}"], "--jobs"),
    (["validate", "bootstrap", str(AR1_SPEC)], "--out"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, argv, needle):
    argv = [a.format(out=tmp_path / "x") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_cli_bootstrap_end_to_end_on_the_ar1_trace(tmp_path, capsys):
    """The shipped AR(1) trace with a short chain (max_steps 1000: the posterior is not converged,
    which the bootstrap does not need), 6 refits in 2 processes; the same numbers in one process."""
    text = AR1_SPEC.read_text(encoding="utf-8")
    text = text.replace('"../data/', f'"{ROOT / "data"}/').replace("max_steps = 30000",
                                                                   "max_steps = 1000")
    spec = tmp_path / "ar1.toml"
    spec.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["validate", "bootstrap", str(spec), "--n", "6", "--jobs", "2", "--out", str(out),
                 "--no-progress", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    folder = out / "frog_tibialis_10C_trace_ar1"
    assert sorted(p.name for p in folder.iterdir()) == ["bootstrap.json", "bootstrap.png",
                                                        "report.html"]
    summary = json.loads((folder / "bootstrap.json").read_text(encoding="utf-8"))
    assert printed == {key: value for key, value in summary.items() if key != "replicates"}
    assert summary["n"] == 6 and summary["n_failed"] == 0 and summary["seed"] == 1
    assert summary["fit"]["noise"] == [{"target": "targets[0]", "model": "ar1"}]
    assert "noise_sd, noise_ar1" in summary["notes"][0]
    block = summary["block_length"]["targets"][0]
    assert block["chosen_by"] == "automatic" and block["samples"] == block["automatic"]["samples"]
    assert block["ms"] == pytest.approx(0.5 * block["samples"])
    for name in ("k1", "k2", "k3", "t_c", "t_half", "f_peak", "impulse", "noise_ar1"):
        entry = summary["quantities"][name]
        assert math.isfinite(entry["bootstrap_width_90"]) and entry["bootstrap_width_90"] > 0
        assert entry["width_ratio"] == pytest.approx(
            entry["bootstrap_width_90"] / entry["posterior_width_90"])
        assert entry["bootstrap"]["n"] == 6
    assert summary["quantities"]["k3"]["unit"] == "1/ms"
    assert summary["quantities"]["t_c"]["unit"] == "ms"
    theta = [summary["quantities"][name]["least_squares"]
             for name in prepared_spec(str(spec))[1].problem.varied_names]
    again = run_bootstrap(spec, theta, [block["samples"]], 6, 1, jobs=1, progress=False)
    assert [r.summary() for r in again] == summary["replicates"]
    html = (folder / "report.html").read_text(encoding="utf-8")
    assert "Block bootstrap" in html and "data:image/png;base64," in html
