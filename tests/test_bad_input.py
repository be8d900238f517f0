"""Bad input below the CLI: the ARS finite-step guard, checkpoint fallback, checked policy files,
config limits, env errors, the progress line under a step budget, ``exarl envs`` marking."""

import importlib.util
import io
import os
import shutil

import numpy as np
import pytest
from rich.console import Console

import exarl
from exarl.agents import AgentConfig
from exarl.agents.ars import ARS, Results
from exarl.config import Config, load_config
from exarl.envs import EnvConfig, known_envs, make_pool, missing_requirement
from exarl.errors import ConfigError, EnvError, NonFiniteUpdate, RunDirError, cut
from exarl.normalizer import RunningStats
from exarl.progress import TrainingProgress
from exarl.runs import RunDir
from exarl.session import build


def _agent():
    agent = ARS(3, AgentConfig(n_directions=3, top_directions=2, step_size=0.2, noise=0.1), seed=7)
    return agent, agent.init(np.zeros(3), obs_dim=2)


def test_a_step_that_would_make_theta_non_finite_is_refused_and_the_state_kept():
    agent, state = _agent()
    state.step_size = 1e308
    before = state.theta.copy(), state.obs_stats.count, state.iteration
    cands = agent.ask(state)
    with pytest.raises(NonFiniteUpdate, match="iteration 0.*theta non-finite.*agent.step_size"):
        agent.tell(state, cands, Results(np.array([1000.0, -1000.0] * 3), np.ones(6), RunningStats.empty(2)))
    np.testing.assert_array_equal(state.theta, before[0])
    assert (state.obs_stats.count, state.iteration) == before[1:]


def test_non_finite_observation_statistics_are_refused():
    agent, state = _agent()
    bad = RunningStats(3.0, np.array([np.inf, 0.0]), np.zeros(2))
    with pytest.raises(NonFiniteUpdate, match="observation statistics"):
        agent.tell(state, agent.ask(state), Results(np.arange(6.0), np.ones(6), bad))


@pytest.mark.parametrize("key,value,needle", [
    ("agent.noise", "nan", "agent.noise = nan must be a finite number"),
    ("agent.step_size", "inf", "agent.step_size = inf must be a finite number"),
    ("agent.reward_shift", "-inf", "agent.reward_shift = -inf must be a finite number"),
    ("train.task_timeout_s", "nan", "train.task_timeout_s"),
    ("train.seed", "-1", "train.seed = -1 must be >= 0"),
    ("train.iterations", str(2**63), "train.iterations"),
    ("agent.n_directions", "1000000000", "agent.n_directions"),
    ("policy.hidden", "[16, \"a\"]", "expected a list of int"),
])
def test_config_rejects_non_finite_and_out_of_range_numbers(key, value, needle):
    with pytest.raises(ConfigError, match=None) as err:
        load_config(None, [f"{key}={value}"])
    assert needle in str(err.value)


def test_a_100_kb_value_is_not_echoed_whole():
    with pytest.raises(ConfigError) as err:
        load_config(None, ["agent.noise=" + "x" * 100_000])
    assert len(str(err.value)) < 200 and "(100,002 characters)" in str(err.value)
    assert len(cut("y" * 1000)) <= 80


def test_latency_env_arguments_are_one_line_env_errors():
    for kwargs, needle in (({"step_ms": -1.0}, "step_ms"), ({"obs_dim": 10**11}, "obs_dim"),
                           ({"busy": "yes"}, "busy"), ({"step_ms": float("nan")}, "step_ms")):
        with pytest.raises(EnvError, match=needle) as err:
            make_pool(EnvConfig("exarl/Latency-v0", kwargs), 1)
        assert "exarl/Latency-v0" in str(err.value)


def test_a_wrong_gymnasium_kwarg_does_not_name_exarls_own_arguments():
    with pytest.raises(EnvError) as err:
        make_pool(EnvConfig("Pendulum-v1", {"nope": 1}), 2)
    assert "nope" in str(err.value) and "disable_env_checker" not in str(err.value)


def test_an_entry_point_that_is_not_an_env_is_refused():
    with pytest.raises(EnvError, match="not an environment"):
        make_pool(EnvConfig("os:getcwd"), 1)
    with pytest.raises(EnvError, match="not an environment class"):
        make_pool(EnvConfig("math:pi"), 1)
    with pytest.raises(EnvError, match="no module name"):
        make_pool(EnvConfig(":"), 1)


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is not None, reason="MuJoCo is installed here")
def test_envs_marks_what_cannot_run_here():
    assert missing_requirement("gymnasium.envs.mujoco.ant_v5:AntEnv") == "mujoco"
    assert missing_requirement("gymnasium.envs.classic_control.pendulum:PendulumEnv") is None
    assert missing_requirement("nosuchpackage.envs:Env") == "nosuchpackage"
    rows = dict(known_envs())
    assert "cannot run here: needs mujoco" in rows["Ant-v5"]
    assert "cannot run here" not in rows["Pendulum-v1"] and "cannot run here" not in rows["exarl/Latency-v0"]


