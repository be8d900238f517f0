"""A basic evolution strategy in the style of OpenAI-ES (Salimans et al. 2017), as ask/tell.

Iteration j evaluates the same antithetic candidates as ARS, theta ± sigma·delta_k (k < N, same
seeds, same env seeding), but uses all 2N of them, shaped: every return is replaced by its
centered rank u in [-0.5, 0.5] (ties share their mean rank), and

    theta <- theta + eta / (2N·sigma) · sum_k (u+_k - u-_k) delta_k,

a plain gradient step on the shaped fitness (OpenAI-ES uses Adam; this is its SGD form); then
eta <- eps·eta, sigma <- eps·sigma. Ranks make the step independent of the returns' scale.
A direction with a non-finite return is left out, and N counts the valid ones. ``agent.kind =
"es"`` selects it; ``agent.top_directions`` is not used.
"""

from __future__ import annotations

import numpy as np

from exarl import seeding
from exarl.agents.antithetic import AntitheticSearch, SearchState


def centered_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of ``x`` scaled to [-0.5, 0.5] (lowest -0.5, highest 0.5); equal values share their
    mean rank. ``x`` of one value gives 0."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2:
        return np.zeros(len(x))
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    first = np.cumsum(counts) - counts  # rank of the first of each group of equal values
    return (first + (counts - 1) / 2)[inverse] / (len(x) - 1) - 0.5


def es_step(u_plus: np.ndarray, u_minus: np.ndarray, deltas: np.ndarray, step_size: float,
            sigma: float) -> np.ndarray:
    """The update eta / (2n·sigma) · sum (u+ - u-) delta over n directions (n, P)."""
    return step_size / (2 * len(u_plus) * sigma) * ((u_plus - u_minus) @ deltas)


class ES(AntitheticSearch):
    """OpenAI-ES-style antithetic ES with centered-rank fitness shaping (see the module docstring)."""

    def step(self, state: SearchState, ks: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, float]:
        u = centered_ranks(pairs.ravel()).reshape(pairs.shape)
        deltas = seeding.directions(self.seed, state.iteration, ks, len(state.theta))
        return es_step(u[:, 0], u[:, 1], deltas, state.step_size, state.noise), float(pairs.max())
