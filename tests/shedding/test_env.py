"""The IEEE 39-bus load-shedding environment: Gymnasium API, scenarios, Eq. 1, bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import exarl  # noqa: F401  (registers the Gymnasium ids)
from exarl.errors import EnvError
from exarl.grid.recovery import envelope
from exarl.grid.scenario import Scenario
from exarl.shedding.env import LoadSheddingGymEnv, Reward, load_shedding
from exarl.shedding.scenarios import TRAIN

NO_ACTION = np.zeros((2, 3))
ACTIVE = np.ones(2, bool)


@pytest.fixture(scope="module")
def env():
    return load_shedding(num_envs=2, t_end=1.6)


def test_envelope_matches_the_recovery_standard():
    np.testing.assert_array_equal(envelope([-1.0, 0.0, 0.32, 0.33, 0.49, 0.5, 1.49, 1.5, 9.0]),
                                  [0.95, 0.7, 0.7, 0.8, 0.8, 0.9, 0.9, 0.95, 0.95])


def test_gym_make_gives_a_checked_gymnasium_env():
    env = gym.make("exarl/IEEE39LoadShedding-v0", t_end=1.5)
    with pytest.warns(UserWarning, match="symmetric"):   # the action box is in physical units: (-0.2, 0)
        check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs) and isinstance(info["scenario"], Scenario)


def test_reset_options_pick_the_fault():
    env = LoadSheddingGymEnv(t_end=1.5)
    _, info = env.reset(options={"fault_bus": 15, "fault_duration": 0.1})
    assert info["scenario"] == Scenario(15, 1.0, 0.1)
    _, info = env.reset(options={"fault_bus": None})
    assert not info["scenario"].has_fault
    with pytest.raises(EnvError, match="unknown key"):
        env.reset(options={"bus": 15})
    with pytest.raises(EnvError, match="no bus 999"):
        env.reset(options={"fault_bus": 999, "fault_duration": 0.1})
    with pytest.raises(EnvError, match="fault_duration"):
        env.reset(options={"fault_bus": 15})


def test_scenario_is_a_function_of_the_seed(env):
    assert env.unwrapped.scenario(5) == env.unwrapped.scenario(5)
    drawn = {(env.unwrapped.scenario(s).fault_bus, env.unwrapped.scenario(s).fault_duration) for s in range(60)}
    assert drawn == {(b, d) for b in (4, 15, 21) for d in (0.0, 0.05, 0.08)}


def test_a_scenario_list_is_played_by_seed_modulo_its_length():
    env = load_shedding(num_envs=1, scenarios="train", t_end=1.5)
    assert [env.unwrapped.scenario(s) for s in range(len(TRAIN) + 1)] == [*TRAIN, TRAIN[0]]


def test_observation_layout(env):
    obs = env.reset(scenarios=[Scenario(), Scenario()])
    assert obs.shape == (2, 7) and env.observation_space.shape == (7,)
    np.testing.assert_allclose(obs[:, 4:], 1.0)  # all load still online
    assert np.all((obs[:, :4] > 0.9) & (obs[:, :4] < 1.1))


def test_no_fault_no_action_costs_nothing(env):
    env.reset(scenarios=[Scenario(), Scenario()])
    total, done = np.zeros(2), np.zeros(2, bool)
    while not done.all():
        _, r, ended, cut = env.step(NO_ACTION, ~done)
        total += np.where(done, 0, r)
        done |= ended | cut
        assert not ended.any()
    np.testing.assert_array_equal(total, 0.0)
    assert env.unwrapped.steps == 16  # 1.6 s of 0.1 s control steps


def test_prefault_shed_is_penalised_and_charged(env):
    env.reset(scenarios=[Scenario(4, 1.0, 0.05), Scenario(4, 1.0, 0.05)])
    shed = np.array([[-0.2, 0.0, 0.0], [-0.005, 0.0, 0.0]])  # second is below the 1 % threshold
    obs, r, _, _ = env.step(shed, ACTIVE)
    assert r[0] == pytest.approx(-100.0 - 150.0 * 0.2 * env.unwrapped.initial_load_pu[0, 0])
    assert r[1] == 0.0
    assert obs[0, 4] == pytest.approx(0.8) and obs[1, 4] == 1.0


def test_shed_is_capped_at_all_of_the_load_and_more_is_invalid(env):
    env.reset(scenarios=[Scenario(), Scenario()])
    for _ in range(5):
        env.step(np.array([[-0.2, 0, 0], [0, 0, 0]]), ACTIVE)  # 5 x 20 % = all of bus 504
    obs, r, _, _ = env.step(np.array([[-0.2, 0, 0], [0, 0, 0]]), ACTIVE)
    assert obs[0, 4] == pytest.approx(0.0) and env.unwrapped.sim.online[0, 0] >= 0.0
    assert r[0] == pytest.approx(-100.0 - 3.0)  # still pre-fault: penalty + invalid, nothing shed


def test_unrecovered_voltage_ends_the_episode_with_minus_m():
    env = load_shedding(num_envs=1, t_end=8.0, hard_limit_s=0.3)
    env.reset(scenarios=[Scenario(4, 1.0, 0.08)])
    rewards, done = [], False
    while not done:
        _, r, ended, cut = env.step(np.zeros((1, 3)), np.ones(1, bool))
        rewards.append(r[0])
        done = ended[0] or cut[0]
    assert rewards[-1] == -1000.0 and ended[0] and not cut[0]
    assert env.unwrapped.sim.t == pytest.approx(1.4, abs=1e-9)  # first step ending after clearing + 0.3 s


def test_minus_m_charged_once_when_the_hard_limit_does_not_end_the_episode():
    kwargs = dict(num_envs=1, t_end=3.0, hard_limit_s=0.3)
    ending, running = load_shedding(**kwargs), load_shedding(**kwargs, hard_limit_ends=False)
    rewards = {}
    for env in (ending, running):
        env.reset(scenarios=[Scenario(4, 1.0, 0.08)])
        rewards[env] = []
        done = False
        while not done:
            _, r, ended, cut = env.step(np.zeros((1, 3)), np.ones(1, bool))
            rewards[env].append(r[0])
            done = ended[0] or cut[0]
    first = len(rewards[ending]) - 1                      # the step ending after clearing + 0.3 s
    assert rewards[running][:first + 1] == rewards[ending]
    assert len(rewards[running]) == 30 and running.unwrapped.sim.t == pytest.approx(3.0)
    assert rewards[running].count(-1000.0) == 1 and running.unwrapped.charged[0]
    later = rewards[running][first + 1:]                 # the stalled motors keep 504 low: Eq. 1's c1 term
    assert all(-1000.0 < r < 0.0 for r in later)


@pytest.mark.parametrize("name", ["hard_limit_ends", "hard_limit_envelope", "observe_deviation"])
def test_switches_must_be_bools(name):
    with pytest.raises(EnvError, match=f"{name} = 'no' must be true or false"):
        load_shedding(num_envs=1, **{name: "no"})


class TestRewardOnHandBuiltTraces:
    """Eq. 1 term by term: one episode faulted at 1.0 s, cleared at 1.05 s."""

    reward = Reward(hard_limit_s=4.0)
    start, clear = np.array([1.0]), np.array([1.05])
    none = np.zeros((1, 3))

    def at(self, t, v, shed=None, invalid=None, prefault=None):
        shed, invalid = (self.none if x is None else np.array([x], float) for x in (shed, invalid))
        prefault = self.none if prefault is None else np.array([prefault], float)
        r, unstable = self.reward(t, self.start, self.clear, np.array([v], float), shed, invalid, prefault)
        return float(r[0]), bool(unstable[0])

    @pytest.mark.parametrize("t,level", [(1.05 + 0.1, 0.7), (1.05 + 0.4, 0.8), (1.05 + 1.0, 0.9), (1.05 + 2.0, 0.95),
                                         (0.5, 0.95)])
    def test_each_envelope_segment(self, t, level):
        v = [level - 0.1, level, level + 0.1, level - 0.05]
        assert self.at(t, v) == (pytest.approx(260.0 * (-0.1 - 0.05)), False)

    def test_no_voltage_term_while_faulted(self):
        assert self.at(1.05, [0.0] * 4) == (0.0, False)

    def test_minus_m_after_the_hard_limit(self):
        assert self.at(1.05 + 4.1, [0.96, 0.96, 0.94, 0.96]) == (-1000.0, True)
        assert self.at(1.05 + 3.9, [0.96, 0.96, 0.94, 0.96])[1] is False

    def test_minus_m_sees_a_dip_between_control_steps(self):
        times = np.array([5.11, 5.13, 5.15])                   # samples of one step, all after clearing + 4 s
        v = np.array([[[0.96] * 4], [[0.96, 0.94, 0.96, 0.96]], [[0.96] * 4]])
        args = (self.start, self.clear, v, self.none, self.none, self.none)
        r, unstable = self.reward(times, *args)
        assert unstable.tolist() == [True] and r.tolist() == [-1000.0]
        early = Reward(hard_limit_s=4.09)                       # the dip is before that limit: only the end counts
        assert early(times, *args)[1].tolist() == [False]

    @pytest.mark.parametrize("since,v,minus_m", [(0.32, 0.79, False), (0.33, 0.79, True), (0.49, 0.89, False),
                                                 (0.5, 0.89, True), (1.5, 0.94, False), (1.51, 0.94, True)])
    def test_minus_m_at_each_level_of_the_envelope(self, since, v, minus_m):
        reward = Reward(hard_limit_s=1.5, hard_limit_envelope=True)
        _, unstable = reward(1.05 + since, self.start, self.clear, np.array([[v, 1.0, 1.0, 1.0]]), self.none,
                             self.none, self.none)
        assert unstable.tolist() == [minus_m]
        assert not Reward(hard_limit_s=1.5)(1.05 + since, self.start, self.clear, np.array([[v, 1.0, 1.0, 1.0]]),
                                            self.none, self.none, self.none)[1][0] or since > 1.5

    def test_minus_m_only_for_episodes_not_charged_yet(self):
        v = np.array([[0.9] * 4, [0.9] * 4])
        r, unstable = self.reward(1.05 + 4.1, np.array([1.0, 1.0]), np.array([1.05, 1.05]), v, np.zeros((2, 3)),
                                  np.zeros((2, 3)), np.zeros((2, 3)), np.array([False, True]))
        assert unstable.tolist() == [True, True]
        assert r.tolist() == [-1000.0, pytest.approx(260.0 * 4 * -0.05)]

    def test_shed_cost_invalid_and_prefault_penalties(self):
        r, _ = self.at(0.5, [1.0] * 4, shed=[0.5, 0.0, 0.1], invalid=[0, 1, 0], prefault=[1, 1, 0])
        assert r == pytest.approx(-150.0 * 0.6 - 3.0 - 2 * 100.0)


def test_batched_env_equals_the_single_env():
    scenarios = [Scenario(4, 1.0, 0.08), Scenario(15, 1.0, 0.05), Scenario()]
    actions = np.tile([[-0.1, -0.05, 0.0]], (3, 1))
    batch = load_shedding(num_envs=3, t_end=1.5)
    obs_b = batch.reset(scenarios=scenarios)
    singles = [load_shedding(num_envs=1, t_end=1.5) for _ in scenarios]
    for i, (e, s) in enumerate(zip(singles, scenarios)):
        np.testing.assert_allclose(e.reset(scenarios=[s])[0], obs_b[i], rtol=0, atol=1e-12)
    for _ in range(15):
        obs_b, r_b, d_b, _ = batch.step(actions, np.ones(3, bool))
        for i, e in enumerate(singles):
            o, r, d, _ = e.step(actions[i:i + 1], np.ones(1, bool))
            np.testing.assert_allclose(o[0], obs_b[i], rtol=0, atol=1e-12)
            assert r[0] == pytest.approx(r_b[i], abs=1e-9) and d[0] == d_b[i]


@pytest.mark.parametrize("kwargs,match", [
    ({"case": "nope"}, "case='nope'"),
    ({"fault_buses": [999]}, "no bus 999"),
    ({"fault_buses": ["a"]}, "not a bus number"),
    ({"fault_durations": [-0.1]}, "fault_duration"),
    ({"fault_durations": []}, "fault_durations must not be empty"),
    ({"t_end": float("nan")}, "t_end"),
    ({"t_end": 0.0}, "t_end"),
    ({"t_end": 8.05}, "whole multiple"),
    ({"t_end": 1e9}, "at most 200,000"),
    ({"dt": -0.005}, "dt"),
    ({"hard_limit_s": float("inf")}, "hard_limit_s"),
    ({"history": 0}, "history"),
    ({"history": 1.5}, "history"),
    ({"history": 10**8}, "longer than an episode"),
    ({"c1": -1.0}, "c1"),
    ({"min_shed": 0.5}, "min_shed"),
    ({"scenarios": "nope.csv"}, "not found"),
    ({"scenarios": [{"fault_bus": 4, "fault_duration": "x"}]}, "scenario 0"),
    ({"scenarios": [{"fault_bus": 4, "fault_duration": 7.5}]}, "ends at 8.5 s, not before the episode does"),
    ({"scenarios": [{"fault_bus": 4, "fault_duration": 0.1, "fault_start": 9.0}]}, "ends at 9.1 s"),
    ({"scenarios": [{"fault_bus": 4, "fault_duration": 0.1, "fault_start": 1.0013}]}, "not a multiple of dt"),
    ({"scenarios": [{"fault_bus": 4, "fault_duration": 0.001}]}, "fault end = 1.001 s is not a multiple of dt"),
    ({"scenarios": [{"fault_bus": 4}]}, "fault_bus 4 with fault_duration 0: a fault needs both"),
    ({"scenarios": [{"fault_duration": 0.1}]}, "fault_bus None with fault_duration 0.1"),
    ({"scenarios": [{"bus": 4}]}, "unknown key"),
    ({"scenarios": []}, "no scenario"),
    ({"scenarios": "train", "fault_start": 1.0}, "fault_start has no effect with scenarios"),
    ({"scenarios": "train", "operating_points": ["base"], "fault_buses": [4]},
     "fault_buses, operating_points have no effect with scenarios"),
    ({"fault_start": 7.95}, "fault_durations: the fault at bus 4 ends at 8 s"),
    ({"fault_durations": [0.0333]}, "not a multiple of dt"),
    ({"hard_limit_s": 7.0}, "hard_limit_s = 7.0 s after clearing .* past the episode's end"),
    ({"scenarios": "unseen", "t_end": 1.1}, "set 'unseen', scenario 0: the fault at bus 4 ends at 1.1 s"),
    ({"max_episode_steps": 81}, "max_episode_steps = 81 is longer than an episode"),
])
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(EnvError, match=match):
        load_shedding(num_envs=1, **kwargs)


@pytest.mark.parametrize("action,match", [
    (np.array([np.nan, 0.0, 0.0]), "non-finite"),
    (np.array([-np.inf, 0.0, 0.0]), "non-finite"),
    (np.zeros(4), "shape"),
    (np.zeros((1, 3)), "shape"),
    (["a", "b", "c"], "the action must be numbers, got \\['a', 'b', 'c'\\]"),
    ({"504": -0.1}, "must be numbers"),
])
def test_bad_actions_are_errors(action, match):
    env = LoadSheddingGymEnv(t_end=0.3, scenarios=[{}])
    env.reset(seed=0)
    with pytest.raises(EnvError, match=match):
        env.step(action)


def test_gymnasium_wrapper_runs_one_episode_and_reports_the_shed():
    env = LoadSheddingGymEnv(t_end=0.3, scenarios=[{}])
    obs, info = env.reset(seed=3)
    assert obs.shape == (7,) and isinstance(info["scenario"], Scenario)
    steps, done = 0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(np.array([-0.1, 0.0, 0.0]) if steps == 0 else np.zeros(3))
        if steps == 0:
            assert info["shed_mw"][504] == pytest.approx(0.1 * env.core.initial_load_pu[0, 0] * 100)
        done = terminated or truncated
        steps += 1
    assert steps == 3 and truncated


def test_deviation_observations_are_zero_at_the_operating_point():
    env = load_shedding(num_envs=2, t_end=1.5, observe_deviation=True)
    obs = env.reset(scenarios=[Scenario(4, 1.0, 0.08), Scenario()])
    np.testing.assert_allclose(obs, 0.0, atol=1e-12)
    for _ in range(12):
        obs, _, _, _ = env.step(np.zeros((2, 3)), np.ones(2, bool))
    assert (obs[0, :4] < -0.05).all() and np.allclose(obs[1], 0.0, atol=1e-9)
    assert env.observation_space.contains(obs[0])
