"""Run K candidates to the end of their episodes, with one batched policy forward per step."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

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
    env_s: float = 0.0
    """Seconds spent inside the env (reset and steps): the simulation's share of the rollout."""

    def obs_stats(self, keep: np.ndarray | None = None) -> RunningStats:
        """Pooled observation statistics of the candidates in ``keep`` (default all)."""
        keep = slice(None) if keep is None else keep
        return RunningStats.from_sums(float(self.steps[keep].sum()), self.obs_sum[keep].sum(axis=0),
                                      self.obs_sq[keep].sum(axis=0))


def run_episodes(pool: Pool, net: BoundNetwork, head: ActionHead, normalize: ObsNormalizer,
                 seeds: Sequence[int], reward_shift: float = 0.0) -> EpisodeBatch:
    """One episode on each of the first n = len(seeds) copies, copy i driven by candidate i.

    The pool's remaining copies (a last, partial batch) sit the episode out. Recurrent state is
    reset first, so nothing leaks between rollouts.
    """
    k, n = pool.num_envs, len(seeds)
    if not 0 < n <= k:
        raise ValueError(f"{n} seeds for a pool of {k}")
    clock = time.perf_counter
    t0 = clock()
    obs = pool.reset(list(seeds))
    env_s = clock() - t0
    net.reset()
    trace = _Trace(k, obs.shape[1])
    active = np.arange(k) < n
    normalized = np.empty(obs.shape)
    step, count = pool.step, np.count_nonzero
    while True:
        t = trace.next()
        trace.obs[t], trace.active[t] = obs, active
        actions = head(net(normalize(obs, out=normalized)))
        t0 = clock()
        obs, reward, terminated, truncated = step(actions, active)
        env_s += clock() - t0
        trace.rewards[t] = reward
        active = np.greater(active, terminated | truncated)  # active and not done
        if not count(active):
            break
    result = trace.result(reward_shift)
    result.env_s = env_s
    return result


class _Trace:
    """Per-step observations, rewards and active masks, buffered; reduced once at the end."""

    def __init__(self, k: int, dim: int, capacity: int = 256):
        self.t = 0
        self.obs = np.empty((capacity, k, dim))
        """(capacity, K, d) observation before step t."""
        self.rewards = np.empty((capacity, k))
        """(capacity, K) reward of step t."""
        self.active = np.empty((capacity, k), dtype=bool)
        """(capacity, K) whether copy i took step t."""

    def next(self) -> int:
        """The index of the next step's rows (the buffers double when full)."""
        if self.t == len(self.active):
            self.obs, self.rewards, self.active = (
                np.concatenate([a, np.empty_like(a)]) for a in (self.obs, self.rewards, self.active))
        self.t += 1
        return self.t - 1

    def result(self, reward_shift: float) -> EpisodeBatch:
        """Per-candidate sums over time, accumulated strictly in time order (a cumulative sum:
        numpy's pairwise ``sum`` would group terms by the padded length T, so a candidate's
        bits would depend on which other candidates shared its pool)."""
        active = self.active[:self.t]                                          # (T, K)
        obs = np.where(active[:, :, None], self.obs[:self.t], 0.0)             # (T, K, d)
        rewards = np.where(active, self.rewards[:self.t] - reward_shift, 0.0)  # (T, K)
        total = lambda x: np.cumsum(x, axis=0)[-1]  # noqa: E731
        return EpisodeBatch(total(rewards), active.sum(axis=0), total(obs), total(obs**2))
