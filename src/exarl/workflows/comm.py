"""The MPI side of the workflows: who is the learner, who acts, env groups, polite waiting.

Everything here takes a communicator; nothing runs at import time and nothing imports
``mpi4py`` unless MPI is actually in use (``exarl train`` without ranks never touches it).

Rank layout over ``COMM_WORLD`` of size W, with g = ``train.procs_per_env``:

* ``sync``: groups of g consecutive ranks; every group's first rank is an actor; world rank 0
  is also the learner. W / g actors.
* ``async`` / ``rma``: world rank 0 is the learner only; ranks 1..W-1 form groups of g.
  (W - 1) / g actors.

The learner and the actors (group leaders) share ``leaders``; a group's ranks share
``group`` (size g), which the env constructor receives as ``comm``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from exarl.errors import ConfigError, ExarlError
from exarl.workflows.bell import Bell

LAUNCHER_SIZE_VARS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE", "SLURM_NTASKS")
"""Environment variables through which launchers (Hydra, Open MPI, PMIx, srun) announce the job size."""


class WorkerError(ExarlError, RuntimeError):
    """An actor raised, died or timed out; the message names the rank and the task."""


def launched_size() -> int:
    """World size announced by an MPI launcher in the environment (1 when not launched)."""
    if "PMI_RANK" not in os.environ and "OMPI_COMM_WORLD_RANK" not in os.environ and \
            "PMIX_RANK" not in os.environ and "SLURM_PROCID" not in os.environ:
        return 1
    for var in LAUNCHER_SIZE_VARS:
        try:
            return max(1, int(os.environ[var]))
        except (KeyError, ValueError):
            continue
    return 1


def world() -> Any | None:
    """``MPI.COMM_WORLD`` when this process runs under an MPI launcher with > 1 rank, else None."""
    if launched_size() <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError as err:
        raise ConfigError(f"running under an MPI launcher but mpi4py is missing ({err}): "
                          "pip install 'exarl[mpi]'") from None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.Get_size() > 1 else None


def check_launch(workflow: str, procs_per_env: int, procs: int) -> None:
    """Raise ConfigError if ``procs`` ranks cannot run ``workflow`` with ``procs_per_env`` ranks per env."""
    if procs < 1:
        raise ConfigError(f"-n {procs}: the number of MPI ranks must be >= 1")
    if workflow in ("async", "rma") and procs < 2:
        raise ConfigError(f"train.workflow = {workflow!r} needs >= 2 MPI ranks (a learner and an actor), "
                          f"got {procs}: use -n 2 or more, or --workflow sync")
    actor_ranks = procs if workflow == "sync" else procs - 1
    if actor_ranks % procs_per_env:
        raise ConfigError(f"train.procs_per_env = {procs_per_env} does not divide the {actor_ranks} actor ranks "
                          f"of {procs} ranks with workflow {workflow!r}"
                          + ("" if workflow == "sync" else " (rank 0 is the learner)"))


@dataclass
class Layout:
    """This rank's place in the job (see the module docstring)."""

    world: Any
    leaders: Any | None
    """Learner + actors; None on a group member that is not its group's leader."""
    group: Any | None
    """This rank's env group (None on a learner that does not act)."""
    is_learner: bool
    is_actor: bool
    n_actors: int

    @property
    def is_member(self) -> bool:
        """A group rank that only helps its leader's env."""
        return not self.is_learner and not self.is_actor

    @property
    def acts(self) -> bool:
        """Whether this rank runs an actor's env copies (an actor, a group member, or the sync learner)."""
        return self.group is not None

    @classmethod
    def of(cls, world: Any, workflow: str, procs_per_env: int) -> Layout:
        """The layout of ``world`` for ``workflow`` with groups of ``procs_per_env`` ranks."""
        size, rank = world.Get_size(), world.Get_rank()
        check_launch(workflow, procs_per_env, size)
        g = procs_per_env
        sync = workflow == "sync"
        first = 0 if sync else 1  # first actor rank
        if rank < first:
            color, group_rank = size, 0  # the learner: a group of its own, never used
        else:
            color, group_rank = (rank - first) // g, (rank - first) % g
        group = world.Split(color, rank)
        is_leader = group_rank == 0
        from mpi4py import MPI

        leaders = world.Split(0 if is_leader else MPI.UNDEFINED, rank)
        if leaders == MPI.COMM_NULL:
            leaders = None
        return cls(world, leaders, group if rank >= first else None, rank == 0, rank >= first and is_leader,
                   (size - first) // g)


BLOCKING = os.environ.get("EXARL_BLOCKING_WAIT", "") not in ("", "0")
"""Use the MPI library's own blocking wait (fine with a core per rank, or MPICH's
``MPIR_CVAR_ENABLE_HEAVY_YIELD=1``) instead of polling with sleeps."""


class Backoff:
    """Polite polling: retry at once, then yield the core, then sleep (doubling up to ``max_s``).

    Blocking MPI waits busy-spin a core; with more ranks than cores (or actors next to a
    simulation) idle ranks must make way. For the first ``yield_s`` of a wait a rank only
    yields (``sched_yield``: immediate when a core is free, so a message is seen within
    microseconds); after that it sleeps. ``EXARL_POLL_YIELD_S`` and ``EXARL_POLL_MAX_S``
    override the two.

    With a :class:`~exarl.workflows.bell.Bell` a rank sleeps until a sender rings it (or
    ``idle_s`` passes): no polling while nothing is on its way. A ring gives credit for one
    message; while credit is left (a message announced but not yet complete: a large one
    needs both ends to progress), the rank polls on the short schedule, woken early by rings.
    """

    def __init__(self, max_s: float | None = None, yield_s: float | None = None, first_s: float = 2e-5,
                 bell: Bell | None = None, idle_s: float = 0.05):
        self.max_s = float(os.environ.get("EXARL_POLL_MAX_S", 1e-3)) if max_s is None else max_s
        self.yield_s = float(os.environ.get("EXARL_POLL_YIELD_S", 2e-3)) if yield_s is None else yield_s
        self.first_s = first_s
        self.bell, self.idle_s = bell, idle_s
        self._credit = 0
        self.reset()

    def reset(self, completed: int = 0) -> None:
        """A new wait, or ``completed`` messages arrived: poll on the short schedule again."""
        self._since, self._sleep = time.perf_counter(), self.first_s
        self._credit = max(0, self._credit - completed)

    def pause(self) -> None:
        if self.bell is not None:
            self._ring_pause()
        elif time.perf_counter() - self._since < self.yield_s:
            os.sched_yield()
        else:
            time.sleep(self._sleep)
            self._sleep = min(2 * self._sleep, self.max_s)

    def _ring_pause(self) -> None:
        if self._credit == 0:
            self._credit = self.bell.sleep(self.idle_s)
            self._sleep = self.first_s
            return
        rings = self.bell.sleep(self._sleep)
        self._credit += rings
        if rings:
            self._sleep = self.first_s
        elif self._sleep >= self.max_s:  # the announced messages arrived unseen (before their rings)
            self._credit = 0
        else:
            self._sleep = min(2 * self._sleep, self.max_s)


def wait(request: Any, backoff: Backoff | None = None) -> float:
    """Complete an MPI request by polling (see Backoff); returns the seconds waited."""
    t0 = time.perf_counter()
    wait_all([request], backoff)
    return time.perf_counter() - t0


def wait_all(requests: list, backoff: Backoff | None = None, deadline: float | None = None) -> bool:
    """Complete MPI requests by polling; False if ``deadline`` (a perf_counter time) passed first.

    A poll that completes some request is followed by another at once: a progress call may
    deliver only one message, and n messages must not cost n sleep intervals.
    """
    if not requests:
        return True
    from mpi4py import MPI

    if BLOCKING and deadline is None:
        MPI.Request.Waitall(requests)
        return True
    backoff = backoff or Backoff()
    backoff.reset()
    while True:
        done = MPI.Request.Testsome(requests)
        if done is None:  # every request complete
            return True
        if done:
            backoff.reset(len(done))
            continue
        if deadline is not None and time.perf_counter() > deadline:
            return False
        backoff.pause()
