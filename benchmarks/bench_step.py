"""Benchmark of one sampler step of the frog times fit, against another checkout: prints its
figures, checks nothing (not a test).

Usage (from the repository root)::

    git archive b40f582 src | tar -x -C /tmp/before       # the code before
    python benchmarks/bench_step.py --before /tmp/before/src
    python benchmarks/bench_step.py --before /tmp/before/src --rounds 5 --steps 500

Each round runs, in a fresh interpreter per checkout (this one's ``src`` and ``--before``, in
turns, each taking each place in turn), emcee with :class:`twitchfit.fit.sampling.EnsembleSampler`
and the stretch move (``make_moves("stretch")``; ``sampling.MOVES`` before that key), stepped as
the fit steps it (``sampling.advance``, compiled steps; emcee's ``run_mcmc`` before it), on
``fits/frog_tibialis_10C.toml``'s problem: ``--steps``
steps of 32 walkers from the least-squares optimum's ball (the fit's sampling without its
convergence checks), after a warm-up of 50 steps; and 2,000 calls of ``Problem.log_posterior`` on
16 walkers (one half-ensemble, what the stretch move evaluates). Figures: medians over
``--rounds`` of the microseconds per posterior sample and per call, the ratios, and whether both
checkouts' chains are equal bit for bit (the same seeds).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from checkouts import comparison_parser, in_turns, run_child

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.fit.pipeline import build_problem
from twitchfit.fit.sampling import EnsembleSampler, initial_ball
try:  # the [mcmc] moves key; a checkout from before it has sampling.MOVES
    from twitchfit.fit.moves import make_moves
    MOVES = lambda: make_moves("stretch")  # noqa: E731
except ImportError:
    from twitchfit.fit.sampling import MOVES
from twitchfit.inputs.spec import load_spec
try:  # the fit's stepping (compiled steps); a checkout from before it runs emcee's loop
    from twitchfit.fit.sampling import advance
except ImportError:
    advance = None
steps = int(sys.argv[1])
problem = build_problem(load_spec(sys.argv[2])).problem
least = fit_least_squares(problem, n_starts=2, seed=1)
start, _ = initial_ball(problem, least.coordinates, 32, np.random.default_rng(1))
def run(n):
    sampler = EnsembleSampler(32, problem.ndim, problem.log_posterior, vectorize=True,
                              moves=MOVES())
    sampler.random_state = np.random.RandomState(7).get_state()
    begin = time.perf_counter()
    if advance is None:
        sampler.run_mcmc(start, n, progress=False)
    else:  # the fit's own steps (compiled where the problem allows)
        for _ in advance(sampler, problem, start, n, check_every=500):
            pass
    return time.perf_counter() - begin, sampler
run(50)
seconds, sampler = run(steps)
half = start[:16]
problem.log_posterior(half)
begin = time.perf_counter()
for _ in range(2000):
    problem.log_posterior(half)
call = (time.perf_counter() - begin) / 2000
digest = hashlib.sha256(sampler.get_chain().tobytes() + sampler.get_log_prob().tobytes())
print(json.dumps({"sample_us": seconds / (steps * 32) * 1e6, "call_us": call * 1e6,
                  "chain": digest.hexdigest()}))
"""


def main(argv=None) -> int:
    parser = comparison_parser(__doc__.splitlines()[0], rounds=5)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args(argv)
    checkouts = {"before": args.before, "now": str(ROOT / "src")}
    print(f"frog times fit, 32 walkers, {args.steps} steps, {args.rounds} rounds, load average "
          f"{os.getloadavg()[0]:.1f}")
    frog = ROOT / "fits" / "frog_tibialis_10C.toml"
    results = in_turns(checkouts, args.rounds,
                       lambda src: run_child(src, _CHILD, args.steps, frog))
    median = {name: {key: float(np.median([r[key] for r in rows]))
                     for key in ("sample_us", "call_us")} for name, rows in results.items()}
    same = {r["chain"] for rows in results.values() for r in rows}
    for name in checkouts:
        print(f"{name:6s}: {median[name]['sample_us']:7.2f} us per posterior sample, "
              f"log_posterior of 16 walkers {median[name]['call_us']:7.1f} us")
    before, now = median["before"], median["now"]
    print(f"ratio before/now: per sample {before['sample_us'] / now['sample_us']:.2f}x, per "
          f"log_posterior call {before['call_us'] / now['call_us']:.2f}x;"
          f" chains equal bit for bit: {len(same) == 1}; load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
