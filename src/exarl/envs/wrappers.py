"""Wrappers of a :class:`~exarl.envs.pool.Pool`, composed as Gymnasium's wrappers are: each
keeps one piece of bookkeeping (a window of past samples, deviations from where an episode
started, a time limit) out of the env that simulates.

An observation of the wrapped pool is one or more *samples* of ``sample_size`` values each,
oldest first (a Gymnasium env's observation is one sample; the grid env's, every sample it
took during a control step). ``reset`` passes its arguments through, so a pool's own reset
options (the grid env's ``scenarios=``) keep working under any wrapper.

>>> import numpy as np
>>> from exarl.envs.latency import LatencyEnv
>>> from exarl.envs.pool import ListPool
>>> pool = TimeLimit(SampleHistory(ListPool([LatencyEnv(step_ms=0.0, obs_dim=2)]), 3), max_steps=2)
>>> pool.observation_space.shape
(6,)
>>> first = pool.reset([7])[0]
>>> bool((first[:2] == first[4:]).all())            # every slot the reset's observation
True
>>> obs, _, _, truncated = pool.step(np.zeros((1, 2)), np.ones(1, bool))
>>> bool((obs[0, :4] == first[2:]).all()), truncated.tolist()   # shifted by one sample
(True, [False])
>>> pool.step(np.zeros((1, 2)), np.ones(1, bool))[3].tolist()   # two steps: truncated
[True]
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class PoolWrapper:
    """A pool around ``pool``: spaces, reset and step pass through unless a subclass changes them."""

    def __init__(self, pool):
        self.pool = pool
        self.num_envs = pool.num_envs
        self.observation_space, self.action_space = pool.observation_space, pool.action_space

    @property
    def unwrapped(self):
        """The innermost pool (the simulating env and its attributes)."""
        return getattr(self.pool, "unwrapped", self.pool)

    def reset(self, *args, **kwargs) -> np.ndarray:
        return self.pool.reset(*args, **kwargs)

    def step(self, actions: np.ndarray, active: np.ndarray):
        return self.pool.step(actions, active)

    def close(self) -> None:
        self.pool.close()


class _ObservationWrapper(PoolWrapper):
    """Changes observations only: ``first`` at reset, ``observation`` after each step."""

    def reset(self, *args, **kwargs) -> np.ndarray:
        return self.first(self.pool.reset(*args, **kwargs))

    def step(self, actions: np.ndarray, active: np.ndarray):
        obs, reward, terminated, truncated = self.pool.step(actions, active)
        return self.observation(obs), reward, terminated, truncated

    def first(self, obs: np.ndarray) -> np.ndarray:
        return self.observation(obs)


def _sample_bounds(space: gym.spaces.Box, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (size,) of one sample of a Box observing whole samples."""
    return space.low[-size:], space.high[-size:]


class SampleHistory(_ObservationWrapper):
    """Observe the last ``n`` samples, oldest first; at reset every slot holds the reset's last sample.

    Observations (K, n·sample_size)."""

    def __init__(self, pool, n: int, sample_size: int | None = None):
        super().__init__(pool)
        size = sample_size or pool.observation_space.shape[0]
        low, high = _sample_bounds(pool.observation_space, size)
        self.n, self.size = n, size
        self.observation_space = gym.spaces.Box(np.tile(low, n), np.tile(high, n), dtype=pool.observation_space.dtype)
        self._window = np.zeros((pool.num_envs, n, size))

    def first(self, obs: np.ndarray) -> np.ndarray:
        self._window[:] = obs[:, None, -self.size:]
        return self._window.reshape(self.num_envs, -1).copy()

    def observation(self, obs: np.ndarray) -> np.ndarray:
        samples = obs.reshape(self.num_envs, -1, self.size)
        self._window = np.concatenate([self._window, samples], axis=1)[:, -self.n:]
        return self._window.reshape(self.num_envs, -1).copy()


class Deviation(_ObservationWrapper):
    """Observe each sample minus the episode's first (the reset's last sample): zeros until
    something changes, e.g. at a grid's operating point before its fault."""

    def __init__(self, pool, sample_size: int | None = None):
        super().__init__(pool)
        space = pool.observation_space
        size = sample_size or space.shape[0]
        low, high = _sample_bounds(space, size)
        span = np.tile(high - low, space.shape[0] // size)
        self.size = size
        self.observation_space = gym.spaces.Box(-span, span, dtype=space.dtype)
        self._origin = np.zeros((pool.num_envs, 1, size))

    def first(self, obs: np.ndarray) -> np.ndarray:
        self._origin = obs[:, None, -self.size:].copy()
        return self.observation(obs)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        return (obs.reshape(self.num_envs, -1, self.size) - self._origin).reshape(self.num_envs, -1)


class TimeLimit(PoolWrapper):
    """Truncate each copy's episode once it has taken ``max_steps`` steps (Gymnasium's TimeLimit, per copy)."""

    def __init__(self, pool, max_steps: int):
        super().__init__(pool)
        self.max_steps = max_steps
        self._elapsed = np.zeros(pool.num_envs, int)

    def reset(self, *args, **kwargs) -> np.ndarray:
        self._elapsed[:] = 0
        return self.pool.reset(*args, **kwargs)

    def step(self, actions: np.ndarray, active: np.ndarray):
        obs, reward, terminated, truncated = self.pool.step(actions, active)
        self._elapsed += np.asarray(active, bool)
        return obs, reward, terminated, truncated | (self._elapsed >= self.max_steps)
