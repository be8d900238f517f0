"""rma: one-sided MPI. The learner exposes jobs in windows; actors claim, read and write alone.

Windows live on the learner (leaders rank 0; the actors expose nothing) and stay in one
passive-target epoch (``Lock_all``) for the whole run; ``Flush`` completes operations. Job g
uses slot g mod R of every window:

* ``ctrl`` (int64): ``posted`` (newest job id), ``stop``; per slot a claim counter holding
  ``g << 32 | next task`` and a completion counter; per actor its current claim (job, task).
* ``board`` (int64): per slot the job id, kind, number of tasks and the task ranges.
* ``ctx`` (float64): per slot the job's context (the packed job spec).
* ``res`` (float64): per slot one result header per task and one row per candidate; per actor
  room for an error message.

An actor claims the next task of job g with one ``Fetch_and_op(SUM, 1)`` on the slot's claim
counter: the atomic add hands every task to exactly one actor. A returned job id newer than g
means the slot moved on and the claim is for that newer job; an index past the job's task
count means the job is used up (or closed: the learner adds 2**31 to close it, which also tells
it how many tasks were claimed). The actor ``Get``s the context once per job, runs the task,
``Put``s rows and header, flushes, and ``Accumulate``s 1 into the slot's completion counter,
which the learner polls (its own memory) -- no two-sided message in the loop.
"""

from __future__ import annotations

import time

import numpy as np

from exarl.workflows.bell import Bell, ring
from exarl.workflows.comm import Backoff
from exarl.workflows.dynamic import Job
from exarl.workflows.tasks import ERROR, ERROR_ROOM, OK, RES_HEAD, Codec, Report, Runner, describe_exception

CLOSED = 1 << 31
LOW = (1 << 32) - 1


class _Windows:
    """The four windows and their layout; created collectively on the learner+actors comm."""

    def __init__(self, leaders, codec: Codec, slots: int, max_tasks: int, max_rows: int):
        from mpi4py import MPI

        self.MPI, self.comm, self.codec = MPI, leaders, codec
        self.R, self.T = slots, max_tasks
        n_ranks = leaders.Get_size()
        root = leaders.Get_rank() == 0
        # ctrl: [posted, stop] + claim[R] + done[R] + claims[n_ranks, 2]
        self.CLAIM, self.DONE, self.WHO = 2, 2 + slots, 2 + 2 * slots
        ctrl_n = self.WHO + 2 * n_ranks
        self.BOARD = 4 + 2 * max_tasks  # per slot: job, kind, n_tasks, - , ranges
        self.RES_SLOT = max_tasks * RES_HEAD + max_rows * codec.row
        self.ERR = slots * self.RES_SLOT
        sizes = {"ctrl": (ctrl_n, 8), "board": (slots * self.BOARD, 8), "ctx": (slots * codec.ctx_size, 8),
                 "res": (self.ERR + n_ranks * ERROR_ROOM, 8)}
        self.win, self.mem = {}, {}
        for name, (n, unit) in sizes.items():
            win = MPI.Win.Allocate(n * unit if root else 0, unit, comm=leaders)
            self.win[name] = win
            if root:
                dtype = np.float64 if name in ("ctx", "res") else np.int64
                self.mem[name] = np.frombuffer(win.tomemory(), dtype=dtype)
                self.mem[name][:] = 0
        if root:
            self.mem["ctrl"][0] = -1
            self.mem["ctrl"][self.WHO:] = -1
        leaders.Barrier()
        for win in self.win.values():
            win.Lock_all()
        self._val = np.zeros(1, dtype=np.int64)
        self._res = np.zeros(1, dtype=np.int64)

    def fetch_op(self, disp: int, value: int, op) -> int:
        """Atomic op on ctrl[disp] at the learner; returns the old value."""
        self._val[0] = value
        win = self.win["ctrl"]
        win.Fetch_and_op([self._val, self.MPI.INT64_T], [self._res, self.MPI.INT64_T], 0, disp, op)
        win.Flush(0)
        return int(self._res[0])

    def read(self, disp: int) -> int:
        return self.fetch_op(disp, 0, self.MPI.NO_OP)

    def sync(self) -> None:
        for win in self.win.values():
            win.Sync()

    def free(self) -> None:
        for win in self.win.values():
            win.Unlock_all()
        self.comm.Barrier()
        for win in self.win.values():
            win.Free()


