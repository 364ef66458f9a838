"""NumPy's legacy RandomState stream drawn in compiled code (twitchfit.fit.legacy_random).

Reference: ``numpy.random.RandomState`` itself, from the same seed: every number equal, and the
state handed back continues the same stream.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from twitchfit.fit.legacy_random import (
    random_below,
    random_double,
    restore_state,
    shuffle_in_place,
    state_arrays,
)


@numba.njit
def _draw(key, position, kinds, sizes, out):
    count = 0
    for i in range(kinds.shape[0]):
        if kinds[i] == 0:
            out[count] = random_double(key, position)
            count += 1
        elif kinds[i] == 1:
            out[count] = random_below(key, position, sizes[i])
            count += 1
        else:
            values = np.arange(sizes[i])
            shuffle_in_place(key, position, values)
            for value in values:
                out[count] = value
                count += 1
    return count


def _numpy_draws(random, kinds, sizes):
    out = []
    for kind, size in zip(kinds, sizes):
        if kind == 0:
            out.append(random.rand())
        elif kind == 1:
            out.append(random.randint(size))
        else:
            values = np.arange(size)
            random.shuffle(values)
            out.extend(values.tolist())
    return np.array(out, dtype=float)


@pytest.mark.parametrize("seed, largest", [(1234, 40), (7, 2**20), (2**31 - 1, 3)])
def test_the_compiled_draws_are_numpy_s_and_the_state_continues(seed, largest):
    # 3,000 mixed calls use several 624-word keys; sizes that are not powers of two make the
    # masked rejection draw more than one word.
    rng = np.random.default_rng(seed)
    kinds = rng.integers(0, 3, 3000)
    sizes = rng.integers(1, largest + 1, 3000)
    sizes[kinds == 2] = np.minimum(sizes[kinds == 2], 40)
    expected = _numpy_draws(np.random.RandomState(seed), kinds, sizes)
    random = np.random.RandomState(seed)
    key, position, rest = state_arrays(random)
    out = np.empty(expected.size)
    assert _draw(key, position, kinds, sizes, out) == expected.size
    np.testing.assert_array_equal(out, expected)
    restore_state(random, key, position, rest)
    reference = np.random.RandomState(seed)
    _numpy_draws(reference, kinds, sizes)
    np.testing.assert_array_equal(random.rand(5), reference.rand(5))
    np.testing.assert_array_equal(random.randint(13, size=7), reference.randint(13, size=7))


def test_the_numpy_state_is_not_changed_until_it_is_restored():
    random = np.random.RandomState(3)
    key, position, _ = state_arrays(random)
    _draw(key, position, np.zeros(700, dtype=np.int64), np.ones(700, dtype=np.int64),
          np.empty(700))
    assert random.rand() == np.random.RandomState(3).rand()


def test_a_cached_gaussian_is_kept():
    random = np.random.RandomState(5)
    random.standard_normal()  # leaves the second Box-Muller value cached
    reference = np.random.RandomState(5)
    reference.standard_normal()
    key, position, rest = state_arrays(random)
    restore_state(random, key, position, rest)
    assert random.standard_normal() == reference.standard_normal()
