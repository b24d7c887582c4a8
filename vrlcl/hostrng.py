"""Counter-based random numbers for the compiled host code (numba): splitmix64 streams.

A stream is a one-element uint64 array; ``stream(seed, index)`` keys it, so that each slice of
a pass (clustering) or each pass (row sampling) draws from its own stream and the results do
not depend on the order or the threads that compute them."""
import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True)
def mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def next_u64(state):
    """The next 64 random bits of the stream ``state``."""
    state[0] += _GOLDEN
    return mix(state[0])


@njit(cache=True)
def uniform(state):
    """U[0, 1) from the stream ``state``."""
    return float(next_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def stream(seed, index):
    """The stream of ``index`` under ``seed``."""
    st = np.empty(1, np.uint64)
    st[0] = mix(np.uint64(seed) ^ mix(np.uint64(index) * _GOLDEN + np.uint64(1)))
    return st
