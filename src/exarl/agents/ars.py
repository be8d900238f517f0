"""Augmented Random Search (Mania, Guy & Recht 2018, Algorithm 2 — V1/V2, top-b), as ask/tell.

Iteration j: draw delta_k ~ N(0, I) from (seed, j, k), evaluate theta ± sigma·delta_k on the same
env seeds, keep the b directions with the largest max(r+, r-), and step

    theta <- theta + eta / (b·sigma_R) · sum_top (r+_k - r-_k) delta_k,

sigma_R the population std of the 2b kept returns; then eta <- eps·eta, sigma <- eps·sigma.

The agent does no I/O and knows nothing of workflows: ``ask`` describes the candidates (seeds
and scalars only, :class:`~exarl.agents.antithetic.Candidates`), any actor rebuilds their
parameters, ``tell`` takes their results.
"""

from __future__ import annotations

import numpy as np

from exarl import seeding
from exarl.agents.antithetic import AntitheticSearch, Candidates, SearchState
from exarl.agents.settings import ENV_SEEDINGS
from exarl.jobs import Results

ARSState = SearchState
"""ARS's state (the antithetic search state: theta, eta, sigma, iteration, statistics, steps)."""

__all__ = ["ARS", "ARSState", "Candidates", "ENV_SEEDINGS", "Results", "ars_step", "select_top"]


def select_top(r_plus: np.ndarray, r_minus: np.ndarray, b: int) -> np.ndarray:
    """Indices of the b directions with the largest max(r+, r-); ties go to the lower index."""
    score = np.maximum(r_plus, r_minus)
    return np.argsort(-score, kind="stable")[:b]


def ars_step(r_plus: np.ndarray, r_minus: np.ndarray, deltas: np.ndarray, step_size: float) -> np.ndarray:
    """The update eta / (b·sigma_R) · sum (r+ - r-) delta over the kept directions (b, P).

    sigma_R is the population std of the 2b returns; if it is 0 the returns carry no
    information and the step is 0.
    """
    sigma_r = np.concatenate([r_plus, r_minus]).std()
    if sigma_r == 0:
        return np.zeros(deltas.shape[1])
    return step_size / (len(r_plus) * sigma_r) * ((r_plus - r_minus) @ deltas)


class ARS(AntitheticSearch):
    """ARS/PARS: the top ``config.top_directions`` directions, scaled by their returns' std."""

    def step(self, state: SearchState, ks: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, float]:
        kept = select_top(pairs[:, 0], pairs[:, 1], min(self.config.top_directions, len(ks)))
        deltas = seeding.directions(self.seed, state.iteration, ks[kept], len(state.theta))
        step = ars_step(pairs[kept, 0], pairs[kept, 1], deltas, state.step_size)
        return step, float(np.maximum(pairs[kept, 0], pairs[kept, 1]).max())
