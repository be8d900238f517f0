"""Workflows move candidates to actors and results back; the agent does all the math.

A workflow has ``evaluate(candidates) -> Results`` (the 2N training rollouts of one iteration)
and ``evaluate_policy(theta, normalizer, seed, iteration, episodes) -> returns``.
"""

from __future__ import annotations

from typing import Protocol, Sequence

import numpy as np

from exarl.actor import Partial
from exarl.agents.ars import Candidates, Results
from exarl.normalizer import ObsNormalizer, RunningStats


class Workflow(Protocol):
    def evaluate(self, candidates: Candidates) -> Results: ...

    def evaluate_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, seed: int, iteration: int,
                        episodes: int) -> np.ndarray: ...

    def close(self) -> None: ...


def combine(partials: Sequence[Partial], size: int, obs_dim: int) -> Results:
    """Results in candidate order from partial results, however the candidates were split.

    The per-candidate observation sums are laid out in candidate order and reduced once, so
    the statistics are bit-identical for any split (any number of actors, any task size).
    Candidates with a non-finite return or observation sum feed no statistics. A candidate
    no partial covers has return NaN.
    """
    returns = np.full(size, np.nan)
    steps = np.zeros(size, dtype=np.int64)
    obs_sum = np.zeros((size, obs_dim))
    obs_sq = np.zeros((size, obs_dim))
    for part in partials:
        returns[part.indices] = part.returns
        steps[part.indices] = part.steps
        obs_sum[part.indices] = part.obs_sum
        obs_sq[part.indices] = part.obs_sq
    keep = np.isfinite(returns) & np.isfinite(obs_sum).all(axis=1) & np.isfinite(obs_sq).all(axis=1)
    stats = RunningStats.from_sums(float(steps[keep].sum()), obs_sum[keep].sum(axis=0), obs_sq[keep].sum(axis=0))
    return Results(returns, steps, stats)


def blocks(n: int, parts: int) -> list[np.ndarray]:
    """Split range(n) into ``parts`` contiguous blocks, sizes differing by at most one (the
    first n mod parts blocks one longer, as ``np.array_split``)."""
    size, longer = divmod(n, parts)
    starts = [a * size + min(a, longer) for a in range(parts + 1)]
    return [np.arange(starts[a], starts[a + 1], dtype=np.int64) for a in range(parts)]
