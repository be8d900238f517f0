"""Small environments for tests, reachable as ``tests.helpers:Name`` entry points."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class DictObsEnv(gym.Env):
    """An env with a Dict observation: exarl must refuse it clearly."""

    observation_space = gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (2,))})
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return {"a": np.zeros(2, dtype=np.float32)}, {}

    def step(self, action):
        return {"a": np.zeros(2, dtype=np.float32)}, 0.0, True, False, {}


class FlakyEnv(gym.Env):
    """Counts to ``length``; reward 1 per step, except NaN on seeds divisible by ``bad_every``.

    ``bad_every = 1`` makes every episode bad.
    """

    observation_space = gym.spaces.Box(-10, 10, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)

    def __init__(self, length: int = 5, bad_every: int = 3):
        self.length, self.bad_every = length, bad_every

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.bad = 0, seed is not None and seed % self.bad_every == 0
        return self.np_random.standard_normal(2), {}

    def step(self, action):
        self.t += 1
        reward = float("nan") if self.bad else 1.0 + float(action[0])
        return self.np_random.standard_normal(2), reward, False, self.t >= self.length, {}


class SeenObsEnv(gym.Env):
    """Observations are a deterministic function of (seed, t); for checking normalizer merges."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)

    def __init__(self, length: int = 4):
        self.length = length

    @staticmethod
    def obs_at(seed: int, t: int) -> np.ndarray:
        return np.array([seed % 97, t, (seed * 7 + t) % 13], dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.seed_, self.t = seed, 0
        return self.obs_at(seed, 0), {}

    def step(self, action):
        self.t += 1
        return self.obs_at(self.seed_, self.t), float(action[0]), False, self.t >= self.length, {}
