"""Counter-based randomness: every draw is a pure function of (seed, purpose, indices).

Actors regenerate the perturbation delta_k of iteration j from (seed, j, k) instead of
receiving it, so only seeds and scalars cross the network, and any actor layout draws the
same numbers (the basis of bit-identical runs for any number of ranks).
"""

from __future__ import annotations

import numpy as np

DIRECTION, ENV, EVAL, INIT, TEST = 0, 1, 2, 3, 4
"""Purposes: separate streams so env seeds never correlate with perturbations."""


def generator(seed: int, purpose: int, *indices: int) -> np.random.Generator:
    words = [seed, purpose, *indices]
    if 0 <= min(words) and max(words) < 2**32:  # the same entropy words as the list, without its slow coercion
        words = np.array(words, dtype=np.uint32)
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(words)))


def direction(seed: int, iteration: int, k: int, size: int) -> np.ndarray:
    """delta_k ~ N(0, I) of iteration j, shape (size,)."""
    return generator(seed, DIRECTION, iteration, k).standard_normal(size)


def directions(seed: int, iteration: int, ks, size: int) -> np.ndarray:
    """Stacked delta_k for direction ids ``ks``, shape (len(ks), size)."""
    out = np.empty((len(ks), size))
    for row, k in zip(out, ks):
        generator(seed, DIRECTION, iteration, int(k)).standard_normal(out=row)
    return out


def env_seed(seed: int, iteration: int, k: int, episode: int) -> int:
    """Env reset seed shared by the + and - candidate of direction k (common random numbers)."""
    return int(generator(seed, ENV, iteration, k, episode).integers(2**31 - 1))


def eval_seed(seed: int, iteration: int, episode: int) -> int:
    return int(generator(seed, EVAL, iteration, episode).integers(2**31 - 1))


def test_seed(seed: int, episode: int) -> int:
    """Env seed of episode e of a stand-alone evaluation (``exarl evaluate --seed``)."""
    return int(generator(seed, TEST, episode).integers(2**31 - 1))
