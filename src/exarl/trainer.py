"""The training loop: ask -> workflow -> tell, then the callbacks (evaluation, metrics and
checkpoints among them: :mod:`exarl.callbacks`).

The trainer is handed everything it drives, built once (:mod:`exarl.session`): the agent, the
workflow, the run directory, its own settings (:class:`TrainConfig`, the ``[train]`` section)
and the policy file's description of the policy.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exarl.agents import SearchState
from exarl.callbacks import BUILTIN, Callback, keywords
from exarl.jobs import Agent, EvalSpec
from exarl.runs import RunDir
from exarl.workflows import WORKFLOWS, Workflow
from exarl.workflows.comm import WorkerError


# Every field's docstring documents its key (its first paragraph is the key's row in README.md's
# configuration table, :func:`exarl.config.config_table`).
@dataclass
class TrainConfig:
    """The trainer's settings, and the workflow's it starts: the ``[train]`` section."""

    iterations: int = 100
    """number of iterations (ask, rollouts, tell)"""
    max_env_steps: int = 0
    """stop once this many training env steps are done; 0 = no step budget"""
    seed: int = 0
    """one seed reproduces the whole run (directions, env seeds, init)"""
    eval_every: int = 10
    """evaluate the current policy every this many iterations (0 = only at the end)"""
    eval_episodes: int = 5
    """episodes per evaluation"""
    checkpoint_every: int = 10
    """write a checkpoint every this many iterations (and always at the end)"""
    keep_checkpoints: int = 3
    """number of most recent checkpoints kept"""
    batch: int = 0
    """candidates stepped together in one process (0 = all of this actor's candidates: its block
    under sync, its task under async/rma)"""
    workflow: str = "sync"
    """`sync`, `async` or `rma` (the latter two need MPI ranks: a learner and ≥ 1 actor)"""
    procs_per_env: int = 1
    """MPI ranks per environment (the env constructor gets the group communicator as `comm`)

    Groups of this many ranks run one env; the group's first rank is the actor."""
    max_staleness: int = 0
    """async/rma: accept results computed at θ_{j−s}, s ≤ this (0 = exact: the serial algorithm)

    With s > 0 idle actors start the next iterations' candidates around the current theta
    instead of waiting for the slowest rollout of this one."""
    task_size: int = 0
    """async/rma: candidates per task (0 = adaptive: about 2N / (4 × actors), larger while tasks
    would last under 2 ms)

    Grown up to 2N / actors; with max_staleness > 0 always whole antithetic pairs, so a +/- pair
    is evaluated at one theta."""
    task_timeout_s: float = 0.0
    """MPI workflows: stop cleanly, naming rank and task, if a task takes longer (0 = no limit)"""
    blas_threads: int = 1
    """BLAS/OpenMP threads of every training process (0 = the libraries' defaults)

    Small matrix products run fastest on one, and MPI ranks should not fight over cores."""

    def problems(self, max_size: int) -> list[tuple[bool, str]]:
        """``(is wrong, message)`` of every check of these settings; counts at most ``max_size``."""
        return [
            (self.iterations < 0, "train.iterations must be >= 0"),
            (self.seed < 0, f"train.seed = {self.seed} must be >= 0"),
            (self.max_env_steps < 0, "train.max_env_steps must be >= 0"),
            (self.eval_every < 0, "train.eval_every must be >= 0"),
            (self.eval_episodes < 1, "train.eval_episodes must be >= 1"),
            (self.eval_episodes > max_size, f"train.eval_episodes = {self.eval_episodes} must be <= {max_size:,}"),
            (self.checkpoint_every < 1, "train.checkpoint_every must be >= 1"),
            (self.keep_checkpoints < 1, "train.keep_checkpoints must be >= 1"),
            (self.batch < 0, "train.batch must be >= 0"),
            (self.batch > max_size, f"train.batch = {self.batch} must be <= {max_size:,}"),
            (self.workflow not in WORKFLOWS, f"train.workflow = {self.workflow!r} must be sync, async or rma"),
            (self.procs_per_env < 1, f"train.procs_per_env = {self.procs_per_env} must be >= 1"),
            (self.procs_per_env > max_size, f"train.procs_per_env = {self.procs_per_env} must be <= {max_size:,}"),
            (self.max_staleness < 0, f"train.max_staleness = {self.max_staleness} must be >= 0"),
            (self.max_staleness > 0 and self.workflow == "sync",
             f"train.max_staleness = {self.max_staleness} needs workflow async or rma (sync is exact)"),
            (self.task_size < 0, f"train.task_size = {self.task_size} must be >= 0"),
            (self.task_size > max_size, f"train.task_size = {self.task_size} must be <= {max_size:,}"),
            (self.task_timeout_s < 0, f"train.task_timeout_s = {self.task_timeout_s} must be >= 0"),
            (self.blas_threads < 0, f"train.blas_threads = {self.blas_threads} must be >= 0"),
            (self.blas_threads > 1024, f"train.blas_threads = {self.blas_threads} must be <= 1024"),
        ]


