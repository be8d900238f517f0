"""The learner/actor protocol: what an agent hands the workflows, and what comes back.

An agent's ``ask(state)`` returns a :class:`JobSpec`: everything an actor needs to run any of
the iteration's ``size`` candidates -- their parameter vectors (``params(indices)``), the env
seed of each of their episodes, the frozen observation normalizer, the reward shift -- and how
to pack all of it into one float64 buffer and back. Workflows only move such buffers and index
ranges ``[start, stop)``: they never look inside a spec. Actors return a :class:`Partial` per
range (return, steps and observation sums per candidate); :func:`combine` lays the partials
out in candidate order as the iteration's :class:`Results`, which go to the agent's ``tell``.

Bounded staleness is the agent's call too: ``spec.advance(a)`` is the spec an actor may run
for iteration j + a while the learner still holds theta_j, and ``unit`` says which candidates
must then share a task (an antithetic pair shares its theta).

:class:`EvalSpec` -- the trainer's evaluation of theta itself -- is a job spec like any other,
so a workflow runs training candidates and evaluation episodes the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from exarl import seeding
from exarl.normalizer import ObsNormalizer, RunningStats


class JobSpec(Protocol):
    """The candidates of one job, described so that any actor can run any of them."""

    unit: ClassVar[int]
    """With bounded staleness, tasks start and end on multiples of this many candidates (a
    group that must be evaluated around one theta, e.g. an antithetic pair)."""
    iteration: int
    """The iteration these candidates belong to."""
    episodes: int
    """Episodes per candidate (its return is their mean)."""
    normalizer: ObsNormalizer
    """Observation normalizer, frozen for the job."""
    reward_shift: float
    """Subtracted from every reward of the job's episodes."""

    @property
    def size(self) -> int:
        """Number of candidates."""

    def params(self, indices: Sequence[int]) -> np.ndarray:
        """Parameter vectors of candidates ``indices``, shape (len(indices), P)."""

    def episode_seeds(self, indices: Sequence[int], episode: int) -> list[int]:
        """Env seed of episode ``episode`` of each candidate in ``indices``."""

    def advance(self, a: int) -> JobSpec:
        """The spec of iteration ``iteration + a`` around the same parameters (bounded staleness)."""

    def pack(self, out: np.ndarray) -> None:
        """Write the spec into ``out`` (float64, at least :meth:`packed_size` long)."""

    @classmethod
    def packed_size(cls, n_params: int, obs_dim: int) -> int:
        """Floats :meth:`pack` writes for a policy of ``n_params`` parameters."""

    @classmethod
    def unpack(cls, buf: np.ndarray, n_params: int, obs_dim: int) -> JobSpec:
        """The spec :meth:`pack` wrote into ``buf``."""


class Agent(Protocol):
    """A strategy as ask/tell with explicit state (see :mod:`exarl.agents`)."""

    spec_type: ClassVar[type]
    """The :class:`JobSpec` class ``ask`` returns (actors unpack it)."""

    @property
    def size(self) -> int:
        """Candidates per iteration."""

    def init(self, theta0: np.ndarray, obs_dim: int) -> Any: ...

    def ask(self, state: Any) -> JobSpec: ...

    def tell(self, state: Any, spec: JobSpec, results: Results) -> tuple[Any, dict]: ...

    def normalizer(self, state: Any) -> ObsNormalizer: ...


@dataclass
class Partial:
    """Results for a range of a job's candidates (``indices``), mergeable into its Results.

    Observation statistics travel as per-candidate sums, not as pooled statistics: the learner
    adds them up in candidate order (:func:`combine`), which gives the same bits however the
    candidates were split over actors. (Merging pooled per-block statistics would not:
    floating-point addition is not associative.)
    """

    indices: np.ndarray
    """(n,) candidate indices (or evaluation episode ids)."""
    returns: np.ndarray
    """(n,) mean return over the candidate's episodes."""
    steps: np.ndarray
    """(n,) env steps used."""
    obs_sum: np.ndarray
    """(n, obs_dim) sum of the observations each candidate's policy saw."""
    obs_sq: np.ndarray
    """(n, obs_dim) sum of their squares."""
    env_s: float = 0.0
    """Seconds the rollouts spent inside the env (the simulation)."""

    @classmethod
    def empty(cls, obs_dim: int) -> Partial:
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, obs_dim)),
                   np.zeros((0, obs_dim)))


