"""An actor: owns an env pool and a policy, turns a job spec's candidate indices into results.

Every workflow runs the same actor on each rank; only how indices reach it differs. The actor
runs any :class:`~exarl.jobs.JobSpec` -- an agent's training candidates or an evaluation of
theta (:class:`~exarl.jobs.EvalSpec`) -- and knows nothing of the agent behind it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from exarl.envs import Pool
from exarl.jobs import JobSpec, Partial
from exarl.policies import ActionHead, Policy
from exarl.rollout import run_episodes


class Actor:
    """Runs candidates ``batch`` at a time, every episode of a candidate in the same array step.

    ``pool`` holds ``batch x episodes`` env copies (``episodes`` per candidate): row ``i·E + e``
    is episode e of the chunk's candidate i, so scoring each candidate on E episodes (e.g. a grid
    env's whole training case set) is one batched rollout. With ``max_batch`` > ``batch`` the pool
    grows (``pools(n)`` builds one of n copies, once per new size) when a task of more candidates
    arrives, up to ``max_batch``: the env copies a rollout would leave idle are never built, and
    their rows never cost a policy forward. ``policy`` and ``head`` are the run's, for the pool's
    spaces.
    """

    def __init__(self, pool: Pool, policy: Policy, head: ActionHead, episodes: int,
                 pools: Callable[[int], Pool] | None = None, max_batch: int | None = None):
        self.pool, self.policy, self.head, self.episodes, self.pools = pool, policy, head, episodes, pools
        self.batch = pool.num_envs // episodes
        self.max_batch = max(self.batch, max_batch or self.batch) if pools else self.batch

    @property
    def obs_dim(self) -> int:
        return self.pool.observation_space.shape[0]

    def run(self, spec: JobSpec, indices) -> Partial:
        """Every episode of every candidate in ``indices``; the return is the episode mean.

        Candidates run ``pool size // spec.episodes`` at a time (``batch`` for training, all the
        pool's copies for one-episode evaluation candidates)."""
        indices = np.asarray(indices, dtype=np.int64)
        n_ep = spec.episodes
        self._fit(-(-len(indices) * n_ep // self.episodes))
        returns = np.zeros(len(indices))
        steps = np.zeros(len(indices), dtype=np.int64)
        obs_sum = np.zeros((len(indices), self.obs_dim))
        obs_sq = np.zeros((len(indices), self.obs_dim))
        env_s = 0.0
        per_chunk = max(1, self.pool.num_envs // n_ep)
        for start in range(0, len(indices), per_chunk):
            chunk = slice(start, start + per_chunk)
            idx = indices[chunk]
            n = len(idx)
            net = self._bind(np.repeat(spec.params(idx), n_ep, axis=0))
            seeds = np.array([spec.episode_seeds(idx, e) for e in range(n_ep)]).T.reshape(-1)
            out = run_episodes(self.pool, net, self.head, spec.normalizer, seeds.tolist(), spec.reward_shift)
            env_s += out.env_s
            ret, stp, osum, osq = (a[:n * n_ep].reshape(n, n_ep, *a.shape[1:])  # (candidate, episode, ...)
                                   for a in (out.returns, out.steps, out.obs_sum, out.obs_sq))
            for e in range(n_ep):  # summed in episode order: the same bits however rows are pooled
                returns[chunk] += ret[:, e] / n_ep
                steps[chunk] += stp[:, e]
                obs_sum[chunk] += osum[:, e]
                obs_sq[chunk] += osq[:, e]
        return Partial(indices, returns, steps, obs_sum, obs_sq, env_s)

    def _fit(self, n: int) -> None:
        """Grow the pool towards ``n`` candidates (never past ``max_batch``)."""
        size = min(n, self.max_batch)
        if size > self.batch:
            self.pool.close()
            self.pool = self.pools(size * self.episodes)
            self.batch = size

    def _bind(self, params: np.ndarray):
        """Bind params, padded to the pool size by repeating the last row."""
        k = self.pool.num_envs
        if len(params) < k:
            params = np.concatenate([params, np.repeat(params[-1:], k - len(params), axis=0)])
        return self.policy.bind(params)

    def close(self) -> None:
        self.pool.close()
