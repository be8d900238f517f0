"""The IEEE 39-bus load-shedding environment: scenarios, reward terms, termination."""

import numpy as np
import pytest

from exarl.envs.grid_shedding import LoadSheddingEnv, LoadSheddingGymEnv
from exarl.grid.recovery import envelope
from exarl.grid.scenario import Scenario

NO_ACTION = np.zeros((2, 3))
ACTIVE = np.ones(2, bool)


@pytest.fixture(scope="module")
def env():
    return LoadSheddingEnv(num_envs=2, t_end=1.6)


def test_envelope_matches_the_recovery_standard():
    np.testing.assert_array_equal(envelope([-1.0, 0.0, 0.32, 0.33, 0.49, 0.5, 1.49, 1.5, 9.0]),
                                  [0.95, 0.7, 0.7, 0.8, 0.8, 0.9, 0.9, 0.95, 0.95])


def test_scenario_is_a_function_of_the_seed(env):
    assert env.scenario(5) == env.scenario(5)
    drawn = {(env.scenario(s).fault_bus, env.scenario(s).fault_duration) for s in range(60)}
    assert drawn == {(b, d) for b in (4, 15, 21) for d in (0.0, 0.05, 0.08)}


def test_observation_layout(env):
    obs = env.reset_to([Scenario(), Scenario()])
    assert obs.shape == (2, 7) and env.observation_space.shape == (7,)
    np.testing.assert_allclose(obs[:, 4:], 1.0)  # all load still online
    assert np.all((obs[:, :4] > 0.9) & (obs[:, :4] < 1.1))


def test_no_fault_no_action_costs_nothing(env):
    env.reset_to([Scenario(), Scenario()])
    total, done = np.zeros(2), np.zeros(2, bool)
    while not done.all():
        _, r, d = env.step(NO_ACTION, ~done)
        total += np.where(done, 0, r)
        done |= d
    np.testing.assert_array_equal(total, 0.0)
    assert env.steps == 16  # 1.6 s of 0.1 s control steps


def test_prefault_shed_is_penalised_and_charged(env):
    env.reset_to([Scenario(4, 1.0, 0.05), Scenario(4, 1.0, 0.05)])
    shed = np.array([[-0.2, 0.0, 0.0], [-0.005, 0.0, 0.0]])  # second is below the 1 % threshold
    obs, r, _ = env.step(shed, ACTIVE)
    assert r[0] == pytest.approx(-100.0 - 150.0 * 0.2 * env.initial_load_pu[0])
    assert r[1] == 0.0
    assert obs[0, 4] == pytest.approx(0.8) and obs[1, 4] == 1.0


def test_shedding_a_bus_already_at_zero_is_invalid(env):
    env.reset_to([Scenario(), Scenario()])
    for _ in range(5):
        env.step(np.array([[-0.2, 0, 0], [0, 0, 0]]), ACTIVE)  # 5 x 20 % = all of bus 504
    obs, r, _ = env.step(np.array([[-0.2, 0, 0], [0, 0, 0]]), ACTIVE)
    assert obs[0, 4] == pytest.approx(0.0)
    assert r[0] == pytest.approx(-100.0 - 3.0)  # still pre-fault: penalty + invalid, nothing shed


def test_unrecovered_voltage_ends_the_episode_with_minus_m():
    env = LoadSheddingEnv(num_envs=1, t_end=8.0, hard_limit_s=0.3)
    env.reset_to([Scenario(4, 1.0, 0.08)])
    rewards, done = [], False
    while not done:
        _, r, d = env.step(np.zeros((1, 3)), np.ones(1, bool))
        rewards.append(r[0])
        done = d[0]
    assert rewards[-1] == -1000.0
    assert env.sim.t == pytest.approx(1.4, abs=1e-9)  # first step ending after clearing + 0.3 s


def test_gymnasium_wrapper_runs_one_episode():
    env = LoadSheddingGymEnv(t_end=0.3)
    obs, info = env.reset(seed=3)
    assert obs.shape == (7,) and isinstance(info["scenario"], Scenario)
    steps, done = 0, False
    while not done:
        obs, r, terminated, truncated, _ = env.step(np.zeros(3))
        done = terminated or truncated
        steps += 1
    assert steps == 3 and truncated
