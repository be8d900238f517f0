"""Agents behind the learner/actor protocol: the ES against hand numbers, ``agent.kind``, and a
third agent with a job spec of its own run by the actor and the wire format unchanged."""

import numpy as np
import pytest

import exarl
from exarl import seeding
from exarl.agents import AGENTS, ARS, ES, AgentConfig, centered_ranks, es_step, make_agent
from exarl.config import load_config
from exarl.errors import AllCandidatesFailed, ConfigError
from exarl.jobs import EvalSpec, Results
from exarl.normalizer import RunningStats
from exarl.session import make_actor
from exarl.workflows.sync import LocalSync
from exarl.workflows.tasks import TRAIN, Codec, execute
from tests.helpers import BestRow, RowsSpec


def test_centered_ranks_hand_numbers():
    # sorted: 1 (rank 0), 2 and 2 (ranks 1 and 2: both 1.5), 3 (rank 3); / 3 - 0.5
    np.testing.assert_array_equal(centered_ranks([3.0, 1.0, 2.0, 2.0]), [0.5, -0.5, 0.0, 0.0])
    np.testing.assert_array_equal(centered_ranks([7.0]), [0.0])
    assert centered_ranks([1e9, -1e9, 0.0]).tolist() == centered_ranks([3.0, 1.0, 2.0]).tolist()  # scale-free


def test_es_step_hand_numbers():
    u_plus, u_minus = np.array([0.5, -0.5]), np.array([-1 / 6, 1 / 6])
    deltas = np.array([[1.0, 0.0], [0.0, 2.0]])
    # eta / (2 n sigma) = 0.1 / (2 * 2 * 0.5) = 0.05; sum (u+ - u-) delta = [2/3, -4/3]
    np.testing.assert_allclose(es_step(u_plus, u_minus, deltas, 0.1, 0.5), [0.05 * 2 / 3, -0.05 * 4 / 3], rtol=1e-14)


def _es(**kw):
    agent = ES(3, AgentConfig(kind="es", n_directions=3, step_size=0.2, noise=0.1, decay=0.5, **kw), seed=7)
    return agent, agent.init(np.zeros(3), obs_dim=2)


def test_es_tell_uses_every_direction_shaped_by_rank():
    agent, state = _es()
    returns = np.array([1.0, 0.0, 5.0, 2.0, 0.5, 4.0])  # ranks 2 0 5 3 1 4 -> u = rank / 5 - 0.5
    new, metrics = agent.tell(state, agent.ask(state), Results(returns, np.full(6, 10), RunningStats.empty(2)))
    u = np.array([2, 0, 5, 3, 1, 4]) / 5 - 0.5
    expected = 0.2 / (2 * 3 * 0.1) * ((u[0::2] - u[1::2]) @ seeding.directions(7, 0, [0, 1, 2], 3))
    np.testing.assert_allclose(new.theta, expected, rtol=1e-13)
    assert (new.step_size, new.noise, new.iteration, new.env_steps) == (0.1, 0.05, 1, 60)
    assert metrics["top_return"] == 5.0


def test_es_drops_a_failed_direction_and_refuses_all_failed():
    agent, state = _es()
    returns = np.array([np.nan, 0.0, 5.0, 2.0, 0.5, 4.0])
    new, metrics = agent.tell(state, agent.ask(state), Results(returns, np.ones(6), RunningStats.empty(2)))
    u = np.array([3, 1, 0, 2]) / 3 - 0.5  # ranks of 5, 2, 0.5, 4 among themselves
    expected = 0.2 / (2 * 2 * 0.1) * ((u[0::2] - u[1::2]) @ seeding.directions(7, 0, [1, 2], 3))
    np.testing.assert_allclose(new.theta, expected, rtol=1e-13)
    assert metrics["bad_candidates"] == 1
    with pytest.raises(AllCandidatesFailed):
        agent.tell(state, agent.ask(state), Results(np.full(6, np.nan), np.ones(6), RunningStats.empty(2)))


def test_agent_kind_selects_the_agent_and_refuses_unknown_kinds():
    assert set(AGENTS) == {"ars", "es"}
    assert type(make_agent(load_config(None, []).agent, 4, 0)) is ARS
    config = load_config(None, ['agent.kind="es"'])
    agent = make_agent(config.agent, 4, 9)
    assert type(agent) is ES and agent.seed == 9 and agent.size == 8
    with pytest.raises(ConfigError, match="agent.kind = 'cma' must be one of ars, es"):
        load_config(None, ['agent.kind="cma"'])


def test_es_and_ars_see_the_same_candidates_and_differ_in_the_update(tmp_path):
    base = ["env.id=CartPole-v1", "policy.kind=linear", "train.iterations=2", "train.eval_every=0"]
    ars = exarl.train(load_config(None, base), out=tmp_path / "ars")
    es = exarl.train(load_config(None, [*base, 'agent.kind="es"']), out=tmp_path / "es")
    assert ars.metrics[0]["return_mean"] == es.metrics[0]["return_mean"]  # iteration 0: same theta, same candidates
    assert not np.array_equal(ars.theta, es.theta)


def test_a_third_agent_with_its_own_spec_runs_unchanged_through_actor_workflow_and_wire():
    """The workflows never look inside a spec: a spec that ships parameter rows (not seeds) is
    packed, unpacked, executed by a Runner's ``execute`` and run by LocalSync like ARS's."""
    config = load_config(None, ["env.id=CartPole-v1", "policy.kind=linear", "agent.n_directions=2"])
    actor = make_actor(config, 4)
    rows = np.random.default_rng(0).normal(size=(4, actor.policy.n_params))
    agent = BestRow(rows)
    state = agent.init(None, actor.obs_dim)
    spec = agent.ask(state)
    codec = Codec((RowsSpec, EvalSpec), actor.policy.n_params, actor.obs_dim)
    _, _, back = codec.unpack_context(codec.pack_context(TRAIN, 3, spec))
    np.testing.assert_array_equal(back.params([2, 0]), rows[[2, 0]])
    part = execute(actor, TRAIN, back, 1, 3)
    whole = LocalSync(actor).run_candidates(spec)
    np.testing.assert_array_equal(part.returns, whole.returns[1:3])
    state, metrics = agent.tell(state, spec, whole)
    assert state["iteration"] == 1 and metrics["return_max"] == whole.returns.max()
    actor.close()
