"""One place builds a run: from a checked :class:`~exarl.config.Config` to a trainer, each object once.

:func:`build`, top to bottom:

1. BLAS threads pinned (``train.blas_threads``);
2. the agent's class: its candidates per iteration and its job spec type;
3. this process's actor -- its env pool, and the policy for that pool's spaces -- or, on an MPI
   learner that does not act, the spaces probed from one env copy;
4. the workflow over it: in process, or on the ranks of an MPI job (:mod:`exarl.workflows.mpi`);
5. the agent, for the policy's parameters;
6. the run directory, new, or resumed from its newest usable checkpoint (read once);
7. the trainer, handed all of them.

``exarl train`` and :func:`exarl.train` are parse -> :func:`build` -> :meth:`Session.train` -> report.
"""

from __future__ import annotations

import signal
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from exarl import seeding
from exarl.actor import Actor
from exarl.agents import agent_type, make_agent
from exarl.callbacks import Callback
from exarl.config import Config
from exarl.envs import make_pool, probe_spaces
from exarl.errors import ExarlError
from exarl.jobs import EvalSpec
from exarl.policies import ActionHead, Policy
from exarl.policy_file import policy_meta
from exarl.runs import Checkpoint, RunDir
from exarl.threads import pin_blas_threads
from exarl.trainer import Run, Trainer
from exarl.workflows import Workflow, mpi
from exarl.workflows.comm import Layout, WorkerError, check_launch
from exarl.workflows.sync import LocalSync
from exarl.workflows.tasks import Codec


@dataclass
class Session:
    """A built run, ready to train: its config, the trainer and where it starts (``origin``: the
    initial state, or the checkpoint resumed, with the ``skipped`` newer ones)."""

    config: Config
    trainer: Trainer
    origin: Checkpoint
    resumed: bool
    under_mpi: bool

    @property
    def run_dir(self) -> RunDir:
        return self.trainer.run_dir

    def train(self) -> Run:
        """Train to the end of the run, then close the workflow (not after a failure under MPI: the
        job is aborted instead). A run failing before its first checkpoint leaves nothing behind."""
        run_dir, failed = self.run_dir, True
        try:
            run = self.trainer.train(self.origin.state, self.origin.wall_time_s)
            failed = False
            return run
        except WorkerError as err:
            raise WorkerError(f"{err}; checkpoint kept: continue with exarl train --resume {run_dir.path}") from None
        except ExarlError as err:
            if self.resumed or run_dir.checkpoints.paths():
                raise
            gone = run_dir.discard()
            what = f"{run_dir.path} removed" if gone else f"the files it wrote in {run_dir.path} removed"
            raise type(err)(f"{err} (nothing trained: {what})") from None
        finally:
            if not (failed and self.under_mpi):
                self.trainer.workflow.close()


def build(config: Config, out: str | Path | None = None, resume: RunDir | None = None, comm: Any = None,
          callbacks: Sequence[Callback] = ()) -> Session | None:
    """Build the run of ``config``: into a new run directory ``out`` (None: under runs/), or
    continuing ``resume``; on the ranks of ``comm`` if given. None on an MPI rank other than 0,
    once it has served the job to its end."""
    t = config.train
    if resume is None:
        RunDir.check_new(out)  # a bad --out fails before any env is built
    pin_blas_threads(t.blas_threads)
    kind = agent_type(config.agent.kind)
    if comm is None:
        check_launch(t.workflow, t.procs_per_env, 1)
        actor = make_actor(config, t.batch or kind.population_size(config.agent))
        workflow, policy, head = LocalSync(actor), actor.policy, actor.head
    else:
        started = _start_mpi(config, comm, kind)
        if started is None:
            return None
        workflow, policy, head = started
    agent = make_agent(config.agent, policy.n_params, t.seed)
    if resume is None:
        theta0 = policy.initial_params(config.agent.init, seeding.generator(t.seed, seeding.INIT))
        origin = Checkpoint(agent.init(theta0, policy.obs_dim), 0.0)
        run_dir = RunDir.create(out, config.to_toml(), config.env.id)
    else:
        origin, run_dir = resume.checkpoints.latest(policy.n_params, policy.obs_dim), resume
        run_dir.save_config(config.to_toml())
        run_dir.metrics.truncate(origin.state.iteration)
    if comm is not None:
        from exarl.workflows.beacon import announce_run_dir

        announce_run_dir(run_dir.path)
    trainer = Trainer(agent, workflow, run_dir, t, policy_meta(config.env, policy, head), callbacks,
                      fixed_eval_seeds=config.agent.env_seeds == "fixed")
    return Session(config, trainer, origin, resume is not None, comm is not None)


def make_actor(config: Config, batch: int, max_batch: int | None = None, comm: Any = None) -> Actor:
    """An actor stepping ``batch`` candidates together (its pool growing up to ``max_batch``), with
    the configured policy for its env's spaces; ``comm`` goes to envs that take it."""
    pools = partial(make_pool, config.env, comm=comm)
    episodes = config.agent.episodes_per_candidate
    pool = pools(batch * episodes)
    policy, head = config.policy.build(pool.observation_space, pool.action_space)
    return Actor(pool, policy, head, episodes, pools, max_batch)


def _start_mpi(config: Config, world: Any, kind: type) -> tuple[Workflow, Policy, ActionHead] | None:
    """This rank's part of the MPI job: on rank 0 the workflow and the policy; elsewhere None
    once the job is served."""
    t = config.train
    if world.Get_rank() != 0:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # rank 0 handles Ctrl-C and checkpoints
    layout = Layout.of(world, t.workflow, t.procs_per_env)
    plan = mpi.Plan(t.workflow, kind.population_size(config.agent), kind.spec_type.unit, t.batch, t.task_size,
                    t.max_staleness, t.task_timeout_s, t.eval_episodes, t.iterations)
    actor = make_actor(config, *plan.actor_batch(layout.n_actors), comm=layout.group) if layout.acts else None
    policy, head = (actor.policy, actor.head) if actor else config.policy.build(*probe_spaces(config.env))
    workflow = mpi.start(layout, plan, actor, Codec((kind.spec_type, EvalSpec), policy.n_params, policy.obs_dim))
    return None if workflow is None else (workflow, policy, head)
