"""Which rank died, and on what: each rank's pid and current task, readable after the job ends.

An MPI launcher ends the whole job when one rank is killed (SIGKILL, the OOM killer), so no
rank lives to say which one it was. ``exarl train -n P`` therefore hands the ranks a job
directory (``$EXARL_JOB_DIR``). Every rank maps a small file there and keeps its pid and its
current task in it -- plain memory stores, no system call in the hot loop -- and the launcher
(:func:`watch`) waits on the ranks' pids. If the job ends abnormally, it names the first rank
that died and the task that rank was running. The directory also carries rank 0's last words
(the run directory, a final error line), which the launcher prints itself: an MPI abort can
drop output still in flight.

Ranks on another host than the launcher (a multi-node ``mpiexec``) are not watched; under
``srun`` Slurm names a killed task itself.
"""

from __future__ import annotations

import atexit
import os
import select
import socket
import subprocess
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exarl.workflows.kinds import describe_task

JOB_DIR_VAR = "EXARL_JOB_DIR"
FIELDS = ("pid", "host", "role", "state", "kind", "iteration", "start", "stop")
ROLES = ("learner", "learner+actor", "actor", "env-group member")
IDLE, BUSY, DONE = range(3)
RUN_DIR_FILE, ERRORS_FILE = "run_dir", "errors"


def _host_id() -> int:
    return zlib.crc32(socket.gethostname().encode())


def _job_dir() -> Path | None:
    """The launcher's job directory, if it started this process (and the directory is on this host)."""
    job_dir = os.environ.get(JOB_DIR_VAR)
    return Path(job_dir) if job_dir and os.path.isdir(job_dir) else None


@dataclass(frozen=True)
class RankState:
    """A rank's last published state."""

    rank: int
    pid: int
    host: int
    role: str
    state: int
    kind: int
    iteration: int
    start: int
    stop: int

    def doing(self) -> str:
        """What the rank was running, in words."""
        if self.state != BUSY:
            return "between tasks"
        return f"while running iteration {self.iteration}, {describe_task(self.kind, self.start, self.stop)}"


class Beacon:
    """This rank's slot in the job directory."""

    def __init__(self, path: Path, role: str):
        self._slot = np.memmap(path, dtype=np.int64, mode="w+", shape=(len(FIELDS),))
        self._slot[:4] = os.getpid(), _host_id(), ROLES.index(role), IDLE
        atexit.register(self.done)

    @classmethod
    def open(cls, rank: int, role: str) -> Beacon | None:
        """This rank's beacon when the launcher asked for one (and its directory exists here)."""
        job_dir = _job_dir()
        return cls(job_dir / f"rank-{rank}", role) if job_dir else None

    def busy(self, kind: int, iteration: int, start: int, stop: int) -> None:
        self._slot[4:] = kind, iteration, start, stop
        self._slot[3] = BUSY

    def idle(self) -> None:
        self._slot[3] = IDLE

    def done(self) -> None:
        self._slot[3] = DONE


def record_error(line: str) -> bool:
    """Leave an error line for the launcher to print; False when not started by it."""
    job_dir = _job_dir()
    if job_dir is None:
        return False
    with open(job_dir / ERRORS_FILE, "a") as f:
        f.write(line + "\n")
    return True


def errors(job_dir: Path) -> str:
    """The error lines ranks left (see :func:`record_error`)."""
    path = Path(job_dir) / ERRORS_FILE
    return path.read_text() if path.exists() else ""


def announce_run_dir(path: Path) -> None:
    """Tell the launcher where the run directory is (rank 0, once it exists)."""
    job_dir = _job_dir()
    if job_dir:
        (job_dir / RUN_DIR_FILE).write_text(str(path))


def read(job_dir: Path) -> dict[int, RankState]:
    """Every rank's published state."""
    states = {}
    for path in Path(job_dir).glob("rank-*"):
        values = np.fromfile(path, dtype=np.int64)
        if len(values) == len(FIELDS) and values[0] > 0:
            rank = int(path.name.split("-")[1])
            pid, host, role, *rest = (int(v) for v in values)
            states[rank] = RankState(rank, pid, host, ROLES[role], *rest)
    return states


def watch(job: subprocess.Popen, job_dir: Path, ranks: int, poll_s: float = 0.05,
          together_s: float = 0.05) -> list[RankState]:
    """Wait for ``job`` (of ``ranks`` ranks) to end; the ranks that exited uncleanly first, as they
    were, those busy on a task first.

    Exits within ``together_s`` of the first count as one: a peer the MPI library aborts when its
    partner's connections close can finish dying before the killed rank itself (seen under load).
    The job directory is polled only until every rank has published its slot.
    """
    if not hasattr(os, "pidfd_open"):
        job.wait()
        return []
    job_fd = os.pidfd_open(job.pid)
    watched: dict[int, int] = {}  # pidfd -> rank
    seen: set[int] = set()
    first: list[RankState] = []
    first_at = None
    here = _host_id()

    def died(states: list[RankState]) -> None:
        nonlocal first_at
        now = time.perf_counter()
        unclean = [s for s in states if s.state != DONE]
        if unclean and (first_at is None or now - first_at <= together_s):
            first_at = first_at if first_at is not None else now
            first.extend(unclean)

    try:
        while True:
            for rank, state in (read(job_dir).items() if len(seen) < ranks else ()):
                if rank in seen:
                    continue
                seen.add(rank)
                if state.host != here:  # another host's pid means nothing here
                    continue
                try:
                    watched[os.pidfd_open(state.pid)] = rank
                except ProcessLookupError:  # gone before we looked
                    died([state])
            timeout = poll_s if len(seen) < ranks else None
            if first_at is not None:
                timeout = max(0.0, first_at + together_s - time.perf_counter())
            ready, _, _ = select.select([job_fd, *watched], [], [], timeout)
            exited = [fd for fd in ready if fd != job_fd]
            if exited:
                now = read(job_dir)
                died([now[watched[fd]] for fd in exited])
                for fd in exited:
                    del watched[fd]
                    os.close(fd)
            if job_fd in ready:
                break
    finally:
        for fd in (job_fd, *watched):
            os.close(fd)
    job.wait()
    return sorted(first, key=lambda s: s.state != BUSY)


def report(first: list[RankState]) -> str:
    """Words naming the rank(s) that died first and their task.

    Of ranks that ended together, the ones busy on a task are named (a rank killed while it works);
    the others, idle in MPI when the job was torn down, are only counted.
    """
    lead = [s for s in first if s.state == BUSY] or first[:1]
    words = "; ".join(f"rank {s.rank} ({s.role}, pid {s.pid}) died first, {s.doing()}" for s in lead)
    others = len(first) - len(lead)
    return words + (f" ({others} other rank{'s' if others > 1 else ''} ended with it, between tasks)" if others else "")


def run_dir(job_dir: Path) -> str | None:
    path = Path(job_dir) / RUN_DIR_FILE
    return path.read_text() if path.exists() else None

