"""Start a workflow on every rank of an MPI job.

``start(config, world)`` is called on every rank with the same config. On world rank 0 it
returns the Workflow the Trainer drives; on every other rank it serves (acts, or helps its
group's env) until the learner stops, and returns None.
"""

from __future__ import annotations

from typing import Any

from exarl.actor import Actor, build_policy, probe_spaces
from exarl.agents import agent_type
from exarl.config import Config
from exarl.jobs import EvalSpec
from exarl.workflows.beacon import Beacon
from exarl.workflows.bell import Bell
from exarl.workflows.comm import Layout
from exarl.workflows.dynamic import DynamicLearner, TaskSizer
from exarl.workflows.tasks import Codec, Runner


def task_sizer(config: Config, n_actors: int) -> TaskSizer:
    """Candidates per async/rma task: ``train.task_size``, or (0) about size / (4 x actors) to start
    with, grown while tasks are too cheap to pay for their round trip (whole units of the agent's
    spec, e.g. +/- pairs, when staleness > 0). ``size``: the agent's candidates per iteration."""
    t, agent = config.train, agent_type(config.agent.kind)
    size = agent.population_size(config.agent)
    unit = agent.spec_type.unit if t.max_staleness > 0 else 1
    base = t.task_size or max(1, size // (4 * n_actors))
    return TaskSizer(-(-base // unit) * unit, -(-size // n_actors), adaptive=t.task_size == 0, unit=unit)


def start(config: Config, world: Any):
    """On world rank 0 the Workflow the trainer drives; on any other rank serve until the learner
    stops, then None. The agent is known here only by its spec type and population size."""
    layout = Layout.of(world, config)
    agent = agent_type(config.agent.kind)
    t, size = config.train, agent.population_size(config.agent)
    sync = t.workflow == "sync"
    sizer = None if sync else task_sizer(config, layout.n_actors)
    batch = t.batch or (-(-size // layout.n_actors) if sync else sizer.base)
    grow_to = None if t.batch or sync else sizer.largest
    actor = Actor(config, batch, comm=layout.group, max_batch=grow_to) if not layout.is_learner or sync else None
    spaces = (actor.pool.observation_space, actor.pool.action_space) if actor else probe_spaces(config.env)
    policy, _ = build_policy(config, *spaces)
    codec = Codec((agent.spec_type, EvalSpec), policy.n_params, policy.obs_dim)
    role = ("learner+actor" if sync else "learner") if layout.is_learner else \
        "actor" if layout.is_actor else "env-group member"
    me = world.Get_rank()
    beacon = Beacon.open(me, role)
    runner = Runner(actor, codec, layout.group, beacon) if actor else None
    if layout.is_member:
        try:
            runner.serve_members()
        finally:
            actor.close()
        return None

    leaders = layout.leaders
    roles = dict(leaders.allgather((me, role)))  # world rank -> role, in leaders order
    bell = Bell.of(leaders)
    world_ranks = list(roles)
    max_rows = max(size, t.eval_episodes)
    slots = 2 * t.max_staleness + 4

    if sync:
        from exarl.workflows.sync import MpiSync, serve_sync

        if layout.is_learner:
            return MpiSync(runner, leaders, codec, roles, world_ranks, t.task_timeout_s, bell)
        _serve(actor, serve_sync, runner, leaders, codec, me, bell)
        return None

    if t.workflow == "async":
        from exarl.workflows.async_ import AsyncTransport, serve_async

        if not layout.is_learner:
            _serve(actor, serve_async, runner, leaders, codec, me, max_rows, bell)
            return None
        transport = AsyncTransport(leaders, codec, world_ranks, max_rows, bell)
    else:
        from exarl.workflows.rma import RmaTransport, serve_rma

        if not layout.is_learner:
            _serve(actor, serve_rma, runner, leaders, codec, me, max_rows, max_rows, slots, bell)
            return None
        transport = RmaTransport(leaders, codec, world_ranks, max_rows, max_rows, slots, bell)
    return DynamicLearner(transport, codec.obs_dim, layout.n_actors, roles, t.max_staleness,
                          sizer, t.iterations, t.task_timeout_s)


def _serve(actor: Actor, loop, *args) -> None:
    try:
        loop(*args)
    finally:
        actor.close()
