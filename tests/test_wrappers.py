"""Pool wrappers (exarl.envs.wrappers) on a Gymnasium env's pool: what each changes, and nothing else."""

import numpy as np

from exarl.envs.latency import LatencyEnv
from exarl.envs.pool import ListPool
from exarl.envs.wrappers import Deviation, SampleHistory, TimeLimit


def _pool(k=2, length=6):
    return ListPool([LatencyEnv(step_ms=0.0, min_length=length, obs_dim=3) for _ in range(k)])


def _episode(pool, seeds=(4, 5)):
    obs, active, out = [pool.reset(list(seeds)).copy()], np.ones(len(seeds), bool), []
    while active.any():
        o, _, terminated, truncated = pool.step(np.full((len(seeds), 2), 0.3), active)
        obs.append(o.copy())
        out.append((terminated.copy(), truncated.copy()))
        active &= ~(terminated | truncated)
    return np.array(obs), out


def test_deviation_is_the_observation_minus_the_first():
    raw, ends = _episode(_pool())
    dev, dev_ends = _episode(Deviation(_pool()))
    np.testing.assert_array_equal(dev, raw - raw[0])
    assert [(a.tolist(), b.tolist()) for a, b in ends] == [(a.tolist(), b.tolist()) for a, b in dev_ends]
    space = Deviation(_pool()).observation_space
    assert (space.low == -2.0).all() and (space.high == 2.0).all()          # the span of the Box(-1, 1) it wraps


def test_history_keeps_the_last_samples_oldest_first():
    raw, _ = _episode(_pool())
    stacked, _ = _episode(SampleHistory(_pool(), 3))
    padded = np.concatenate([raw[:1], raw[:1], raw])                       # the reset's sample fills the window
    for t in range(len(raw)):
        np.testing.assert_array_equal(stacked[t], padded[t:t + 3].transpose(1, 0, 2).reshape(2, 9))


def test_time_limit_truncates_each_copy_by_its_own_steps():
    pool = TimeLimit(_pool(length=50), max_steps=3)
    pool.reset([0, 1])
    for active in ([True, True], [True, False], [True, False]):
        _, _, terminated, truncated = pool.step(np.zeros((2, 2)), np.array(active))
    assert truncated.tolist() == [True, False] and not terminated.any()     # copy 1 has taken one step
    for _ in range(2):
        _, _, _, truncated = pool.step(np.zeros((2, 2)), np.array([False, True]))
    assert truncated[1]
    pool.reset([0, 1])
    assert not pool.step(np.zeros((2, 2)), np.ones(2, bool))[3].any()      # a reset starts the count again