@dataclass
class Run:
    """A finished (or interrupted) training run."""

    path: Path
    state: SearchState
    metrics: list[dict] = field(default_factory=list)
    interrupted: bool = False
    stopped: bool = False
    """A callback returned False: the run ended there, checkpoint and policy written."""

    @property
    def theta(self) -> np.ndarray:
        return self.state.theta

    @property
    def final_eval(self) -> float | None:
        evals = [r["eval_return"] for r in self.metrics if r.get("eval_return") is not None]
        return evals[-1] if evals else None


class Trainer:
    """Drives one run of ``agent`` over ``workflow`` into ``run_dir``; after every iteration the
    built-in callbacks (:data:`exarl.callbacks.BUILTIN`: evaluation, metrics, checkpoints), then
    ``callbacks``, in order. ``policy_meta``: the policy file's description of the policy
    (:func:`exarl.policy_file.policy_meta`); ``fixed_eval_seeds``: evaluation episode e starts
    from env seed e (the agent's ``env_seeds = "fixed"``)."""

    def __init__(self, agent: Agent, workflow: Workflow, run_dir: RunDir, settings: TrainConfig, policy_meta: dict,
                 callbacks: Sequence[Callback] = (), fixed_eval_seeds: bool = False):
        self.agent, self.workflow, self.run_dir, self.settings = agent, workflow, run_dir, settings
        self.policy_meta, self.fixed_eval_seeds = policy_meta, fixed_eval_seeds
        self.callbacks = [(cb, keywords(cb)) for cb in (*BUILTIN, *callbacks)]

    def done(self, state: SearchState) -> bool:
        """Is the run at its end (iterations or env-step budget)?"""
        t = self.settings
        return state.iteration >= t.iterations or (t.max_env_steps > 0 and state.env_steps >= t.max_env_steps)

    def eval_due(self, state: SearchState) -> bool:
        """Is an evaluation due after ``state``'s iteration?"""
        every = self.settings.eval_every
        return self.done(state) or (every > 0 and state.iteration % every == 0)

    def train(self, state: SearchState, wall_time_s: float = 0.0) -> Run:
        """Train from ``state`` (``wall_time_s`` already spent on it) to the end of the run."""
        t, run_dir = self.settings, self.run_dir
        start = time.perf_counter() - wall_time_s
        interrupted = stopped = False
        try:
            try:
                while not self.done(state):
                    t0 = time.perf_counter()
                    spec = self.agent.ask(state)
                    results = self.workflow.run_candidates(spec)
                    t1 = time.perf_counter()
                    state, row = self.agent.tell(state, spec, results)
                    t2 = time.perf_counter()
                    row.update(iteration=state.iteration, env_steps=state.env_steps, wall_time_s=t2 - start,
                               rollout_s=t1 - t0, update_s=t2 - t1, eval_s=0.0)
                    if self._callbacks_stop(row, state):
                        stopped = True
                        break
            except KeyboardInterrupt:
                interrupted = True
            except WorkerError:  # an actor failed: keep the last complete iteration, then report
                run_dir.checkpoints.save(state, time.perf_counter() - start, t.keep_checkpoints)
                raise
            run_dir.checkpoints.save(state, time.perf_counter() - start, t.keep_checkpoints)
            self.save_policy(state)
        finally:
            run_dir.metrics.close()  # the metrics and timing files it kept open
        return Run(run_dir.path, state, run_dir.metrics.rows(), interrupted, stopped)

    def _callbacks_stop(self, row: dict, state: SearchState) -> bool:
        """Call every callback on ``row``; did one return False?"""
        offered = {"state": state, "run_dir": self.run_dir, "trainer": self}
        answers = [cb(row, **{k: offered[k] for k in names}) for cb, names in self.callbacks]
        return any(a is False for a in answers)

    def eval_spec(self, state: SearchState) -> EvalSpec:
        """The evaluation of ``state``'s theta itself: ``eval_episodes`` seeded episodes."""
        t = self.settings
        return EvalSpec(state.theta, self.agent.normalizer(state), t.seed, state.iteration, t.eval_episodes,
                        fixed_seeds=self.fixed_eval_seeds)

    def evaluate(self, state: SearchState) -> np.ndarray:
        """Returns of theta itself on its evaluation episodes (no normalizer update)."""
        return self.workflow.evaluate(self.eval_spec(state))

    def save_policy(self, state: SearchState) -> None:
        meta = {**self.policy_meta, "iteration": state.iteration, "env_steps": state.env_steps}
        self.run_dir.save_policy(state.theta, self.agent.normalizer(state), meta)
