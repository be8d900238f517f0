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
    """Results in candidate order from partial results; the stats merge in candidate order."""
    returns = np.full(size, np.nan)
    steps = np.zeros(size, dtype=np.int64)
    stats = RunningStats.empty(obs_dim)
    for part in sorted(partials, key=lambda p: int(p.indices[0]) if len(p.indices) else -1):
        returns[part.indices] = part.returns
        steps[part.indices] = part.steps
        stats = stats.merge(part.obs_stats)
    return Results(returns, steps, stats)


def blocks(n: int, parts: int) -> list[np.ndarray]:
    """Split range(n) into ``parts`` contiguous blocks, sizes differing by at most one."""
    return [np.asarray(b, dtype=np.int64) for b in np.array_split(np.arange(n), parts)]
