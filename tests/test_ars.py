"""The ARS update and its bookkeeping, against hand-computed numbers."""

from dataclasses import replace

import numpy as np
import pytest

from exarl import seeding
from exarl.agents import AgentConfig
from exarl.agents.ars import ARS, Results, ars_step, select_top
from exarl.errors import AllCandidatesFailed
from exarl.normalizer import RunningStats


def test_update_matches_hand_computation():
    # b = 2 kept directions, P = 2 parameters.
    r_plus, r_minus = np.array([3.0, 1.0]), np.array([1.0, 2.0])
    deltas = np.array([[1.0, 0.0], [0.0, 2.0]])
    # sigma_R = pop. std of [3, 1, 1, 2] = sqrt(0.6875); sum (r+ - r-) delta = [2, -2]
    expected = 0.1 / (2 * np.sqrt(0.6875)) * np.array([2.0, -2.0])
    np.testing.assert_allclose(ars_step(r_plus, r_minus, deltas, 0.1), expected, rtol=1e-14)


def test_zero_return_spread_gives_zero_step():
    step = ars_step(np.array([5.0]), np.array([5.0]), np.ones((1, 3)), 0.5)
    np.testing.assert_array_equal(step, np.zeros(3))


def test_top_b_by_max_of_pair_with_ties_to_lower_index():
    r_plus = np.array([1.0, 7.0, 3.0, 7.0, 0.0])
    r_minus = np.array([9.0, 2.0, 7.0, 1.0, 0.0])
    # scores 9, 7, 7, 7, 0: the three 7s tie -> lower indices first
    assert select_top(r_plus, r_minus, 1).tolist() == [0]
    assert select_top(r_plus, r_minus, 3).tolist() == [0, 1, 2]
    assert select_top(r_plus, r_minus, 4).tolist() == [0, 1, 2, 3]


def _agent(**kw):
    config = AgentConfig(n_directions=3, top_directions=2, decay=0.5, step_size=0.2, noise=0.1, **kw)
    agent = ARS(3, config, seed=7)
    return agent, agent.init(np.zeros(3), obs_dim=2)


def test_tell_applies_update_to_top_directions_and_decays():
    agent, state = _agent()
    cands = agent.ask(state)
    returns = np.array([1.0, 0.0, 5.0, 2.0, 0.5, 4.0])  # pairs (1,0), (5,2), (0.5,4): top 2 = k1, k2
    new, metrics = agent.tell(state, cands, Results(returns, np.full(6, 10), RunningStats.empty(2)))
    deltas = seeding.directions(7, 0, [1, 2], 3)
    kept = np.array([5.0, 0.5, 2.0, 4.0])
    expected = 0.2 / (2 * kept.std()) * (np.array([3.0, -3.5]) @ deltas)
    np.testing.assert_allclose(new.theta, expected, rtol=1e-13)
    assert (new.step_size, new.noise, new.iteration, new.env_steps) == (0.1, 0.05, 1, 60)
    assert metrics["return_max"] == 5.0


def test_candidates_are_theta_plus_minus_sigma_delta_with_paired_env_seeds():
    agent, state = _agent()
    state.theta[:] = [1.0, 2.0, 3.0]
    cands = agent.ask(state)
    params = cands.params(range(6))
    for k in range(3):
        delta = seeding.direction(7, 0, k, 3)
        np.testing.assert_allclose(params[2 * k], state.theta + 0.1 * delta)
        np.testing.assert_allclose(params[2 * k + 1], state.theta - 0.1 * delta)
    seeds = cands.episode_seeds(range(6), episode=0)
    assert seeds[0::2] == seeds[1::2] and len(set(seeds[0::2])) == 3
    np.testing.assert_array_equal(cands.params([3, 0]), params[[3, 0]])


def test_iteration_env_seeds_give_every_candidate_the_same_starts():
    agent, state = _agent()
    agent = ARS(3, replace(agent.config, env_seeds="iteration"), seed=7)
    cands = agent.ask(state)
    for episode in (0, 1):
        assert len(set(cands.episode_seeds(range(6), episode))) == 1
    assert cands.episode_seeds([0], 0) != cands.episode_seeds([0], 1)
    np.testing.assert_array_equal(cands.params(range(6)), _agent()[0].ask(state).params(range(6)))


def test_fixed_env_seeds_are_the_episode_index_in_every_iteration():
    agent, state = _agent()
    agent = ARS(3, replace(agent.config, env_seeds="fixed"), seed=7)
    for iteration in (0, 5):
        cands = agent.ask(replace(state, iteration=iteration))
        assert [cands.episode_seeds(range(6), e) for e in (0, 3)] == [[0] * 6, [3] * 6]


def test_nan_direction_is_dropped_and_theta_stays_finite():
    agent, state = _agent()
    cands = agent.ask(state)
    returns = np.array([np.nan, 0.0, 5.0, 2.0, 0.5, 4.0])
    new, metrics = agent.tell(state, cands, Results(returns, np.full(6, 10), RunningStats.empty(2)))
    assert np.isfinite(new.theta).all() and metrics["bad_candidates"] == 1
    clean = returns.copy()
    clean[0:2] = -np.inf  # direction 0 excluded either way: same top-2 as the valid ones
    deltas = seeding.directions(7, 0, [1, 2], 3)
    kept = np.array([5.0, 0.5, 2.0, 4.0])
    np.testing.assert_allclose(new.theta, 0.2 / (2 * kept.std()) * (np.array([3.0, -3.5]) @ deltas))


def test_all_nan_raises_and_names_the_iteration():
    agent, state = _agent()
    with pytest.raises(AllCandidatesFailed, match="iteration 0"):
        agent.tell(state, agent.ask(state), Results(np.full(6, np.nan), np.zeros(6), RunningStats.empty(2)))


def test_normalizer_is_frozen_within_an_iteration_and_merged_after():
    agent, state = _agent()
    state.obs_stats = RunningStats.of(np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 8.0]]))
    cands = agent.ask(state)
    before = (cands.normalizer.mean.copy(), cands.normalizer.inv_std.copy())
    new_obs = RunningStats.of(np.array([[10.0, 10.0], [20.0, 30.0]]))
    new, _ = agent.tell(state, cands, Results(np.arange(6.0), np.ones(6), new_obs))
    np.testing.assert_array_equal(cands.normalizer.mean, before[0])  # snapshot untouched
    np.testing.assert_array_equal(cands.normalizer.inv_std, before[1])
    pooled = RunningStats.of(np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 8.0], [10.0, 10.0], [20.0, 30.0]]))
    np.testing.assert_allclose(new.obs_stats.mean, pooled.mean)
    np.testing.assert_allclose(new.obs_stats.var, pooled.var)
    np.testing.assert_allclose(agent.ask(new).normalizer.mean, pooled.mean)


def test_v1_uses_raw_observations():
    agent, state = _agent(normalize_obs=False)
    state.obs_stats = RunningStats.of(np.array([[0.0, 1.0], [2.0, 5.0]]))
    norm = agent.ask(state).normalizer
    np.testing.assert_array_equal(norm(np.array([[3.0, 4.0]])), [[3.0, 4.0]])


def test_told_results_must_belong_to_the_current_iteration():
    agent, state = _agent()
    cands = agent.ask(state)
    new, _ = agent.tell(state, cands, Results(np.arange(6.0), np.ones(6), RunningStats.empty(2)))
    with pytest.raises(ValueError, match="iteration 0"):
        agent.tell(new, cands, Results(np.arange(6.0), np.ones(6), RunningStats.empty(2)))
