"""K copies of an environment stepped together, so the policy forward is one batched call.

A :class:`Pool` is the one interface rollouts use. ``reset(seeds)`` starts up to K episodes,
each a pure function of its seed; ``step(actions, active)`` advances the episodes flagged
active and reports per copy the reward and, apart as Gymnasium's vector API does, whether the
episode terminated or was truncated. A batched simulator implements the interface directly (all K
in one array step); :class:`ListPool` adapts K ordinary Gymnasium envs; :mod:`exarl.envs.wrappers`
wraps either.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import gymnasium as gym
import numpy as np


class Pool(Protocol):
    num_envs: int
    observation_space: gym.Space
    action_space: gym.Space

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start one episode on each of the first n = len(seeds) <= K copies; observations (K, obs_dim).

        The other copies sit this episode out (never stepped; their rows are unspecified)."""

    def step(self, actions: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step the active copies: (obs (K, obs_dim), reward (K,), terminated (K,) bool, truncated (K,) bool).

        Entries of inactive copies are unspecified and ignored by the caller."""

    def close(self) -> None: ...


class ListPool:
    """K Gymnasium envs; only active copies are stepped.

    A copy whose only wrappers are Gymnasium's bookkeeping (time limit, call-order and API checks)
    is stepped directly from its second episode on, its time limit counted here: the same
    transitions without three Python calls per step (the first episode keeps the checks)."""

    def __init__(self, envs: Sequence[gym.Env]):
        self.envs = list(envs)
        k = self.num_envs = len(self.envs)
        self.observation_space = self.envs[0].observation_space
        self.action_space = self.envs[0].action_space
        dim = self.observation_space.shape[0] if self.observation_space.shape else 0
        self._obs = np.zeros((k, dim))
        self._reward = np.zeros(k)
        self._terminated = np.zeros(k, dtype=bool)
        self._truncated = np.zeros(k, dtype=bool)
        self._bare = [_bare(env) for env in self.envs]
        self._step = [env.step for env in self.envs]
        self._elapsed = [0] * k
        self._limit = [math.inf] * k

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        for i, (env, seed) in enumerate(zip(self.envs[:len(seeds)], seeds, strict=True)):
            self._obs[i] = env.reset(seed=int(seed))[0]
            self._elapsed[i] = 0
        self._terminated[:] = self._truncated[:] = False
        return self._obs

    def step(self, actions: np.ndarray, active: np.ndarray):
        obs, reward, terminated, truncated = self._obs, self._reward, self._terminated, self._truncated
        elapsed, limit, step = self._elapsed, self._limit, self._step
        for i in np.flatnonzero(active).tolist():
            o, r, ended, cut, _ = step[i](actions[i])
            elapsed[i] += 1
            cut = cut or elapsed[i] >= limit[i]
            obs[i], reward[i], terminated[i], truncated[i] = o, r, ended, cut
            if (ended or cut) and self._bare[i] is not None:  # from the next episode on: direct steps
                step[i], limit[i] = self._bare[i]
                self._bare[i] = None
        return obs, reward, terminated, truncated

    def close(self) -> None:
        for env in self.envs:
            env.close()


_BOOKKEEPING = (gym.wrappers.TimeLimit, gym.wrappers.OrderEnforcing, gym.wrappers.PassiveEnvChecker)


def _bare(env: gym.Env) -> tuple[Callable, float] | None:
    """(the innermost env's step, the time limit or inf) if every wrapper of ``env`` is bookkeeping, else None."""
    limit = math.inf
    while isinstance(env, gym.Wrapper):
        if type(env) not in _BOOKKEEPING:
            return None
        if isinstance(env, gym.wrappers.TimeLimit):
            limit = min(limit, env._max_episode_steps)
        env = env.env
    return env.step, limit