@dataclass
class Results:
    """What actors report for a job's candidates, in candidate order."""

    returns: np.ndarray
    """(size,) mean return over the candidate's episodes; NaN/inf marks a failed rollout."""
    steps: np.ndarray
    """(size,) env steps used."""
    obs_stats: RunningStats
    """Observation statistics pooled over the finite-return candidates' rollouts."""


def combine(partials: Sequence[Partial], size: int, obs_dim: int) -> Results:
    """Results in candidate order from partial results, however the candidates were split.

    The per-candidate observation sums are laid out in candidate order and reduced once, so
    the statistics are bit-identical for any split (any number of actors, any task size).
    Candidates with a non-finite return or observation sum feed no statistics. A candidate
    no partial covers has return NaN.
    """
    returns = np.full(size, np.nan)
    steps = np.zeros(size, dtype=np.int64)
    obs_sum = np.zeros((size, obs_dim))
    obs_sq = np.zeros((size, obs_dim))
    for part in partials:
        returns[part.indices] = part.returns
        steps[part.indices] = part.steps
        obs_sum[part.indices] = part.obs_sum
        obs_sq[part.indices] = part.obs_sq
    keep = np.isfinite(returns) & np.isfinite(obs_sum).all(axis=1) & np.isfinite(obs_sq).all(axis=1)
    stats = RunningStats.from_sums(float(steps[keep].sum()), obs_sum[keep].sum(axis=0), obs_sq[keep].sum(axis=0))
    return Results(returns, steps, stats)


class Packer:
    """Reads and writes a spec's fields in order: int64 words (as bit patterns) and float64s."""

    def __init__(self, buf: np.ndarray):
        self.buf, self.at = buf, 0

    def ints(self, *values: int) -> Packer:
        self.buf[self.at:self.at + len(values)].view(np.int64)[:] = values
        self.at += len(values)
        return self

    def floats(self, *values: float | np.ndarray) -> Packer:
        for value in values:
            value = np.atleast_1d(value)
            self.buf[self.at:self.at + len(value)] = value
            self.at += len(value)
        return self

    def read_ints(self, n: int) -> list[int]:
        out = self.buf[self.at:self.at + n].view(np.int64).tolist()
        self.at += n
        return out

    def read_floats(self, n: int) -> np.ndarray:
        out = self.buf[self.at:self.at + n].copy()
        self.at += n
        return out


@dataclass(frozen=True)
class EvalSpec:
    """An evaluation of theta itself: candidate e is evaluation episode e, one episode each, no
    reward shift, seeded from (seed, iteration, e) -- or from e itself with ``fixed_seeds`` (the
    training set of ``agent.env_seeds = "fixed"``)."""

    unit: ClassVar[int] = 1
    episodes: ClassVar[int] = 1
    reward_shift: ClassVar[float] = 0.0

    theta: np.ndarray
    normalizer: ObsNormalizer
    seed: int
    iteration: int
    n_episodes: int
    fixed_seeds: bool = False

    @property
    def size(self) -> int:
        return self.n_episodes

    def params(self, indices) -> np.ndarray:
        return np.repeat(self.theta[None], len(indices), axis=0)

    def episode_seeds(self, indices, episode: int = 0) -> list[int]:
        if self.fixed_seeds:
            return [int(e) for e in indices]
        return [seeding.eval_seed(self.seed, self.iteration, int(e)) for e in indices]

    def advance(self, a: int) -> EvalSpec:
        raise TypeError("an evaluation is never run ahead of its iteration")

    @classmethod
    def packed_size(cls, n_params: int, obs_dim: int) -> int:
        return 4 + n_params + 2 * obs_dim

    def pack(self, out: np.ndarray) -> None:
        Packer(out).ints(self.seed, self.iteration, self.n_episodes, int(self.fixed_seeds)).floats(
            self.theta, self.normalizer.mean, self.normalizer.inv_std)

    @classmethod
    def unpack(cls, buf: np.ndarray, n_params: int, obs_dim: int) -> EvalSpec:
        p = Packer(buf)
        seed, iteration, n_episodes, fixed = p.read_ints(4)
        theta = p.read_floats(n_params)
        normalizer = ObsNormalizer(p.read_floats(obs_dim), p.read_floats(obs_dim))
        return cls(theta, normalizer, seed, iteration, n_episodes, bool(fixed))
