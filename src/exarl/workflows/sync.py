"""sync: bulk-synchronous rounds; all 2N candidates of an iteration, then the update.

In process (one actor) it is the serial algorithm. Under MPI every round is two buffer
collectives on the learner+actors communicator: one ``Ibcast`` of the context (iteration
seeds and scalars, theta, frozen normalizer) and one ``Igatherv`` of the per-candidate
results; actor a runs the a-th contiguous block of candidates (:func:`~exarl.workflows.blocks`).
The learner (rank 0) acts on block 0. Results are bit-identical for any number of ranks: each
candidate's rollout depends only on its seeds, and :func:`~exarl.workflows.combine` reduces the
per-candidate sums in candidate order.
"""

from __future__ import annotations

import time

import numpy as np

from exarl.actor import Actor, Partial
from exarl.agents.ars import Candidates, Results
from exarl.normalizer import ObsNormalizer
from exarl.workflows import blocks, combine
from exarl.workflows.comm import Backoff, WorkerError, wait
from exarl.workflows.tasks import (ERROR, EVAL, RES_HEAD, STOP, TRAIN, Codec, EvalSpec, Report, Runner, TimingBook,
                                   describe_exception)

ERROR_ROOM = 64
"""Floats every rank's result slot can hold beyond its rows, for an error message (512 bytes)."""
DONE_TAG = 11


class LocalSync:
    """The in-process workflow: one actor runs every candidate, ``batch`` at a time."""

    def __init__(self, actor: Actor):
        self.actor = actor
        self.timing = TimingBook({0: "learner+actor"})

    def evaluate(self, candidates: Candidates) -> Results:
        t0 = time.perf_counter()
        part = self.actor.run(candidates, np.arange(candidates.size))
        self.timing.add(0, rollout_s=time.perf_counter() - t0, tasks=1)
        return combine([part], candidates.size, self.actor.obs_dim)

    def evaluate_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, seed: int, iteration: int,
                        episodes: int) -> np.ndarray:
        t0 = time.perf_counter()
        returns = self.actor.evaluate(theta, normalizer, seed, iteration, episodes)
        self.timing.add(0, rollout_s=time.perf_counter() - t0, tasks=1)
        return returns

    def take_timing(self, iteration: int, wall_s: float, update_s: float) -> list[dict]:
        return self.timing.take(iteration, wall_s, update_s)

    def close(self) -> None:
        self.actor.close()


class _Round:
    """One bulk-synchronous round as seen by any learner/actor rank (the collective part)."""

    def __init__(self, runner: Runner, leaders, codec: Codec, world_rank: int, timeout_s: float):
        self.runner, self.comm, self.codec = runner, leaders, codec
        self.rank, self.size = leaders.Get_rank(), leaders.Get_size()
        self.world_rank, self.timeout_s = world_rank, timeout_s
        self.ctx = np.zeros(codec.ctx_size)
        self.backoff = Backoff()
        self._idle = self._comm = 0.0
        self._done: tuple | None = None

    def receive(self) -> tuple[int, int, Candidates | EvalSpec | None]:
        """Actors: wait for the learner's next context."""
        self._idle += wait(self.comm.Ibcast(self.ctx, root=0), self.backoff)
        return self.codec.unpack_context(self.ctx)

    def layout(self, size: int) -> tuple[list[np.ndarray], np.ndarray]:
        parts = blocks(size, self.size)
        counts = np.array([self.codec.result_size(len(b)) + ERROR_ROOM for b in parts], dtype=np.int64)
        return parts, counts

    def contribute(self, kind: int, job: int, ctx, recv: np.ndarray | None = None) -> float:
        """Run this rank's block and join the gather; returns this rank's rollout seconds."""
        from mpi4py import MPI

        parts, counts = self.layout(ctx.size)
        block = parts[self.rank]
        start, stop = (int(block[0]), int(block[-1]) + 1) if len(block) else (0, 0)
        send = np.zeros(int(counts[self.rank]))
        rollout = 0.0
        try:
            self.runner.set_context(job, ctx)
            if stop > start:
                partial, rollout = self.runner.run(kind, job, start, stop)
            else:
                partial = Partial.of_returns(np.arange(0), np.zeros(0), self.codec.obs_dim)
            t0 = time.perf_counter()
            self.codec.pack_result(kind, job, start, stop, self.world_rank, partial, (rollout, self._comm, self._idle),
                                   out=send)
        except Exception as err:  # reported to the learner, which stops the run naming this rank
            t0 = time.perf_counter()
            self.codec.pack_error(kind, job, start, stop, self.world_rank, describe_exception(err), out=send,
                                  limit=int(counts[self.rank]) - RES_HEAD)
        self._idle = self._comm = 0.0
        if self.timeout_s > 0 and self.rank > 0:
            if self._done is not None:
                wait(self._done[1], self.backoff)
            note = np.array([job], dtype=np.int64)
            self._done = (note, self.comm.Isend(note, dest=0, tag=DONE_TAG))
        displs = np.concatenate([[0], np.cumsum(counts)[:-1]])
        recvspec = [recv, (counts, displs), MPI.DOUBLE] if recv is not None else None
        request = self.comm.Igatherv(send, recvspec, root=0)
        if recv is None:
            self._comm += wait(request, self.backoff)
        else:
            self._gather_wait = (request, t0)
        return rollout


