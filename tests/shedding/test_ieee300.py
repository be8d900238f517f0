"""exarl/IEEE300LoadShedding-v0, RLGC's zone-1 FIDVR study: spaces, Gymnasium's checks, scenario
sets, RLGC's reward rules on the first steps, bad arguments. The physics under it is still changing
(the composite loads' network iteration), so these test behaviour, never trajectories, and keep
episodes to a few steps."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import exarl  # noqa: F401  (registers the Gymnasium ids)
from exarl.config import EnvConfig
from exarl.envs import make_pool
from exarl.errors import EnvError
from exarl.grid.scenario import Scenario
from exarl.shedding.env import LoadSheddingEnv, ieee300

FOLDER = Path(__file__).resolve().parents[3] / "shared" / "reference" / "large" / "rlgc" / "testData" / "IEEE300"
pytestmark = pytest.mark.skipif(not FOLDER.is_dir(), reason=f"{FOLDER} not present")
SHORT = {"case": str(FOLDER), "t_end": 1.5}


@pytest.fixture(scope="module")
def gym_env():
    return gym.make("exarl/IEEE300LoadShedding-v0", **SHORT)


def test_spaces_are_rlgcs(gym_env):
    """108 zone-1 buses and the 20 shed buses' load status per sample, 10 samples; 20 actions in [-1, 0]."""
    assert gym_env.observation_space.shape == ((108 + 20) * 10,)
    space = gym_env.action_space
    assert space.shape == (20,) and (space.low == -1.0).all() and (space.high == 0.0).all()


def test_gymnasium_check_env_passes(gym_env):
    with pytest.warns(UserWarning, match="symmetric"):       # the action box is in physical units: (-1, 0)
        check_env(gym_env.unwrapped, skip_render_check=True)


def test_reset_options_pick_the_fault(gym_env):
    obs, info = gym_env.reset(options={"fault_bus": 12, "fault_duration": 0.08})
    assert info["scenario"] == Scenario(12, 1.0, 0.08) and gym_env.observation_space.contains(obs)
    _, info = gym_env.reset(options={"fault_bus": 7, "fault_duration": 0.1, "operating_point": "allload:1.05"})
    assert info["scenario"].load_scale == 1.05
    with pytest.raises(EnvError, match="no bus 99999"):
        gym_env.reset(options={"fault_bus": 99999, "fault_duration": 0.1})


def test_a_prefault_shed_costs_the_penalty_once_and_is_not_carried_out(gym_env):
    """RLGC's rule: the same first step with and without shedding everywhere differs by exactly -100."""
    rewards, status = [], []
    for action in (np.zeros(20), -np.ones(20)):
        gym_env.reset(options={"fault_bus": 3, "fault_duration": 0.05})
        obs, r, terminated, truncated, info = gym_env.step(action)
        rewards.append(r)
        status.append(obs[-20:])
        assert not (terminated or truncated) and set(info["shed_mw"].values()) == {0.0}
    assert rewards[1] - rewards[0] == pytest.approx(-100.0, abs=1e-9)
    assert (status[1] == 1.0).all()


def test_after_the_fault_a_shed_is_carried_out_and_charged():
    env = LoadSheddingEnv(1, study="ieee300", **SHORT)
    env.reset(scenarios=[Scenario(5, 1.0, 0.05)])
    for _ in range(11):                                          # past the fault (1.0 - 1.05 s)
        env.step(np.zeros((1, 20)), np.ones(1, bool))
    before = env.reward
    action = np.zeros((1, 20))
    action[0, 0] = -0.5
    obs, r, _, _ = env.step(action, np.ones(1, bool))
    assert obs[0, 108] == pytest.approx(0.5)                      # bus 1's load status in the step's sample
    assert before.c2 == 150.0 and r[0] <= -150.0 * 0.5 * env.initial_load_pu[0, 0] + 1e-9


def test_scenario_sets():
    env = LoadSheddingEnv(1, study="ieee300", **SHORT)
    train, unseen = env.study.sets["train"], env.study.sets["unseen"]
    assert train == tuple(Scenario(b, 1.0, d) for b in (3, 5, 12) for d in (0.0, 0.05, 0.08))   # RLGC's 9 cases
    assert not set(unseen) & set(train) and len({s.operating_point for s in unseen}) >= 2
    zone1 = set(env.case.bus_numbers[env.case.bus_zone == 1].tolist())
    assert {s.fault_bus for s in unseen} <= zone1 and {s.fault_duration for s in unseen} - {0.05, 0.08} == {0.03, 0.1}


def test_the_batched_pool_plays_the_training_set():
    pool = make_pool(EnvConfig("exarl/IEEE300LoadShedding-v0", {**SHORT, "scenarios": "train"}), 9)
    assert pool.num_envs == 9 and isinstance(pool.unwrapped, LoadSheddingEnv)
    obs = pool.reset(list(range(9)))
    assert obs.shape == (9, 1280) and pool.unwrapped.scenarios == list(pool.unwrapped.study.sets["train"])
    _, reward, terminated, truncated = pool.step(np.zeros((9, 20)), np.ones(9, bool))
    assert np.isfinite(reward).all() and not (terminated | truncated).any()


def test_the_46_bus_variant():
    pool = ieee300(1, study="ieee300_46", **SHORT)
    s = pool.unwrapped.study
    assert pool.action_space.shape == (46,) and (pool.action_space.low == -0.2).all()
    assert pool.observation_space.shape == (len(s.observed) + 46,) and s.fault_buses == (23,)


@pytest.mark.parametrize("kwargs,match", [
    ({}, "needs case: .*RLGC's testData/IEEE300 folder"),
    ({"case": str(FOLDER), "observed": [3, 99999]}, "observed: case .* has no bus 99999"),
    ({"case": str(FOLDER), "action_low": [-1.0] * 3}, "action_low = .* must be 20 finite numbers"),
    ({"case": str(FOLDER), "history": 10**6}, "history = 1000000 samples is longer than an episode"),
])
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(EnvError, match=match):
        ieee300(1, **kwargs)
