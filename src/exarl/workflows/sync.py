"""sync: bulk-synchronous rounds; all 2N candidates of an iteration, then the update.

In process (one actor) it is the serial algorithm; the MPI version splits the candidates in
contiguous blocks over the ranks and is bit-identical for any number of ranks.
"""

from __future__ import annotations

import numpy as np

from exarl.actor import Actor
from exarl.agents.ars import Candidates, Results
from exarl.normalizer import ObsNormalizer
from exarl.workflows import combine


class LocalSync:
    """The in-process workflow: one actor runs every candidate, ``batch`` at a time."""

    def __init__(self, actor: Actor):
        self.actor = actor

    def evaluate(self, candidates: Candidates) -> Results:
        part = self.actor.run(candidates, np.arange(candidates.size))
        return combine([part], candidates.size, self.actor.obs_dim)

    def evaluate_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, seed: int, iteration: int,
                        episodes: int) -> np.ndarray:
        return self.actor.evaluate(theta, normalizer, seed, iteration, episodes)

    def close(self) -> None:
        self.actor.close()
