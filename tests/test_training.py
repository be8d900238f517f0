"""Whole training runs through the Python API: reproducibility, resume, failures, statistics."""

import sys
from pathlib import Path

import numpy as np
import pytest

import exarl
from exarl import seeding
from exarl.agents.ars import ARS, ARSState
from exarl.config import from_dict
from exarl.errors import AllCandidatesFailed
from exarl.normalizer import RunningStats
from exarl.runs import RunDir
from exarl.session import build, make_actor
from exarl.workflows.sync import LocalSync
from tests.helpers import CountedEnv, SeenObsEnv

PENDULUM = {"env": {"id": "Pendulum-v1", "max_episode_steps": 50},
            "policy": {"kind": "mlp", "hidden": [8]},
            "agent": {"n_directions": 4, "top_directions": 2, "step_size": 0.05, "noise": 0.2, "decay": 0.99},
            "train": {"iterations": 6, "eval_every": 3, "eval_episodes": 2, "checkpoint_every": 2, "seed": 3}}


def _config(base=PENDULUM, **sections):
    data = {k: dict(v) for k, v in base.items()}
    for section, values in sections.items():
        data.setdefault(section, {}).update(values)
    return from_dict(data).validate()


def _resume(path, config=None):
    """Continue the run in ``path`` to the end of ``config`` (default: :func:`_config`)."""
    return build(config or _config(), resume=RunDir.open(path)).train()


def test_same_seed_same_run(tmp_path):
    a = exarl.train(_config(), out=tmp_path / "a")
    b = exarl.train(_config(), out=tmp_path / "b")
    np.testing.assert_array_equal(a.theta, b.theta)
    assert [r["return_mean"] for r in a.metrics] == [r["return_mean"] for r in b.metrics]
    c = exarl.train(_config(train={"seed": 4}), out=tmp_path / "c")
    assert not np.array_equal(a.theta, c.theta)


def test_resume_ends_with_the_uninterrupted_theta(tmp_path):
    full = exarl.train(_config(), out=tmp_path / "full")
    first = exarl.train(_config(train={"iterations": 4}), out=tmp_path / "part")
    assert first.state.iteration == 4
    resumed = _resume(tmp_path / "part")
    np.testing.assert_array_equal(resumed.theta, full.theta)
    assert resumed.state.step_size == full.state.step_size and resumed.state.env_steps == full.state.env_steps
    assert [r["iteration"] for r in resumed.metrics] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_array_equal(exarl.load_policy(tmp_path / "part").theta, full.theta)


def test_resume_drops_metric_rows_after_the_checkpoint(tmp_path):
    exarl.train(_config(train={"iterations": 5}), out=tmp_path / "r")  # checkpoints at 2, 4, 5
    run = RunDir.open(tmp_path / "r")
    (run.checkpoints.path / "ckpt_000005.npz").unlink()  # as if killed before that checkpoint
    resumed = _resume(run.path)
    assert [r["iteration"] for r in resumed.metrics] == [1, 2, 3, 4, 5, 6]


def test_corrupt_latest_checkpoint_falls_back_to_previous(tmp_path):
    exarl.train(_config(train={"iterations": 4}), out=tmp_path / "r")
    run = RunDir.open(tmp_path / "r")
    (run.checkpoints.path / "ckpt_000004.npz").write_bytes(b"garbage")
    assert run.checkpoints.latest().state.iteration == 2


def test_batch_size_does_not_change_the_result(tmp_path):
    a = exarl.train(_config(train={"batch": 8}), out=tmp_path / "a")
    b = exarl.train(_config(train={"batch": 3}), out=tmp_path / "b")
    np.testing.assert_array_equal(a.theta, b.theta)


def test_nan_candidates_are_skipped_and_counted(tmp_path):
    config = _config({"env": {"id": "tests.helpers:FlakyEnv", "kwargs": {"length": 4, "bad_every": 3}},
                      "policy": {"kind": "linear"}, "agent": {"n_directions": 6, "top_directions": 2},
                      "train": {"iterations": 5, "eval_every": 0}})
    run = exarl.train(config, out=tmp_path / "r")
    assert np.isfinite(run.theta).all()
    assert sum(r["bad_candidates"] for r in run.metrics) > 0


