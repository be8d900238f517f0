"""Start a workflow on every rank of an MPI job.

Every rank computes its :class:`~exarl.workflows.comm.Layout` and, from the same :class:`Plan`,
the batch of its actor (:meth:`Plan.actor_batch`); the caller builds that actor (where the
layout says the rank acts) and calls :func:`start`. On world rank 0 it returns the Workflow the
trainer drives; on every other rank it serves (acts, or helps its group's env) until the
learner stops, and returns None. The agent is known here only by its population, the unit of
its job spec and the codec of its specs; the actor only as what runs tasks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from exarl.workflows.beacon import Beacon
from exarl.workflows.bell import Bell
from exarl.workflows.comm import Layout
from exarl.workflows.dynamic import DynamicLearner, TaskSizer
from exarl.workflows.tasks import Codec, Runner

if TYPE_CHECKING:
    from exarl.actor import Actor


@dataclass(frozen=True)
class Plan:
    """What every rank of a job needs to take its part: the workflow, the agent's candidates per
    iteration (``population``, in whole ``unit``\\ s: e.g. +/- pairs), and the ``[train]`` keys
    that size tasks and bound waits."""

    workflow: str
    population: int
    unit: int
    batch: int
    task_size: int
    max_staleness: int
    task_timeout_s: float
    eval_episodes: int
    iterations: int

    def task_sizer(self, n_actors: int) -> TaskSizer:
        """Candidates per async/rma task: ``task_size``, or (0) about population / (4 x actors) to
        start with, grown while tasks are too cheap to pay for their round trip (whole units when
        staleness > 0)."""
        unit = self.unit if self.max_staleness > 0 else 1
        base = self.task_size or max(1, self.population // (4 * n_actors))
        return TaskSizer(-(-base // unit) * unit, -(-self.population // n_actors), adaptive=self.task_size == 0,
                         unit=unit)

    def actor_batch(self, n_actors: int) -> tuple[int, int | None]:
        """Candidates an actor steps together, and how far its pool may grow (None: it never grows):
        ``batch``, else its sync block, else its first task size growing with the tasks."""
        if self.workflow == "sync":
            return self.batch or -(-self.population // n_actors), None
        sizer = self.task_sizer(n_actors)
        return self.batch or sizer.base, None if self.batch else sizer.largest


def start(layout: Layout, plan: Plan, actor: Actor | None, codec: Codec):
    """On world rank 0 the Workflow the trainer drives; on any other rank serve until the learner
    stops, then None. ``actor``: this rank's, where ``layout.acts``."""
    world = layout.world
    sync = plan.workflow == "sync"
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
    max_rows = max(plan.population, plan.eval_episodes)
    slots = 2 * plan.max_staleness + 4

    if sync:
        from exarl.workflows.sync import MpiSync, serve_sync

        if layout.is_learner:
            return MpiSync(runner, leaders, codec, roles, world_ranks, plan.task_timeout_s, bell)
        _serve(actor, serve_sync, runner, leaders, codec, me, bell)
        return None

    if plan.workflow == "async":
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
    return DynamicLearner(transport, codec.obs_dim, layout.n_actors, roles, plan.max_staleness,
                          plan.task_sizer(layout.n_actors), plan.iterations, plan.task_timeout_s)


def _serve(actor: Actor, loop, *args) -> None:
    try:
        loop(*args)
    finally:
        actor.close()
