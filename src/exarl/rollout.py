"""Run K candidates to the end of their episodes, with one batched policy forward per step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from exarl.envs.pool import Pool
from exarl.normalizer import ObsNormalizer, RunningStats
from exarl.policies import ActionHead, BoundNetwork


@dataclass
class EpisodeBatch:
    """Outcome of one episode per candidate."""

    returns: np.ndarray
    """(K,) sum of rewards (minus the reward shift per step)."""
    steps: np.ndarray
    """(K,) episode lengths."""
    obs_sum: np.ndarray
    """(K, obs_dim) sum of the observations each candidate's policy saw."""
    obs_sq: np.ndarray
    """(K, obs_dim) sum of their squares."""

    def obs_stats(self, keep: np.ndarray | None = None) -> RunningStats:
        """Pooled observation statistics of the candidates in ``keep`` (default all)."""
        keep = slice(None) if keep is None else keep
        return RunningStats.from_sums(float(self.steps[keep].sum()), self.obs_sum[keep].sum(axis=0),
                                      self.obs_sq[keep].sum(axis=0))


def run_episodes(pool: Pool, net: BoundNetwork, head: ActionHead, normalize: ObsNormalizer,
                 seeds: Sequence[int], reward_shift: float = 0.0) -> EpisodeBatch:
    """One episode on each of the first n = len(seeds) copies, copy i driven by candidate i.

    The pool's remaining copies (a last, partial batch) are reset with a repeated seed but never
    stepped. Recurrent state is reset first, so nothing leaks between rollouts.
    """
    k, n = pool.num_envs, len(seeds)
    if not 0 < n <= k:
        raise ValueError(f"{n} seeds for a pool of {k}")
    obs = pool.reset(list(seeds) + [seeds[-1]] * (k - n))
    net.reset()
    dim = obs.shape[1]
    returns, steps = np.zeros(k), np.zeros(k, dtype=np.int64)
    obs_sum, obs_sq = np.zeros((k, dim)), np.zeros((k, dim))
    active = np.arange(k) < n
    while active.any():
        obs_sum[active] += obs[active]
        obs_sq[active] += obs[active] ** 2
        actions = head(net(normalize(obs)))
        obs, reward, done = pool.step(actions, active)
        returns[active] += reward[active] - reward_shift
        steps[active] += 1
        active &= ~done
    return EpisodeBatch(returns, steps, obs_sum, obs_sq)