def test_all_candidates_nan_stops_with_a_clear_error(tmp_path):
    config = _config({"env": {"id": "tests.helpers:FlakyEnv", "kwargs": {"bad_every": 1}},
                      "policy": {"kind": "linear"}, "train": {"iterations": 3}})
    with pytest.raises(AllCandidatesFailed, match="every candidate"):
        exarl.train(config, out=tmp_path / "r")


def test_normalizer_merge_equals_statistics_of_all_training_states(tmp_path):
    config = _config({"env": {"id": "tests.helpers:SeenObsEnv", "kwargs": {"length": 4}},
                      "policy": {"kind": "linear"}, "agent": {"n_directions": 3, "top_directions": 1},
                      "train": {"iterations": 3, "eval_every": 0, "batch": 2}})
    run = exarl.train(config, out=tmp_path / "r")
    agent = ARS(3, config.agent, seed=config.train.seed)
    seen = []
    for j in range(3):
        candidates = agent.ask(ARSState(np.zeros(3), 1.0, 1.0, j, RunningStats.empty(3)))
        for seed in candidates.episode_seeds(range(6), episode=0):
            seen += [SeenObsEnv.obs_at(seed, t) for t in range(4)]  # states the policy saw
    seen = np.array(seen)
    assert run.state.obs_stats.count == len(seen)
    np.testing.assert_allclose(run.state.obs_stats.mean, seen.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(run.state.obs_stats.var, seen.var(axis=0), rtol=1e-9)


def test_evaluation_does_not_feed_the_normalizer(tmp_path):
    a = exarl.train(_config(train={"eval_every": 1}), out=tmp_path / "a")
    b = exarl.train(_config(train={"eval_every": 0}), out=tmp_path / "b")
    assert a.state.obs_stats.count == b.state.obs_stats.count
    np.testing.assert_array_equal(a.theta, b.theta)


def test_reward_shift_applies_in_training_only(tmp_path):
    shifted = exarl.train(_config(agent={"reward_shift": 1.0}), out=tmp_path / "s")
    plain = exarl.train(_config(), out=tmp_path / "p")
    first_s, first_p = shifted.metrics[0], plain.metrics[0]
    assert first_s["return_mean"] == pytest.approx(first_p["return_mean"] - 50.0)  # 50 steps x shift 1


def test_step_budget_stops_training(tmp_path):
    run = exarl.train(_config(train={"iterations": 100, "max_env_steps": 1000}), out=tmp_path / "r")
    assert run.state.env_steps >= 1000 and run.state.iteration == 3  # 400 steps per iteration


def test_callback_stops_the_run_cleanly_and_it_resumes(tmp_path):
    """A callback returning False ends the run at that iteration with checkpoint, policy and
    metrics written; it gets only the keyword arguments it names; the run resumes to the end
    of an uninterrupted one."""
    seen = []

    def stop_at_4(row, state):
        seen.append((row["iteration"], state.iteration))
        return row["iteration"] < 4

    def log(row, **kw):
        seen.append(sorted(kw))

    run = exarl.train(_config(), out=tmp_path / "r", callbacks=[log, stop_at_4])
    assert run.stopped and run.state.iteration == 4 and not run.interrupted
    assert seen[:2] == [["run_dir", "state", "trainer"], (1, 1)]
    assert [r["iteration"] for r in run.metrics] == [1, 2, 3, 4]
    assert RunDir.open(tmp_path / "r").checkpoints.latest().state.iteration == 4
    np.testing.assert_array_equal(exarl.load_policy(tmp_path / "r").theta, run.theta)
    resumed = _resume(tmp_path / "r")
    full = exarl.train(_config(), out=tmp_path / "full")
    np.testing.assert_array_equal(resumed.theta, full.theta)


def test_callbacks_see_the_row_the_built_in_ones_wrote(tmp_path):
    """The built-in callbacks run first on the same row: a user's callback sees the evaluation's
    columns exactly when metrics.csv has them, and the checkpoints the built-in one saved."""
    seen = []

    def watch(row, run_dir):
        seen.append((row["iteration"], row.get("eval_return"), run_dir.checkpoints.latest().state.iteration
                     if row["iteration"] >= 2 else None))

    run = exarl.train(_config(train={"iterations": 4, "eval_every": 2}), out=tmp_path / "r", callbacks=[watch])
    assert [s[0] for s in seen] == [r["iteration"] for r in run.metrics] == [1, 2, 3, 4]
    assert [s[1] for s in seen] == [r["eval_return"] for r in run.metrics]
    assert [s[1] is None for s in seen] == [True, False, True, False]
    assert [s[2] for s in seen] == [None, 2, 2, 4]


def test_episodes_per_candidate_average(tmp_path):
    run = exarl.train(_config(agent={"episodes_per_candidate": 2}, train={"iterations": 1}), out=tmp_path / "r")
    assert run.state.env_steps == 8 * 2 * 50


@pytest.mark.parametrize("init", ["zero", "random"])
def test_init(tmp_path, init):
    config = _config(agent={"init": init}, train={"iterations": 0})
    run = exarl.train(config, out=tmp_path / init)
    assert (np.count_nonzero(run.theta) == 0) == (init == "zero")


def test_lstm_policy_trains_and_reloads(tmp_path):
    run = exarl.train(_config(policy={"kind": "lstm", "hidden": [4, 4]}, train={"iterations": 2}),
                      out=tmp_path / "r")
    policy = exarl.load_policy(run.path)
    a1 = policy(np.array([1.0, 0.0, 0.0]))
    assert a1.shape == (1,) and -2.0 <= a1[0] <= 2.0


def test_each_object_of_a_run_is_built_once(tmp_path):
    """A run builds one pool of batch x episodes env copies (no probe, no second policy or pool),
    and a resumed run reads its checkpoint once."""
    config = _config({"env": {"id": "tests.helpers:CountedEnv"}, "policy": {"kind": "linear"},
                      "agent": {"n_directions": 3, "episodes_per_candidate": 2},
                      "train": {"iterations": 4, "eval_every": 2, "eval_episodes": 3, "batch": 2,
                                "checkpoint_every": 2}})
    CountedEnv.built = 0
    exarl.train(_config(config.to_dict(), train={"iterations": 2}), out=tmp_path / "r")
    assert CountedEnv.built == 2 * 2
    reads, listening = [], [True]  # an audit hook cannot be removed: it stops listening instead
    sys.addaudithook(lambda event, args: listening and event == "open" and "ckpt_" in str(args[0])
                     and "r" in str(args[1]) and reads.append(Path(args[0]).name))
    CountedEnv.built = 0
    run = _resume(tmp_path / "r", config)
    listening.clear()
    assert run.state.iteration == 4 and CountedEnv.built == 2 * 2
    assert reads == ["ckpt_000002.npz"]


def test_a_built_run_is_the_bare_ask_tell_loop(tmp_path):
    """The session, the trainer and its evaluations, checkpoints and metrics add nothing to the
    algorithm: theta is that of a bare ask / run / tell loop over an actor."""
    config = _config(agent={"init": "random"})
    run = exarl.train(config, out=tmp_path / "r")
    actor = make_actor(config, 2 * config.agent.n_directions)
    agent = ARS(actor.policy.n_params, config.agent, config.train.seed)
    theta0 = actor.policy.initial_params("random", seeding.generator(config.train.seed, seeding.INIT))
    state = agent.init(theta0, actor.obs_dim)
    for _ in range(config.train.iterations):
        spec = agent.ask(state)
        state, _ = agent.tell(state, spec, LocalSync(actor).run_candidates(spec))
    actor.close()
    np.testing.assert_array_equal(run.theta, state.theta)
    np.testing.assert_array_equal(run.state.obs_stats.m2, state.obs_stats.m2)
