"""async: two-sided messages with dynamic load balancing.

The learner (world rank 0) keeps one receive posted per actor; an actor that reports gets
the next task at once, so a long episode delays only its own actor. A task message is a small
header (kind, job, candidate range) and, the first time an actor sees a job, the job's context
(the packed job spec: for ARS theta, normalizer, seeds and scalars): theta crosses the network
once per actor and job. The
scheduling (jobs, bounded staleness) is :class:`~exarl.workflows.dynamic.DynamicLearner`'s.
"""

from __future__ import annotations

import time

import numpy as np

from exarl.workflows.bell import Bell, ring
from exarl.workflows.comm import Backoff, wait
from exarl.workflows.dynamic import Job
from exarl.workflows.tasks import ERROR_ROOM, STOP, Codec, Report, Runner, describe_exception

TASK_TAG, RESULT_TAG = 21, 22
TASK_HEAD = 6


class AsyncTransport:
    """The learner's end: assign tasks to idle actors, collect their results."""

    def __init__(self, leaders, codec: Codec, world_ranks: list[int], max_rows: int, bell: Bell | None = None):
        from mpi4py import MPI

        self.MPI, self.comm, self.codec, self.bell = MPI, leaders, codec, bell
        self.world_ranks = world_ranks
        self.actors = list(range(1, leaders.Get_size()))
        size = codec.result_size(max_rows) + ERROR_ROOM
        self.bufs = {a: np.zeros(size) for a in self.actors}
        self.recvs = [leaders.Irecv(self.bufs[a], source=a, tag=RESULT_TAG) for a in self.actors]
        self.out = {a: np.zeros(TASK_HEAD + codec.ctx_size) for a in self.actors}
        self.sends: dict[int, object] = {}
        self.busy: dict[int, tuple[Job, int, float]] = {}
        self.known: dict[int, int] = {}  # actor -> job whose context it holds
        self.open: list[Job] = []
        self.next: dict[int, int] = {}

    def post(self, job: Job) -> bool:
        self.open.append(job)
        self.next[job.id] = 0
        self.open.sort(key=lambda j: (j.speculative, j.id))
        self._assign()
        return True

    def close(self, job: Job) -> int:
        if job in self.open:
            self.open.remove(job)
        return self.next.pop(job.id, len(job.tasks))

    def exhausted(self, job: Job) -> bool:
        return self.next.get(job.id, len(job.tasks)) >= len(job.tasks)

    def poll(self) -> list[Report]:
        reports = []
        done = self.MPI.Request.Testsome(self.recvs)
        for i in done or []:
            a = self.actors[i]
            reports.append(self.codec.unpack_result(self.bufs[a]))
            self.busy.pop(a, None)
            self.recvs[i] = self.comm.Irecv(self.bufs[a], source=a, tag=RESULT_TAG)
        self._assign()
        return reports

    def inflight(self) -> list[tuple[int, int, int, float]]:
        now = time.perf_counter()
        return [(self.world_ranks[a], job.id, task, now - t0) for a, (job, task, t0) in self.busy.items()]

    def _assign(self) -> None:
        for a in self.actors:
            if a in self.busy:
                continue
            job = next((j for j in self.open if self.next[j.id] < len(j.tasks)), None)
            if job is None:
                return
            task = self.next[job.id]
            self.next[job.id] += 1
            self._send(a, job, task)

    def _send(self, a: int, job: Job, task: int) -> None:
        if a in self.sends:
            self.sends.pop(a).Wait()  # long complete: the actor answered the previous one
        start, stop = job.tasks[task]
        buf = self.out[a]
        with_ctx = self.known.get(a) != job.id
        buf[:TASK_HEAD].view(np.int64)[:] = job.kind, job.id, start, stop, with_ctx, 0
        n = TASK_HEAD
        if with_ctx:
            self.codec.pack_context(job.kind, job.id, job.context, out=buf[TASK_HEAD:])
            self.known[a] = job.id
            n += self.codec.ctx_size
        self.sends[a] = self.comm.Isend([buf[:n], self.MPI.DOUBLE], dest=a, tag=TASK_TAG)
        ring(self.bell, a)
        self.busy[a] = (job, task, time.perf_counter())

    def shutdown(self) -> None:
        """Let running tasks finish (their results are dropped), then stop every actor."""
        self.open = []
        backoff = Backoff(bell=self.bell)
        while self.busy:
            if not self.poll():
                backoff.pause()
        for a in self.actors:
            if a in self.sends:
                self.sends.pop(a).Wait()
            buf = self.out[a]
            buf[:TASK_HEAD].view(np.int64)[:] = STOP, -1, 0, 0, 0, 0
            self.comm.Send([buf[:TASK_HEAD], self.MPI.DOUBLE], dest=a, tag=TASK_TAG)
            ring(self.bell, a)
        for req in self.recvs:
            req.Cancel()
            req.Wait()


def serve_async(runner: Runner, leaders, codec: Codec, world_rank: int, max_rows: int,
                bell: Bell | None = None) -> None:
    """An actor's loop under async: receive a task, run it, send the result; until STOP."""
    from mpi4py import MPI

    buf = np.zeros(TASK_HEAD + codec.ctx_size)
    out = np.zeros(codec.result_size(max_rows) + ERROR_ROOM)
    backoff, send_backoff = Backoff(bell=bell), Backoff()
    idle_s = comm_s = 0.0
    while True:
        idle_s += wait(leaders.Irecv(buf, source=0, tag=TASK_TAG), backoff)
        kind, job, start, stop, with_ctx, _ = (int(v) for v in buf[:TASK_HEAD].view(np.int64))
        if kind == STOP:
            runner.stop_members()
            return
        try:
            if with_ctx:
                runner.context(job, buf[TASK_HEAD:])
            partial, rollout = runner.run(kind, job, start, stop)
            msg = codec.pack_result(kind, job, start, stop, world_rank, partial, (rollout, comm_s, idle_s), out=out)
        except Exception as err:  # the learner stops the run, naming this rank and task
            msg = codec.pack_error(kind, job, start, stop, world_rank, describe_exception(err), out=out,
                                   limit=ERROR_ROOM)
        idle_s = 0.0
        t0 = time.perf_counter()
        request = leaders.Isend([msg, MPI.DOUBLE], dest=0, tag=RESULT_TAG)
        ring(bell, 0)
        wait(request, send_backoff)
        comm_s = time.perf_counter() - t0
