"""A tiny explicit PRNG (xorshift64*) shared bit-for-bit by the numba kernels and the Python reference.

The state is a ``uint64[1]`` numpy array so a compiled kernel can advance it in place; :class:`XorShift64Star`
wraps the same array for the readable per-step classes. Both produce the identical stream, which is what lets
``tests/core`` compare whole trajectories of the kernel and the reference (STYLE.md, convention 6).

Draws used by the learners, in this order per action selection:
``explore(epsilon)`` (exploration test, ``uniform < epsilon`` done in integers), then either ``action()``
(uniform of 4, top two bits) or, when the greedy maximum is tied between ``k`` actions, ``randint(k)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MASK64", "XorShift64Star", "child_seed", "rng_state_from_seed"]

MASK64 = (1 << 64) - 1
_MULT = 0x2545F4914F6CDD1D
_INV_2_53 = 1.0 / 9007199254740992.0


def child_seed(root: int, *key: int) -> np.random.SeedSequence:
    """The seed of one session (or stream) of a run: ``SeedSequence(root, spawn_key=key)``.

    The one seed derivation of every experiment runner: it equals ``SeedSequence(root).spawn(n)[k]`` for
    ``key == (k,)`` (and nested spawns for longer keys), so session ``k`` gets the same numbers whatever the
    number of sessions, workers or machines.
    """
    return np.random.SeedSequence(int(root), spawn_key=tuple(int(k) for k in key))


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & MASK64
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def rng_state_from_seed(seed) -> np.ndarray:
    """A fresh non-zero ``uint64[1]`` xorshift64* state from an int or a :class:`numpy.random.SeedSequence`."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    word = int(ss.generate_state(1, dtype=np.uint64)[0])
    x = _splitmix64(word)
    if x == 0:  # xorshift must never be zero
        x = 0x9E3779B97F4A7C15
    return np.array([x], dtype=np.uint64)


class XorShift64Star:
    """Pure-Python xorshift64* over a shared ``uint64[1]`` state array (same stream as ``kernels.next_u64``)."""

    def __init__(self, state: np.ndarray):
        if state.dtype != np.uint64 or state.shape != (1,):
            raise ValueError("state must be a uint64[1] array")
        self.state = state

    def next_u64(self) -> int:
        """Advance and return the next 64-bit output."""
        x = int(self.state[0])
        x ^= x >> 12
        x ^= (x << 25) & MASK64
        x ^= x >> 27
        self.state[0] = x
        return (x * _MULT) & MASK64

    def uniform(self) -> float:
        """A float in [0, 1) with 53 random bits."""
        return (self.next_u64() >> 11) * _INV_2_53

    def explore(self, epsilon: float) -> bool:
        """The exploration test of Eq. (10) as the kernels do it: ``(u64 >> 11) < floor(ε 2**53)``."""
        return (self.next_u64() >> 11) < int(epsilon * 9007199254740992.0)

    def action(self) -> int:
        """A uniformly random action in {0, 1, 2, 3} (the top two bits)."""
        return self.next_u64() >> 62

    def randint(self, n: int) -> int:
        """An integer in [0, n) by multiply-shift of the high 32 bits (n < 2**32; bias < n / 2**32)."""
        return ((self.next_u64() >> 32) * n) >> 32