class RmaTransport:
    """The learner's end: post jobs into window slots, poll completion counters."""

    def __init__(self, leaders, codec: Codec, world_ranks: list[int], max_tasks: int, max_rows: int,
                 slots: int, bell: Bell | None = None):
        self.w = _Windows(leaders, codec, slots, max_tasks, max_rows)
        self.codec, self.world_ranks, self.bell = codec, world_ranks, bell
        self.slots: dict[int, Job] = {}
        self.seen: dict[int, int] = {}
        self.collected: dict[int, np.ndarray] = {}
        self.claims: dict[int, tuple[int, int, float]] = {}

    def post(self, job: Job) -> bool:
        w, s = self.w, job.id % self.w.R
        old = self.slots.get(s)
        if old is not None and not old.complete:
            return False
        if old is not None:
            self.seen.pop(old.id, None)
            self.collected.pop(old.id, None)
        if len(job.tasks) > w.T:
            raise ValueError(f"job with {len(job.tasks)} tasks, room for {w.T}")
        board = w.mem["board"][s * w.BOARD:(s + 1) * w.BOARD]
        board[:4] = job.id, job.kind, len(job.tasks), 0
        board[4:4 + 2 * len(job.tasks)] = np.asarray(job.tasks, dtype=np.int64).ravel()
        self.codec.pack_context(job.kind, job.id, job.context,
                                out=w.mem["ctx"][s * self.codec.ctx_size:(s + 1) * self.codec.ctx_size])
        heads = w.mem["res"][s * w.RES_SLOT:s * w.RES_SLOT + w.T * RES_HEAD].reshape(w.T, RES_HEAD)
        heads[:, :8].view(np.int64)[:, 0] = -1  # status: not yet written
        w.sync()
        w.fetch_op(w.DONE + s, 0, w.MPI.REPLACE)
        w.fetch_op(w.CLAIM + s, job.id << 32, w.MPI.REPLACE)
        w.fetch_op(0, job.id, w.MPI.REPLACE)  # publish
        self._wake_actors()
        self.slots[s] = job
        self.seen[job.id] = 0
        self.collected[job.id] = np.zeros(len(job.tasks), dtype=bool)
        return True

    def close(self, job: Job) -> int:
        old = self.w.fetch_op(self.w.CLAIM + job.id % self.w.R, CLOSED, self.w.MPI.SUM)
        return min(old & LOW, len(job.tasks))

    def exhausted(self, job: Job) -> bool:
        return (self.w.read(self.w.CLAIM + job.id % self.w.R) & LOW) >= len(job.tasks)

    def poll(self) -> list[Report]:
        w, reports = self.w, []
        for s, job in self.slots.items():
            if job.complete or job.id not in self.collected:
                continue
            done = w.read(w.DONE + s)
            if done == self.seen[job.id]:
                continue
            w.sync()
            base = s * w.RES_SLOT
            heads = w.mem["res"][base:base + w.T * RES_HEAD].reshape(w.T, RES_HEAD)
            rows = w.mem["res"][base + w.T * RES_HEAD:base + w.RES_SLOT]
            for t in np.flatnonzero(~self.collected[job.id]):
                status = int(heads[t, :8].view(np.int64)[0])
                if status not in (OK, ERROR):
                    continue
                self.collected[job.id][t] = True
                start, stop = job.tasks[t]
                if status == ERROR:
                    rank = int(heads[t, :8].view(np.int64)[5])
                    body = w.mem["res"][w.ERR + rank * ERROR_ROOM:w.ERR + (rank + 1) * ERROR_ROOM]
                else:
                    body = rows[start * self.codec.row:stop * self.codec.row]
                rep = self.codec.unpack_result(np.concatenate([heads[t], body]))
                rep.rank = self.world_ranks[rep.rank]
                reports.append(rep)
            self.seen[job.id] = done
        return reports

    def inflight(self) -> list[tuple[int, int, int, float]]:
        w, now, out = self.w, time.perf_counter(), []
        w.sync()
        who = w.mem["ctrl"][w.WHO:].reshape(-1, 2)
        for a in range(1, len(who)):
            job_id, task = int(who[a, 0]), int(who[a, 1])
            if task < 0 or job_id not in self.collected or self.collected[job_id][task]:
                self.claims.pop(a, None)
                continue
            first = self.claims.get(a)
            if first is None or first[:2] != (job_id, task):
                self.claims[a] = first = (job_id, task, now)
            out.append((self.world_ranks[a], job_id, task, now - first[2]))
        return out

    def shutdown(self) -> None:
        self.w.fetch_op(1, 1, self.w.MPI.REPLACE)
        self._wake_actors()
        self.w.free()

    def _wake_actors(self) -> None:
        for a in range(1, len(self.world_ranks)):
            ring(self.bell, a)