class MpiSync:
    """The learner's side of sync under MPI (world rank 0, which also acts)."""

    def __init__(self, runner: Runner, leaders, codec: Codec, roles: dict[int, str], world_ranks: list[int],
                 timeout_s: float = 0.0):
        self.round = _Round(runner, leaders, codec, 0, timeout_s)
        self.world_ranks = world_ranks
        self.codec, self.runner = codec, runner
        self.timing = TimingBook(roles)
        self.timeout_s = timeout_s
        self._job = 0

    def _run(self, kind: int, ctx) -> list[Report]:
        t_start = time.perf_counter()
        self._job += 1
        r = self.round
        self.codec.pack_context(kind, self._job, ctx, out=r.ctx)
        wait(r.comm.Ibcast(r.ctx, root=0), r.backoff)
        parts, counts = r.layout(ctx.size)
        recv = np.zeros(int(counts.sum()))
        rollout = r.contribute(kind, self._job, ctx, recv)
        request, t_wait = r._gather_wait
        self._wait_gather(request, parts, ctx)
        done = time.perf_counter()
        reports, offset = [], 0
        for count in counts:
            reports.append(self.codec.unpack_result(recv[offset:offset + count]))
            offset += count
        for rep in reports:
            if rep.status == ERROR:
                raise WorkerError(f"rank {rep.rank} failed on iteration {ctx.iteration} {rep.task()}: {rep.error}")
            if rep.rank != 0:
                self.timing.add(rep.rank, rep.rollout_s, rep.comm_s, rep.idle_s, tasks=1)
        comm = (done - t_start) - rollout - (done - t_wait)
        self.timing.add(0, rollout, comm + (time.perf_counter() - done), done - t_wait, tasks=1)
        return reports

    def _wait_gather(self, request, parts, ctx) -> None:
        if self.timeout_s <= 0:
            wait(request, self.round.backoff)
            return
        from mpi4py import MPI

        comm, deadline = self.round.comm, time.perf_counter() + self.timeout_s
        backoff, reported = Backoff(), set()
        while not request.Test():
            status = MPI.Status()
            while comm.Iprobe(MPI.ANY_SOURCE, DONE_TAG, status):
                comm.Recv(np.zeros(1, dtype=np.int64), status.Get_source(), DONE_TAG)
                reported.add(status.Get_source())
            if time.perf_counter() > deadline:
                late = [r for r in range(1, comm.Get_size()) if r not in reported]
                noun = "candidates" if isinstance(ctx, Candidates) else "evaluation episodes"
                what = ", ".join(f"rank {self.world_ranks[r]} ({noun} {int(parts[r][0])}..{int(parts[r][-1])})"
                                 for r in late if len(parts[r]))
                raise WorkerError(f"iteration {ctx.iteration}: no result within train.task_timeout_s = "
                                  f"{self.timeout_s:g} s from {what}")
            backoff.pause()
        status = MPI.Status()
        while comm.Iprobe(MPI.ANY_SOURCE, DONE_TAG, status):  # drain, so no message is left over
            comm.Recv(np.zeros(1, dtype=np.int64), status.Get_source(), DONE_TAG)

    def evaluate(self, candidates: Candidates) -> Results:
        reports = self._run(TRAIN, candidates)
        return combine([r.partial for r in reports], candidates.size, self.codec.obs_dim)

    def evaluate_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, seed: int, iteration: int,
                        episodes: int) -> np.ndarray:
        reports = self._run(EVAL, EvalSpec(theta, normalizer, seed, iteration, episodes))
        return np.concatenate([r.partial.returns for r in reports])

    def take_timing(self, iteration: int, wall_s: float, update_s: float) -> list[dict]:
        return self.timing.take(iteration, wall_s, update_s)

    def close(self) -> None:
        r = self.round
        self.codec.pack_context(STOP, -1, None, out=r.ctx)
        wait(r.comm.Ibcast(r.ctx, root=0), r.backoff)
        self.runner.stop_members()
        self.runner.actor.close()


def serve_sync(runner: Runner, leaders, codec: Codec, world_rank: int, timeout_s: float) -> None:
    """An actor's loop under sync: each round, run my block and join the gather; until STOP."""
    r = _Round(runner, leaders, codec, world_rank, timeout_s)
    while True:
        kind, job, ctx = r.receive()
        if kind == STOP:
            runner.stop_members()
            return
        r.contribute(kind, job, ctx)
