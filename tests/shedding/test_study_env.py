"""One load-shedding env over a study description: the 39-bus study is such a description, a
user's RLGC-format file is a new study without code, every field an argument, bad ones named."""

import json

import numpy as np
import pytest

from exarl.config import EnvConfig
from exarl.envs import make_pool
from exarl.envs.wrappers import Deviation, SampleHistory, TimeLimit
from exarl.errors import EnvError
from exarl.grid.case_json import load_case
from exarl.grid.scenario import Scenario
from exarl.normalizer import ObsNormalizer
from exarl.policies import ActionHead, make_policy
from exarl.rollout import run_episodes
from exarl.shedding.env import LoadSheddingEnv, Reward, load_shedding
from exarl.shedding.rlgc_study import read_rlgc_study
from exarl.shedding.studies import IEEE39
from exarl.shedding.study import with_settings

IEEE39_IN_RLGC_FORMAT = {
    "environmentName": "IEEE39 FIDVR load shedding (EXARL-PARS paper)",
    "observationScopeType": "Bus", "observationScopeAry": ["Bus504", "Bus507", "Bus508", "Bus518"],
    "historyObservationSize": 1, "includeActionStatusInObservations": True,
    "actionScopeType": "Bus", "actionScopeAry": ["Bus504", "Bus507", "Bus518"], "actionValueRanges": [[-0.2, 0]],
    "envStepTimeInSec": 0.1, "faultBusCandidates": ["Bus4", "Bus15", "Bus21"], "faultStartTimeCandidates": [1.0],
    "faultDurationCandidates": [0.0, 0.05, 0.08], "unstableReward": -1000, "actionPenalty": 150.0,
    "invalidActionPenalty": 3.0, "preFaultActionPenalty": 100, "observationWeight": 260.0,
    "minVoltRecoveryLevel": 0.95, "maxVoltRecoveryTime": 4.0,
    "sampleTimeInSec": 0.02, "totalSimuTimeSec": 8.0, "rewardKind": "hadrec",
}


@pytest.fixture
def study_file(tmp_path):
    path = tmp_path / "my_study.json"
    path.write_text(json.dumps(IEEE39_IN_RLGC_FORMAT))
    return path


def test_the_39_bus_study_is_an_rlgc_description(study_file):
    read = read_rlgc_study(study_file, load_case("ieee39_gridpack"), name="ieee39")
    assert read == IEEE39
    assert read.sets["train"] == read.candidates() and len(read.sets["train"]) == 9


def _returns(env: EnvConfig) -> np.ndarray:
    pool = make_pool(env, 2)
    head = ActionHead(pool.action_space)
    policy = make_policy("linear", pool.observation_space.shape[0], head.out_dim, [])
    params = np.random.default_rng(3).normal(0, 0.3, (2, policy.n_params))
    return run_episodes(pool, policy.bind(params), head, ObsNormalizer.identity(pool.observation_space.shape[0]),
                        [0, 1]).returns


def test_a_study_file_and_a_case_are_a_new_study_without_code(study_file):
    """``env.kwargs.study = "my_study.json"`` plus a case: the same episodes, bit for bit, as the built-in study."""
    common = {"t_end": 1.5, "scenarios": [{"fault_bus": 4, "fault_duration": 0.05}, {}]}
    own = EnvConfig("exarl/IEEE39LoadShedding-v0", {"study": str(study_file), "case": "ieee39_gridpack", **common})
    np.testing.assert_array_equal(_returns(own), _returns(EnvConfig("exarl/IEEE39LoadShedding-v0", common)))


def test_the_pool_is_the_physics_under_its_bookkeeping():
    pool = make_pool(EnvConfig("exarl/IEEE39LoadShedding-v0", {"t_end": 1.5, "observe_deviation": True},
                               max_episode_steps=4), 2)
    assert [type(p) for p in (pool, pool.pool, pool.pool.pool)] == [TimeLimit, SampleHistory, Deviation]
    assert isinstance(pool.unwrapped, LoadSheddingEnv)
    pool.reset([0, 1])
    for step in range(4):
        _, _, terminated, truncated = pool.step(np.zeros((2, 3)), np.array([True, step < 2]))
    assert truncated.tolist() == [True, False] and not terminated.any()   # the second copy stepped twice only


def test_history_spans_control_steps_sample_by_sample():
    """With more samples than one step takes (6 > 5), the window holds the reset's sample, then the step's five."""
    pool, bare = load_shedding(1, t_end=1.5, history=6), LoadSheddingEnv(1, t_end=1.5)
    scenarios, action, active = [Scenario(4, 1.0, 0.05)], np.array([[-0.1, 0.0, 0.0]]), np.ones(1, bool)
    start, first = pool.reset(scenarios=scenarios), bare.reset(scenarios=scenarios)
    assert start.shape == (1, 42) and np.array_equal(start.reshape(6, 7), np.tile(first[0, -7:], (6, 1)))
    window, step = pool.step(action, active)[0], bare.step(action, active)[0]
    assert np.array_equal(window[0, :7], first[0, -7:]) and np.array_equal(window[0, 7:], step[0])