def _tiny(iterations=3, **train):
    return {"env": {"id": "Pendulum-v1", "max_episode_steps": 10}, "policy": {"kind": "linear"},
            "agent": {"n_directions": 1},
            "train": {"iterations": iterations, "checkpoint_every": 1, "eval_every": 0, "eval_episodes": 1, **train}}


def test_resume_falls_back_past_damaged_and_foreign_checkpoints(tmp_path):
    exarl.train(_tiny(), out=tmp_path / "r")
    exarl.train({**_tiny(1), "env": {"id": "CartPole-v1", "max_episode_steps": 10}}, out=tmp_path / "cp")
    run = RunDir.open(tmp_path / "r")
    names = [p.name for p in run.checkpoints.paths()]
    assert names == ["ckpt_000003.npz", "ckpt_000002.npz", "ckpt_000001.npz"]
    os.truncate(run.checkpoints.path / names[0], 100)  # zipfile.BadZipFile
    os.truncate(run.checkpoints.path / names[1], 0)  # EOFError
    ckpt = run.checkpoints.latest()
    assert ckpt.path.name == "ckpt_000001.npz" and ckpt.state.iteration == 1
    assert [s.split(":")[0] for s in ckpt.skipped] == names[:2]
    shutil.copy(RunDir(tmp_path / "cp").checkpoints.paths()[0], run.checkpoints.path / "ckpt_000009.npz")
    session = build(load_config(run.config_path), resume=run)
    ckpt = session.origin
    assert ckpt.state.iteration == 1 and "ckpt_000009.npz: 10 parameters, the configured policy has 4" in ckpt.skipped
    assert [r["iteration"] for r in session.train().metrics] == [1, 2, 3]
    for path in run.checkpoints.paths():
        path.write_bytes(b"garbage")
    with pytest.raises(RunDirError, match="no usable checkpoint.*ckpt_000009.npz"):
        build(load_config(run.config_path), resume=run)


def test_policy_files_are_checked(tmp_path):
    exarl.train(_tiny(1), out=tmp_path / "r")
    path = tmp_path / "r" / "policy.npz"
    with np.load(path) as z:
        data = dict(z)
    np.savez(path, **{**data, "theta": data["theta"][:-1]})
    with pytest.raises(RunDirError, match="3 parameters, its linear policy needs 4"):
        exarl.load_policy(path)
    np.savez(path, **{**data, "meta": np.array("[1]")})
    with pytest.raises(RunDirError, match="corrupt metadata"):
        exarl.load_policy(path)
    np.savez(path, **data)
    with pytest.raises(EnvError, match="trained on Pendulum-v1"):
        exarl.evaluate_policy(path, 1, env=EnvConfig("CartPole-v1"))


def test_progress_shows_the_step_budget_when_it_ends_the_run(capsys):
    config = Config()
    config.train.iterations, config.train.max_env_steps = 100_000, 3_000_000
    progress = TrainingProgress(config.train)
    progress.console = Console(file=io.StringIO())
    row = {"iteration": 50, "env_steps": 1_204_000, "wall_time_s": 10.0, "return_max": 1.0, "return_mean": 0.5,
           "eval_return": 0.7}
    progress.update(row)
    line = capsys.readouterr().err
    assert line.startswith("iter 50  1,204,000/3,000,000 steps") and "/100000" not in line
    config.train.max_env_steps = 10**12  # the iterations end the run first
    progress = TrainingProgress(config.train)
    progress.update(row)
    assert capsys.readouterr().err.startswith("iter 50/100000  1,204,000 steps")


def test_resume_survives_a_damaged_or_missing_metrics_file(tmp_path):
    exarl.train(_tiny(2), out=tmp_path / "r")
    run = RunDir.open(tmp_path / "r")
    config = load_config(run.config_path, ["train.iterations=3"])
    run.metrics.metrics_path.write_bytes(bytes(range(256)) * 10)  # not text: its rows are lost, not the run
    assert [r["iteration"] for r in build(config, resume=run).train().metrics] == [3]
    run.metrics.metrics_path.unlink()
    config.train.iterations = 4
    assert [r["iteration"] for r in build(config, resume=run).train().metrics] == [4]
