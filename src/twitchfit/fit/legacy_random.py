"""NumPy's legacy ``RandomState`` stream, drawn inside compiled code.

emcee draws its moves' random numbers from a :class:`numpy.random.RandomState` (Mersenne Twister
MT19937). A sampler step compiled with numba (:mod:`twitchfit.fit.compiled_stretch`) cannot call
it, and numba's own generator is a different stream. The functions here are NumPy's own
algorithms (``numpy/random/src/mt19937`` and ``distributions.c``), operating on the state that
``RandomState.get_state()`` returns, so compiled code draws exactly the numbers, in exactly the
order, that the NumPy calls it replaces would have drawn, and the state is handed back with
``RandomState.set_state`` (``tests/test_legacy_random.py`` checks each against NumPy, word for
word):

- :func:`random_double`: ``RandomState.random_sample()`` / ``rand()``, two 32-bit words;
- :func:`random_below`: one element of ``RandomState.randint(n)``, masked rejection on 32-bit
  words (the legacy method, not Lemire's);
- :func:`shuffle_in_place`: ``RandomState.shuffle`` of a one-dimensional array (Fisher-Yates from
  the end, each index by ``random_interval``).

The state is a ``key`` array of 624 unsigned 32-bit words and ``position`` (an int64 array of one
element, the next word to use; 624 means the key is used up and is regenerated first).
"""
from __future__ import annotations

import numba
import numpy as np

_N = 624
_M = 397
_MATRIX_A = 0x9908B0DF
_UPPER_MASK = 0x80000000
_LOWER_MASK = 0x7FFFFFFF
_WORD = 0xFFFFFFFF


@numba.njit(cache=True, inline="always")
def _twist(key, i, j, k):
    """MT19937's recurrence for word ``i`` from words ``i`` and ``j`` (= i + 1) and ``k``."""
    y = (np.int64(key[i]) & _UPPER_MASK) | (np.int64(key[j]) & _LOWER_MASK)
    value = np.int64(key[k]) ^ (y >> 1)
    if y & 1:
        value ^= _MATRIX_A
    key[i] = np.uint32(value & _WORD)


@numba.njit(cache=True, inline="always")
def _regenerate(key):
    """``mt19937_gen``: the next 624 words of the key (one loop, so that its inlined copies stay
    small)."""
    for i in range(_N):
        _twist(key, i, i + 1 if i < _N - 1 else 0, i + _M if i < _N - _M else i + _M - _N)


@numba.njit(cache=True, inline="always")
def next_word(key, position) -> int:
    """``mt19937_next32``: the next tempered 32-bit word, as an int64."""
    if position[0] >= _N:
        _regenerate(key)
        position[0] = 0
    y = np.int64(key[position[0]])
    position[0] += 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y &= _WORD
    y ^= y >> 18
    return y


@numba.njit(cache=True, inline="always")
def random_double(key, position) -> float:
    """``RandomState.random_sample()``: a double in [0, 1) from two words (53 bits)."""
    a = next_word(key, position) >> 5
    b = next_word(key, position) >> 6
    return (a * 67108864.0 + b) / 9007199254740992.0


@numba.njit(cache=True, inline="always")
def _mask(largest):
    """The smallest all-ones bit mask >= ``largest`` (``gen_mask``)."""
    mask = largest
    mask |= mask >> 1
    mask |= mask >> 2
    mask |= mask >> 4
    mask |= mask >> 8
    mask |= mask >> 16
    return mask


@numba.njit(cache=True, inline="always")
def random_at_most(key, position, largest) -> int:
    """An integer uniform on [0, largest] by masked rejection on 32-bit words (``largest`` below
    2**32 - 1): the legacy bounded integers and ``random_interval`` alike; no draw when
    ``largest`` is 0."""
    if largest == 0:
        return 0
    mask = _mask(largest)
    while True:
        value = next_word(key, position) & mask
        if value <= largest:
            return value


@numba.njit(cache=True, inline="always")
def random_below(key, position, n) -> int:
    """One element of ``RandomState.randint(n, size=...)``: uniform on [0, n)."""
    return random_at_most(key, position, n - 1)


@numba.njit(cache=True, inline="always")
def shuffle_in_place(key, position, values):
    """``RandomState.shuffle`` of a one-dimensional array."""
    for i in range(values.shape[0] - 1, 0, -1):
        j = random_at_most(key, position, i)
        values[i], values[j] = values[j], values[i]


def state_arrays(random_state: np.random.RandomState) -> tuple[np.ndarray, np.ndarray, tuple]:
    """The MT19937 key (a copy) and position of ``random_state``, and the rest of its state.

    Returns
    -------
    key : ndarray of uint32, shape (624,)
    position : ndarray of int64, shape (1,)
    rest : tuple
        ``(has_gauss, cached_gaussian)``, which these functions never touch.
    """
    name, key, position, has_gauss, cached = random_state.get_state(legacy=True)
    if name != "MT19937":
        raise ValueError(f"not a Mersenne Twister state: {name!r}")
    return (np.array(key, dtype=np.uint32), np.array([position], dtype=np.int64),
            (has_gauss, cached))


def restore_state(random_state: np.random.RandomState, key, position, rest) -> None:
    """Hand the state advanced in compiled code back to ``random_state``."""
    random_state.set_state(("MT19937", key, int(position[0]), *rest))
