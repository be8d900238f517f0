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


class CountedEnv(gym.Env):
    """A short episode of random observations; ``built`` counts the copies constructed in this process."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)
    built = 0

    def __init__(self, length: int = 5):
        CountedEnv.built += 1
        self.length = length

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.standard_normal(2), {}

    def step(self, action):
        self.t += 1
        return self.np_random.standard_normal(2), float(action[0]), False, self.t >= self.length, {}


def _world_rank() -> int:
    import os

    return int(os.environ.get("PMI_RANK", os.environ.get("OMPI_COMM_WORLD_RANK", "0")))


class GroupEnv(gym.Env):
    """An env computed by a group of ranks: every reset and step allreduces (group rank + 1)
    over ``comm``; the sum is observation entry 1 (1 without a communicator). A group whose
    ranks do not step together deadlocks, which the MPI tests would see as a timeout."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)

    def __init__(self, comm=None, length: int = 6):
        self.comm, self.length = comm, length

    def _obs(self) -> np.ndarray:
        value = 1.0 if self.comm is None else float(self.comm.allreduce(self.comm.Get_rank() + 1))
        return np.array([self.t + self.np_random.uniform(), value])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), float(action[0]) - 0.1 * self.t, False, self.t >= self.length, {}


class FailingEnv(gym.Env):
    """On world rank ``fail_rank``, the ``fail_at``-th reset raises (``mode = "raise"``),
    hangs (``"hang"``) or kills the process (``"die"``); elsewhere a short deterministic episode."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)
    resets = 0

    def __init__(self, fail_rank: int = 1, fail_at: int = 20, mode: str = "raise", length: int = 5):
        self.fail_rank, self.fail_at, self.mode, self.length = fail_rank, fail_at, mode, length

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        FailingEnv.resets += 1
        if _world_rank() == self.fail_rank and FailingEnv.resets == self.fail_at:
            if self.mode == "raise":
                raise RuntimeError(f"simulated failure at reset {self.fail_at}")
            if self.mode == "hang":
                import time

                time.sleep(3600)
            import os
            import signal

            os.kill(os.getpid(), signal.SIGKILL)
        self.t = 0
        return self.np_random.standard_normal(2), {}

    def step(self, action):
        self.t += 1
        return self.np_random.standard_normal(2), float(action[0]), False, self.t >= self.length, {}


class JitterEnv(gym.Env):
    """Deterministic episodes (length and observations from the seed) whose steps take a random
    0..``max_ms`` of wall time (unseeded): results must not depend on which actor finishes first."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float64)

    def __init__(self, max_ms: float = 1.0, min_length: int = 2, max_length: int = 12):
        self.max_s, self.min_length, self.max_length = max_ms / 1000, min_length, max_length
        self._clock = np.random.default_rng()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.length = 0, int(self.np_random.integers(self.min_length, self.max_length + 1))
        return self.np_random.standard_normal(2), {}

    def step(self, action):
        import time

        time.sleep(self._clock.uniform(0, self.max_s))
        self.t += 1
        reward = float(action[0]) - float(self.np_random.uniform())
        return self.np_random.standard_normal(2), reward, False, self.t >= self.length, {}


# -- a third agent, for the protocol tests: its own job spec, nothing shared with ARS/ES -----------
class RowsSpec:
    """A job spec that ships its candidates' parameter vectors themselves (rows of a matrix), and
    gives candidate c env seed 1000 + c in every episode."""

    unit = 1
    episodes = 1
    reward_shift = 0.0

    def __init__(self, iteration: int, rows: np.ndarray, normalizer):
        self.iteration, self.rows, self.normalizer = iteration, np.asarray(rows, dtype=np.float64), normalizer

    @property
    def size(self) -> int:
        return len(self.rows)

    def params(self, indices):
        return self.rows[np.asarray(indices, dtype=np.int64)]

    def episode_seeds(self, indices, episode):
        return [1000 + int(c) for c in indices]

    def advance(self, a):
        return RowsSpec(self.iteration + a, self.rows, self.normalizer)

    MAX_ROWS = 8

    @classmethod
    def packed_size(cls, n_params, obs_dim):
        return 2 + cls.MAX_ROWS * n_params + 2 * obs_dim

    def pack(self, out):
        out[:2].view(np.int64)[:] = self.iteration, self.size
        n = self.rows.size
        out[2:2 + n] = self.rows.ravel()
        d = len(self.normalizer.mean)
        out[2 + n:2 + n + 2 * d] = np.concatenate([self.normalizer.mean, self.normalizer.inv_std])

    @classmethod
    def unpack(cls, buf, n_params, obs_dim):
        from exarl.normalizer import ObsNormalizer

        iteration, size = buf[:2].view(np.int64).tolist()
        n = size * n_params
        rows = buf[2:2 + n].reshape(size, n_params).copy()
        rest = buf[2 + n:2 + n + 2 * obs_dim]
        return cls(iteration, rows, ObsNormalizer(rest[:obs_dim].copy(), rest[obs_dim:].copy()))


class BestRow:
    """Keeps the best of a fixed set of parameter vectors: ask offers them all, tell keeps the winner."""

    spec_type = RowsSpec

    def __init__(self, rows: np.ndarray):
        self.rows = np.asarray(rows, dtype=np.float64)

    @property
    def size(self) -> int:
        return len(self.rows)

    def init(self, theta0, obs_dim):
        from exarl.normalizer import ObsNormalizer

        return {"iteration": 0, "best": None, "normalizer": ObsNormalizer.identity(obs_dim)}

    def ask(self, state):
        return RowsSpec(state["iteration"], self.rows, state["normalizer"])

    def tell(self, state, spec, results):
        best = int(np.nanargmax(results.returns))
        return {**state, "iteration": state["iteration"] + 1, "best": best}, {"return_max": results.returns[best]}

    def normalizer(self, state):
        return state["normalizer"]
