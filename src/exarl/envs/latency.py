"""A synthetic environment whose step cost and episode length are parameters.

It stands in for an expensive simulation when measuring how workflows scale: a step sleeps
``step_ms`` (or spins, to load a core), and episodes last ``min_length``..``max_length`` steps,
drawn per episode from the reset seed (equal bounds: fixed length). The dynamics are a small
stable linear system with a quadratic cost, so policies do learn on it; only the start state
and the length are random.

With ``step_ms = 0`` it measures the framework's own cost, so the env itself must be nearly
free: a reset seeds by a 64-bit integer hash (SplitMix64) instead of Gymnasium's
``np_random`` (a SeedSequence per reset would cost more than a one-step episode's rollout).
"""

from __future__ import annotations

import numbers
import secrets
import time

import gymnasium as gym
import numpy as np

MASK64 = 2**64 - 1


def mix64(z: int) -> int:
    """SplitMix64: a 64-bit integer hash with good avalanche (counter-based random numbers)."""
    z = (z + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


MAX_DIM = 10_000
"""Largest observation / action size (the coupling matrix is obs_dim x act_dim)."""


def _check_number(name: str, value, low, high, integer: bool = False) -> None:
    """TypeError for a value of the wrong type, ValueError for one outside [low, high] (or NaN)."""
    kinds = numbers.Integral if integer else numbers.Real
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise TypeError(f"{name} = {value!r} must be {'an integer' if integer else 'a number'}")
    if not low <= value <= high:  # False for NaN
        raise ValueError(f"{name} = {value!r} must be in [{low}, {high:,}]")


class LatencyEnv(gym.Env):
    """obs (obs_dim,) in [-1, 1]; action Box(-1, 1, (act_dim,)); reward -|x|^2 - 0.1|a|^2."""

    metadata = {"render_modes": []}

    def __init__(self, step_ms: float = 1.0, min_length: int = 200, max_length: int | None = None,
                 obs_dim: int = 4, act_dim: int = 2, busy: bool = False):
        max_length = min_length if max_length is None else max_length
        _check_number("step_ms", step_ms, 0.0, 60_000.0)
        for name, value, top in (("min_length", min_length, 10**9), ("max_length", max_length, 10**9),
                                 ("obs_dim", obs_dim, MAX_DIM), ("act_dim", act_dim, MAX_DIM)):
            _check_number(name, value, 1, top, integer=True)
        if not isinstance(busy, bool):
            raise TypeError(f"busy = {busy!r} must be true or false")
        if not min_length <= max_length:
            raise ValueError(f"need 1 <= min_length ({min_length}) <= max_length ({max_length})")
        self.step_s, self.busy = step_ms / 1000.0, busy
        self.min_length, self.max_length = min_length, max_length
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (obs_dim,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), dtype=np.float64)
        coupling = np.random.default_rng(12345).standard_normal((obs_dim, act_dim)) / np.sqrt(act_dim)
        self._b = 0.2 * coupling
        self._x = np.zeros(obs_dim)
        self._t, self._length = 0, min_length
        self._key: int | None = None
        self._overslept = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._key = mix64(int(seed) & MASK64)
        elif self._key is None:
            self._key = mix64(secrets.randbits(64))
        else:  # unseeded: the next episode of this env's stream
            self._key = mix64(self._key)
        k, d = self._key, len(self._x)
        unit = [(mix64(k + i) >> 11) * 2.0**-52 - 1.0 for i in range(d)]  # in [-1, 1)
        self._x = 0.8 * np.array(unit)
        self._length = self.min_length + mix64(k + d) % (self.max_length - self.min_length + 1)
        self._t = 0
        return self._x.copy(), {"episode_length": self._length}

    def step(self, action):
        self._cost()
        a = np.asarray(action, dtype=np.float64).clip(-1.0, 1.0)
        reward = -(self._x.dot(self._x) + 0.1 * a.dot(a))
        x = self._b.dot(a)
        x += 0.95 * self._x
        self._x = x.clip(-1.0, 1.0)
        self._t += 1
        return self._x.copy(), float(reward), False, self._t >= self._length, {}

    def _cost(self) -> None:
        """Spend ``step_ms``: spin, or sleep and repay the OS's oversleep on the next steps.

        ``time.sleep`` wakes late (timer slack, a busy core); carrying that debt keeps the
        mean cost of a step at ``step_ms`` however many processes share the cores. Only the
        sleep itself is timed, never the time between steps.
        """
        if self.step_s <= 0:
            return
        if self.busy:
            end = time.perf_counter() + self.step_s
            while time.perf_counter() < end:
                pass
            return
        want = self.step_s - self._overslept
        if want <= 0:
            self._overslept = -want
            return
        start = time.perf_counter()
        time.sleep(want)
        self._overslept = time.perf_counter() - start - want
