"""exarl/Latency-v0: seeded episode lengths and a mean step cost of exactly step_ms."""

import numpy as np
import pytest

from exarl.envs import latency
from exarl.envs.latency import LatencyEnv


class LateClock:
    """A fake clock whose sleeps always overrun by ``late`` seconds."""

    def __init__(self, late: float):
        self.now, self.late, self.requests = 0.0, late, []

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.requests.append(seconds)
        self.now += seconds + self.late


def test_lengths_follow_the_reset_seed():
    env = LatencyEnv(step_ms=0.0, min_length=3, max_length=9)
    lengths = []
    for seed in range(20):
        env.reset(seed=seed)
        steps, done = 0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(np.ones(2))
            assert np.isfinite(reward)
            steps += 1
            done = terminated or truncated
        lengths.append(steps)
    assert min(lengths) >= 3 and max(lengths) <= 9 and len(set(lengths)) > 1
    again = LatencyEnv(step_ms=0.0, min_length=3, max_length=9)
    assert again.reset(seed=7)[1] == env.reset(seed=7)[1]


@pytest.mark.parametrize("late_ms", [0.3, 2.5])
def test_oversleep_is_repaid_on_later_steps(monkeypatch, late_ms):
    clock = LateClock(late_ms / 1000)
    monkeypatch.setattr(latency, "time", clock)
    env = LatencyEnv(step_ms=1.0, min_length=1000)
    env.reset(seed=0)
    for _ in range(1000):
        env.step(np.zeros(2))
    assert clock.now == pytest.approx(1.0, abs=late_ms / 1000 + 1e-3)  # 1000 steps cost 1 s, not 1000 x (1 ms + late)
    assert all(0 < s <= 1e-3 for s in clock.requests)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="step_ms"):
        LatencyEnv(step_ms=-1)
    with pytest.raises(ValueError, match="min_length"):
        LatencyEnv(min_length=5, max_length=2)