def serve_rma(runner: Runner, leaders, codec: Codec, world_rank: int, max_tasks: int, max_rows: int,
              slots: int, bell: Bell | None = None) -> None:
    """An actor's loop under rma: claim, fetch context, run, put result, count; until stop."""
    w = _Windows(leaders, codec, slots, max_tasks, max_rows)
    MPI_ = w.MPI
    me = leaders.Get_rank()
    ctrl, board_w, ctx_w, res_w = (w.win[k] for k in ("ctrl", "board", "ctx", "res"))
    board = np.zeros(4 + 2 * max_tasks, dtype=np.int64)
    ctx = np.zeros(codec.ctx_size)
    out = np.zeros(codec.result_size(max_rows) + ERROR_ROOM)
    claim = np.zeros(2, dtype=np.int64)
    backoff = Backoff(bell=bell)
    g, idle_s, comm_s = 0, 0.0, 0.0
    t_idle = time.perf_counter()
    while True:
        if w.read(1):
            break
        if g > w.read(0):
            backoff.pause()
            continue
        s = g % slots
        value = w.fetch_op(w.CLAIM + s, 1, MPI_.SUM)
        g, task = max(g, value >> 32), value & LOW
        s = g % slots
        board_w.Get([board, MPI_.INT64_T], 0, s * w.BOARD)
        board_w.Flush(0)
        if int(board[0]) != g or task >= int(board[2]):
            g += 1  # used up, closed, or the slot has moved on
            continue
        idle_s += time.perf_counter() - t_idle
        backoff.reset(1)
        t0 = time.perf_counter()
        kind, start, stop = int(board[1]), int(board[4 + 2 * task]), int(board[5 + 2 * task])
        claim[:] = g, task
        ctrl.Put([claim, MPI_.INT64_T], 0, w.WHO + 2 * me)
        if not runner.has_context(g):
            ctx_w.Get([ctx, MPI_.DOUBLE], 0, s * codec.ctx_size)
            ctx_w.Flush(0)
            runner.context(g, ctx)
        comm_s += time.perf_counter() - t0
        head_at = s * w.RES_SLOT + task * RES_HEAD
        try:
            partial, rollout = runner.run(kind, g, start, stop)
            t0 = time.perf_counter()
            msg = codec.pack_result(kind, g, start, stop, me, partial, (rollout, comm_s, idle_s), out=out)
            rows_at = s * w.RES_SLOT + max_tasks * RES_HEAD + start * codec.row
            res_w.Put([msg[RES_HEAD:], MPI_.DOUBLE], 0, rows_at)
            res_w.Flush(0)
            res_w.Put([msg[:RES_HEAD], MPI_.DOUBLE], 0, head_at)
        except Exception as err:  # the learner stops the run, naming this rank and task
            t0 = time.perf_counter()
            msg = codec.pack_error(kind, g, start, stop, me, describe_exception(err), out=out, limit=ERROR_ROOM)
            res_w.Put([msg[RES_HEAD:], MPI_.DOUBLE], 0, w.ERR + me * ERROR_ROOM)
            res_w.Flush(0)
            res_w.Put([msg[:RES_HEAD], MPI_.DOUBLE], 0, head_at)
        res_w.Flush(0)
        w.fetch_op(w.DONE + s, 1, MPI_.SUM)
        ring(bell, 0)
        comm_s = time.perf_counter() - t0
        idle_s = 0.0
        t_idle = time.perf_counter()
    runner.stop_members()
    w.free()