def test_every_study_field_is_an_argument():
    env = LoadSheddingEnv(1, t_end=1.5, observed=[504, 508], shed_buses=[504], action_low=-0.5, c1=10.0,
                          fault_start=1.1, fault_buses=[15], fault_durations=[0.1], reward_kind="rlgc",
                          observe_load_status=False)
    s = env.study
    assert (s.observed, s.shed_buses, s.action_low, s.action_high) == ((504, 508), (504,), (-0.5,), (0.0,))
    assert s.fault_starts == (1.1,) and env.scenario(0) == Scenario(15, 1.1, 0.1, seed=0)
    assert env.observation_space.shape == (2 * 5,) and env.action_space.shape == (1,)
    assert env.reward == Reward(c1=10.0, kind="rlgc")


def test_new_shed_buses_keep_uniform_bounds():
    s = with_settings(IEEE39, {"shed_buses": (504, 507)})
    assert (s.action_low, s.action_high) == ((-0.2, -0.2), (0.0, 0.0))


class TestPrefaultRule:
    """Known inputs: a shed before the fault, under each reward kind."""

    start, clear = np.array([1.0]), np.array([1.05])
    v, none = np.array([[1.0] * 4]), np.zeros((1, 3))

    @pytest.mark.parametrize("kind,expected", [("hadrec", -200.0), ("rlgc", -100.0)])
    def test_penalty_per_bus_or_once(self, kind, expected):
        r, _ = Reward(kind=kind)(0.5, self.start, self.clear, self.v, self.none, self.none,
                                 np.array([[True, True, False]]))
        assert r.tolist() == [expected]

    def test_rlgc_does_not_carry_a_prefault_shed_out(self):
        env = load_shedding(1, t_end=1.5, reward_kind="rlgc")
        env.reset(scenarios=[Scenario(4, 1.0, 0.05)])
        obs, r, _, _ = env.step(np.array([[-0.2, -0.1, 0.0]]), np.ones(1, bool))
        assert r[0] == pytest.approx(-100.0) and obs[0, 4:].tolist() == [1.0, 1.0, 1.0]
        for _ in range(9):                                    # to the fault (t = 1.0 s)
            env.step(np.zeros((1, 3)), np.ones(1, bool))
        obs, r, _, _ = env.step(np.array([[-0.2, 0.0, 0.0]]), np.ones(1, bool))
        assert obs[0, 4] == pytest.approx(0.8)                # after the fault: shed


def test_a_study_file_needs_its_case(study_file):
    with pytest.raises(EnvError, match="needs case: a PSS/E raw file"):
        load_shedding(1, study=str(study_file))


@pytest.mark.parametrize("kwargs,match", [
    ({"study": "ieee3"}, "study = 'ieee3' \\(did you mean 'ieee39'\\?\\) must be one of"),
    ({"c4": 1.0}, "unknown argument 'c4' \\(did you mean 'c[13]'\\?\\)"),
    ({"reward_kind": "paper"}, "reward_kind = 'paper' must be one of hadrec, rlgc"),
    ({"observed": [504, 999]}, "observed: case 'ieee39_gridpack' has no bus 999"),
    ({"shed_buses": []}, "shed_buses must not be empty"),
    ({"action_low": [-0.2, -0.2]}, "action_low = \\(-0.2, -0.2\\) must be 3 finite numbers"),
    ({"action_low": 0.1}, "action_low = .* must be below action_high"),
    ({"observe_load_status": 1}, "observe_load_status = 1 must be true or false"),
    ({"fault_start": 1.0, "fault_starts": [1.0]}, "fault_start or fault_starts, not both"),
    ({"dyr": "x.dyr"}, "dyr = 'x.dyr' goes with a PSS/E raw case"),
    ({"study": "my.json"}, "study = 'my.json' must be one of .* \\(no such file\\)"),
    ({"study": "/tmp"}, "study = '/tmp' must be one of .* \\(a directory\\)"),
    ({"study": "ieee300"}, "RLGC's testData/IEEE300 folder"),
    ({"study": 3}, "study = 3 must be one of ieee39, ieee300, ieee300_46"),
    ({"observe_deviation": "yes"}, "observe_deviation = 'yes' must be true or false"),
])
def test_bad_arguments_are_one_line_naming_the_argument(kwargs, match):
    with pytest.raises(EnvError, match=match) as e:
        load_shedding(1, **kwargs)
    assert "\n" not in str(e.value)
