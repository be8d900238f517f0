"""An actor: owns an env pool and a policy, turns candidate indices into rollout results.

Every workflow runs the same actor on each rank; only how indices reach it differs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from exarl import noise
from exarl.agents.ars import Candidates
from exarl.config import Config, EnvConfig
from exarl.envs import make_pool
from exarl.normalizer import ObsNormalizer
from exarl.policies import ActionHead, Policy, make_policy
from exarl.rollout import run_episodes


@dataclass
class Partial:
    """Results for a subset of candidates (``indices``), mergeable into an iteration's Results.

    Observation statistics travel as per-candidate sums, not as pooled statistics: the learner
    adds them up in candidate order (:func:`exarl.workflows.combine`), which gives the same bits
    however the candidates were split over actors. (Merging pooled per-block statistics would
    not: floating-point addition is not associative.)
    """

    indices: np.ndarray
    """(n,) candidate indices (or evaluation episode ids)."""
    returns: np.ndarray
    """(n,) mean return over the candidate's episodes."""
    steps: np.ndarray
    """(n,) env steps used."""
    obs_sum: np.ndarray
    """(n, obs_dim) sum of the observations each candidate's policy saw."""
    obs_sq: np.ndarray
    """(n, obs_dim) sum of their squares."""
    env_s: float = 0.0
    """Seconds the rollouts spent inside the env (the simulation)."""

    @classmethod
    def of_returns(cls, indices, returns: np.ndarray, obs_dim: int, env_s: float = 0.0) -> Partial:
        """Evaluation results: returns only (evaluation feeds no statistics)."""
        n = len(returns)
        return cls(np.asarray(indices, dtype=np.int64), np.asarray(returns, dtype=np.float64),
                   np.zeros(n, dtype=np.int64), np.zeros((n, obs_dim)), np.zeros((n, obs_dim)), env_s)


def probe_spaces(env: EnvConfig) -> tuple[gym.Space, gym.Space]:
    """Observation and action space of the configured env (builds one copy, checks them)."""
    pool = make_pool(env, 1)
    try:
        return pool.observation_space, pool.action_space
    finally:
        pool.close()


def build_policy(config: Config, obs_space: gym.Space, action_space: gym.Space) -> tuple[Policy, ActionHead]:
    """The configured policy for these spaces, and the head mapping its outputs to actions."""
    head = ActionHead(action_space, config.policy.squash)
    p = config.policy
    policy = make_policy(p.kind, obs_space.shape[0], head.out_dim, p.hidden, p.activation, p.bias)
    return policy, head


class Actor:
    """Runs candidates ``batch`` at a time, every episode of a candidate in the same array step.

    The pool holds ``batch x episodes_per_candidate`` env copies: row ``i·E + e`` is episode e of
    the chunk's candidate i, so scoring each candidate on E episodes (e.g. a grid env's whole
    training case set) is one batched rollout. With ``max_batch`` > ``batch`` the pool grows
    (rebuilt once per new size) when a task of more candidates arrives, up to ``max_batch``: the
    env copies a rollout would leave idle are never built, and their rows never cost a policy
    forward.
    """

    def __init__(self, config: Config, batch: int, comm: Any = None, max_batch: int | None = None):
        self.config, self.comm = config, comm
        self.episodes = config.agent.episodes_per_candidate
        self.pool = make_pool(config.env, batch * self.episodes, comm=comm)
        self.policy, self.head = build_policy(config, self.pool.observation_space, self.pool.action_space)
        self.batch, self.max_batch = batch, max(batch, max_batch or batch)

    @property
    def obs_dim(self) -> int:
        return self.pool.observation_space.shape[0]

    def run(self, candidates: Candidates, indices) -> Partial:
        """Every episode of every candidate in ``indices``; the return is the episode mean."""
        indices = np.asarray(indices, dtype=np.int64)
        self._fit(len(indices))
        n_ep = candidates.episodes
        returns = np.zeros(len(indices))
        steps = np.zeros(len(indices), dtype=np.int64)
        obs_sum = np.zeros((len(indices), self.obs_dim))
        obs_sq = np.zeros((len(indices), self.obs_dim))
        env_s = 0.0
        for start in range(0, len(indices), self.batch):
            chunk = slice(start, start + self.batch)
            idx = indices[chunk]
            n = len(idx)
            net = self._bind(np.repeat(candidates.params(idx), n_ep, axis=0))
            seeds = np.array([candidates.episode_seeds(idx, e) for e in range(n_ep)]).T.reshape(-1)
            out = run_episodes(self.pool, net, self.head, candidates.normalizer, seeds.tolist(),
                               candidates.reward_shift)
            env_s += out.env_s
            rows = lambda a: a[:n * n_ep].reshape(n, n_ep, *a.shape[1:])  # noqa: E731
            for e in range(n_ep):  # summed in episode order: the same bits however rows are pooled
                returns[chunk] += rows(out.returns)[:, e] / n_ep
                steps[chunk] += rows(out.steps)[:, e]
                obs_sum[chunk] += rows(out.obs_sum)[:, e]
                obs_sq[chunk] += rows(out.obs_sq)[:, e]
        return Partial(indices, returns, steps, obs_sum, obs_sq, env_s)

    def evaluate(self, theta: np.ndarray, normalizer: ObsNormalizer, seed: int, iteration: int,
                 episodes: int | range) -> np.ndarray:
        """Returns of theta itself, no reward shift; feeds no normalizer (env seconds: ``last_env_s``).

        ``episodes``: a count (episodes 0..n-1) or the range of episode ids to run (a workflow
        splits one evaluation over actors); episode e always starts from the same seed (seed e
        itself under ``agent.env_seeds = "fixed"``: the training set).
        """
        ids_all = range(episodes) if isinstance(episodes, int) else episodes
        self._fit(-(-len(ids_all) // self.episodes))
        fixed = self.config.agent.env_seeds == "fixed"
        returns, self.last_env_s = [], 0.0
        for start in range(0, len(ids_all), self.pool.num_envs):
            ids = ids_all[start:start + self.pool.num_envs]
            net = self._bind(np.repeat(theta[None], len(ids), axis=0))
            seeds = list(ids) if fixed else [noise.eval_seed(seed, iteration, e) for e in ids]
            out = run_episodes(self.pool, net, self.head, normalizer, seeds)
            self.last_env_s += out.env_s
            returns.extend(out.returns[:len(ids)])
        return np.array(returns)

    def _fit(self, n: int) -> None:
        """Grow the pool towards ``n`` candidates (never past ``max_batch``)."""
        size = min(n, self.max_batch)
        if size > self.batch:
            self.pool.close()
            self.pool = make_pool(self.config.env, size * self.episodes, comm=self.comm)
            self.batch = size

    def _bind(self, params: np.ndarray):
        """Bind params, padded to the pool size by repeating the last row."""
        k = self.pool.num_envs
        if len(params) < k:
            params = np.concatenate([params, np.repeat(params[-1:], k - len(params), axis=0)])
        return self.policy.bind(params)

    def close(self) -> None:
        self.pool.close()
