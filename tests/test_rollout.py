"""Rollouts: one episode per copy, masking of finished copies, bit-identical for any pool size."""

import numpy as np
import pytest

from exarl.envs import EnvConfig, make_pool
from exarl.normalizer import ObsNormalizer
from exarl.policies import ActionHead, make_policy
from exarl.rollout import run_episodes


def _returns(pool_size: int, kind: str, env: EnvConfig, n: int = 6):
    pool = make_pool(env, pool_size)
    head = ActionHead(pool.action_space)
    obs_dim = pool.observation_space.shape[0]
    policy = make_policy(kind, obs_dim, head.out_dim, [8])
    params = np.random.default_rng(0).normal(0, 0.5, (n, policy.n_params))
    returns, steps, obs_sum = [], [], []
    for start in range(0, n, pool_size):
        ids = list(range(start, min(start + pool_size, n)))
        rows = params[ids + [ids[-1]] * (pool_size - len(ids))]
        out = run_episodes(pool, policy.bind(rows), head, ObsNormalizer.identity(obs_dim), ids)
        returns += list(out.returns[:len(ids)])
        steps += list(out.steps[:len(ids)])
        obs_sum += list(out.obs_sum[:len(ids)])
    return np.array(returns), np.array(steps), np.array(obs_sum)


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
@pytest.mark.parametrize("env", [EnvConfig("Pendulum-v1", max_episode_steps=40), EnvConfig("CartPole-v1"),
                                 EnvConfig("tests.helpers:JitterEnv", {"max_ms": 0.0, "min_length": 3,
                                                                       "max_length": 30})])
def test_results_do_not_depend_on_pool_size(kind, env):
    """Same bits for a candidate whichever pool (size, neighbours, padded length) it ran in."""
    one, four, six = (_returns(k, kind, env) for k in (1, 4, 6))
    for a, b in [(one, six), (four, six)]:
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_finished_copies_stop_counting():
    # CartPole episodes end at different times: steps differ, and returns equal steps (reward 1)
    returns, steps, _ = _returns(6, "mlp", EnvConfig("CartPole-v1"))
    assert len(set(steps.tolist())) > 1
    np.testing.assert_array_equal(returns, steps)


def test_an_actor_pool_grows_with_its_tasks_and_gives_the_same_results():
    from exarl.agents.ars import ARS
    from exarl.config import load_config
    from exarl.session import make_actor

    config = load_config(None, ["env.id=exarl/Latency-v0", "env.kwargs={step_ms=0.0,min_length=2,max_length=9}",
                                "policy.kind=linear", "agent.n_directions=4"])
    growing, fixed = make_actor(config, 1, max_batch=4), make_actor(config, 4)
    ars = ARS(growing.policy.n_params, config.agent)
    candidates = ars.ask(ars.init(np.zeros(growing.policy.n_params), growing.obs_dim))
    small = growing.run(candidates, [0])
    assert growing.pool.num_envs == 1  # no copy built that a one-candidate task would leave idle
    big = growing.run(candidates, range(1, 7))
    assert growing.pool.num_envs == 4  # grown, but never past max_batch (6 candidates: two batches)
    ref = fixed.run(candidates, range(7))
    np.testing.assert_array_equal(np.concatenate([small.returns, big.returns]), ref.returns)
    np.testing.assert_array_equal(np.concatenate([small.obs_sq, big.obs_sq]), ref.obs_sq)



@pytest.mark.parametrize("env", [EnvConfig("Pendulum-v1"), EnvConfig("Pendulum-v1", max_episode_steps=7),
                                 EnvConfig("CartPole-v1"),
                                 EnvConfig("tests.helpers:JitterEnv", {"max_ms": 0.0}, max_episode_steps=5)])
def test_a_pool_copy_steps_as_a_plain_env(env):
    """Past its first episode a copy is stepped without Gymnasium's bookkeeping wrappers (the pool
    counts its time limit): three episodes' transitions equal those of a separately made env."""
    pool, plain = make_pool(env, 2), make_pool(env, 1).envs[0]
    for episode in range(3):
        obs = pool.reset([episode, 10 + episode])[1].copy()
        expected = plain.reset(seed=10 + episode)[0]
        done, steps, active = False, 0, np.array([True, True])
        while not done:
            np.testing.assert_array_equal(obs, expected)
            actions = np.array([pool.action_space.sample() for _ in range(2)])
            out, reward, ended, cut = pool.step(actions, active)
            expected, r, terminated, truncated, _ = plain.step(actions[1])
            obs, done, steps = out[1].copy(), bool(ended[1] or cut[1]), steps + 1
            active = active & ~(ended | cut)
            assert (reward[1], bool(ended[1]), bool(cut[1])) == (r, terminated, truncated)
        assert env.max_episode_steps == 0 or steps <= env.max_episode_steps
