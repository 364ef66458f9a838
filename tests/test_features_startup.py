"""``twitchfit features`` as its own process runs the feature kernels as interpreted Python
(``NUMBA_DISABLE_JIT``, set by the command before numba is imported): its numbers must be the
compiled kernels' bit for bit, and the setting must never leak into a program that calls the
command line in-process."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from twitchfit.cli import main
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS

#: Parameter sets: the paper's, three nearly equal rates (the divided differences' delicate case)
#: and a large amplitude with a fast relaxation.
CASES = (
    {},
    {"k1": 0.07, "k2": 0.071, "k3": 0.0705},
    {"p0": 3.0, "k1_star": 2.5, "k2": 0.02, "k3": 0.3},
)


def _options(overrides: dict) -> list[str]:
    return [item for name, value in overrides.items()
            for item in (f"--{name.replace('_', '-')}", repr(value))]


@pytest.mark.slow
@pytest.mark.parametrize("overrides", CASES, ids=["paper", "equal", "amplitude"])
def test_command_process_equals_the_compiled_kernels(overrides):
    environment = {name: value for name, value in os.environ.items()
                   if name != "NUMBA_DISABLE_JIT"}
    completed = subprocess.run([sys.executable, "-m", "twitchfit", "features", "--json",
                                *_options(overrides)], capture_output=True, text=True,
                               check=True, env=environment)
    payload = json.loads(completed.stdout)
    exact = twitch_features(**{**PAPER_PARAMETERS.as_dict(), **overrides})
    assert payload["exact"] == exact.summary()  # float equality: bit for bit
    assert payload["parameters"] == {**PAPER_PARAMETERS.as_dict(), **overrides}


def test_in_process_call_keeps_the_kernels_compiled(capsys, monkeypatch):
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    assert main(["features", "--json"]) == 0
    assert "NUMBA_DISABLE_JIT" not in os.environ
    # here the kernels are numba's compiled dispatchers, not plain functions
    from twitchfit.model import features

    assert hasattr(features._features_kernel, "py_func")
    assert json.loads(capsys.readouterr().out)["exact"] == twitch_features().summary()
