"""Antithetic Gaussian search, shared by ARS and the ES: candidates theta ± sigma·delta_k.

Iteration j draws delta_k ~ N(0, I), k = 0..N-1, from the counter-based stream (seed, j, k)
(:mod:`exarl.seeding`): any actor rebuilds any candidate from seeds and scalars, so the job
spec (:class:`Candidates`) is a few words plus theta and the frozen normalizer. The + and -
member of a direction are adjacent candidates (2k, 2k + 1) and, by default, share their env
seeds (common random numbers).

:class:`AntitheticSearch` is the ask/tell bookkeeping both agents share -- iteration checks,
dropping failed directions, refusing a non-finite update, merging the observation statistics,
decaying eta and sigma; a subclass supplies only the update itself (:meth:`AntitheticSearch.step`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from exarl import seeding
from exarl.agents.settings import ENV_SEEDINGS, AgentConfig
from exarl.errors import AllCandidatesFailed, NonFiniteUpdate
from exarl.jobs import Packer, Results
from exarl.normalizer import ObsNormalizer, RunningStats


@dataclass
class SearchState:
    """Everything that changes during training; a checkpoint is exactly this."""

    theta: np.ndarray
    """(P,) the current parameters."""
    step_size: float
    """eta, decayed every iteration."""
    noise: float
    """sigma, decayed every iteration."""
    iteration: int
    obs_stats: RunningStats
    """Statistics of every training observation so far (what V2 normalizes by)."""
    env_steps: int = 0


@dataclass(frozen=True)
class Candidates:
    """The 2N candidates of one iteration, described by seeds and scalars (a :class:`~exarl.jobs.JobSpec`).

    Candidate c is direction k = c // 2 with sign + for even c and - for odd c, so a ± pair is
    adjacent and contiguous blocks of candidates keep pairs together.
    """

    unit: ClassVar[int] = 2

    seed: int
    iteration: int
    theta: np.ndarray
    noise: float
    normalizer: ObsNormalizer
    n_directions: int
    episodes: int
    reward_shift: float
    env_seeds: str = "pair"
    """How episodes are seeded, one of :data:`~exarl.agents.settings.ENV_SEEDINGS`."""

    @property
    def size(self) -> int:
        return 2 * self.n_directions

    def params(self, indices) -> np.ndarray:
        """theta ± sigma·delta_k for candidate indices, shape (len(indices), P)."""
        indices = np.asarray(indices, dtype=np.int64)
        ks = (indices // 2).tolist()
        row = {k: i for i, k in enumerate(dict.fromkeys(ks))}  # direction -> row of deltas
        deltas = seeding.directions(self.seed, self.iteration, list(row), len(self.theta))
        signs = (1.0 - 2.0 * (indices % 2))[:, None]
        return self.theta + signs * self.noise * deltas[[row[k] for k in ks]]

    def episode_seeds(self, indices, episode: int) -> list[int]:
        """Env seed of each candidate for one episode (see :data:`~exarl.agents.settings.ENV_SEEDINGS`)."""
        if self.env_seeds == "fixed":
            return [episode] * len(indices)
        ks = [0 if self.env_seeds == "iteration" else int(c) // 2 for c in indices]
        seeds = {k: seeding.env_seed(self.seed, self.iteration, k, episode) for k in dict.fromkeys(ks)}
        return [seeds[k] for k in ks]

    def advance(self, a: int) -> Candidates:
        """Candidates of iteration j + a perturbing the current theta_j (bounded staleness).

        Only the iteration number changes: directions and env seeds are those of iteration j + a,
        and ``tell`` at iteration j + a uses exactly these directions with the returns, so results
        computed around a theta up to a versions old are accepted as they are.
        """
        return replace(self, iteration=self.iteration + a)

    @classmethod
    def packed_size(cls, n_params: int, obs_dim: int) -> int:
        return 7 + n_params + 2 * obs_dim

    def pack(self, out: np.ndarray) -> None:
        Packer(out).ints(self.seed, self.iteration, self.n_directions, self.episodes,
                         ENV_SEEDINGS.index(self.env_seeds)).floats(
            self.noise, self.reward_shift, self.theta, self.normalizer.mean, self.normalizer.inv_std)

    @classmethod
    def unpack(cls, buf: np.ndarray, n_params: int, obs_dim: int) -> Candidates:
        p = Packer(buf)
        seed, iteration, n_directions, episodes, seeding_index = p.read_ints(5)
        noise, reward_shift = (float(v) for v in p.read_floats(2))
        theta = p.read_floats(n_params)
        normalizer = ObsNormalizer(p.read_floats(obs_dim), p.read_floats(obs_dim))
        return cls(seed, iteration, theta, noise, normalizer, n_directions, episodes, reward_shift,
                   ENV_SEEDINGS[seeding_index])


class AntitheticSearch:
    """Explicit-state ask/tell over :class:`Candidates`: ``init -> ask -> (actors) -> tell -> ...``.

    ``config`` holds the run's settings (N, decay, V1/V2, reward shift, episodes, env seeding;
    the initial eta and sigma), ``n_params`` the length of theta, ``seed`` the run's seed.
    """

    spec_type: ClassVar[type] = Candidates

    def __init__(self, n_params: int, config: AgentConfig | None = None, seed: int = 0):
        self.n_params, self.config, self.seed = n_params, config or AgentConfig(), seed

    @staticmethod
    def population_size(config: AgentConfig) -> int:
        """Candidates per iteration for ``config`` (2N)."""
        return 2 * config.n_directions

    @property
    def size(self) -> int:
        return self.population_size(self.config)

    def init(self, theta0: np.ndarray, obs_dim: int) -> SearchState:
        c = self.config
        return SearchState(np.array(theta0, dtype=np.float64), float(c.step_size), float(c.noise), 0,
                           RunningStats.empty(obs_dim))

    def normalizer(self, state: SearchState) -> ObsNormalizer:
        """The observation normalizer of this iteration (V2), or the identity (V1)."""
        if self.config.normalize_obs:
            return state.obs_stats.freeze(self.config.center_obs)
        return ObsNormalizer.identity(len(state.obs_stats.mean))

    def ask(self, state: SearchState) -> Candidates:
        c = self.config
        return Candidates(self.seed, state.iteration, state.theta.copy(), state.noise, self.normalizer(state),
                          c.n_directions, c.episodes_per_candidate, c.reward_shift, c.env_seeds)

    def step(self, state: SearchState, ks: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, float]:
        """The update of theta from the returns ``pairs`` (n, 2) of the valid directions ``ks`` (n,):
        the step (P,) and the best return it was built from. The algorithm's math; no bookkeeping."""
        raise NotImplementedError

    def tell(self, state: SearchState, candidates: Candidates, results: Results) -> tuple[SearchState, dict]:
        """Update theta from the results; drop directions with a non-finite return."""
        c = self.config
        if candidates.iteration != state.iteration:
            raise ValueError(f"results of iteration {candidates.iteration} told at iteration {state.iteration}")
        pairs = results.returns.reshape(c.n_directions, 2)
        valid = np.isfinite(pairs).all(axis=1)
        if not valid.any():
            raise AllCandidatesFailed(f"iteration {state.iteration}: every candidate returned NaN/inf; theta kept")
        ks = np.flatnonzero(valid)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below, not warned about
            step, top_return = self.step(state, ks, pairs[ks])
            theta = state.theta + step
            step_norm = float(np.linalg.norm(step))
        finite = np.isfinite(results.returns)
        metrics = {
            "return_mean": float(results.returns[finite].mean()),
            "return_max": float(results.returns[finite].max()),
            "return_std": float(results.returns[finite].std()),
            "top_return": top_return,
            "bad_candidates": int((~finite).sum()),
            "step_norm": step_norm,
            "step_size": state.step_size,
            "noise": state.noise,
        }
        if not np.isfinite(theta).all():
            raise NonFiniteUpdate(
                f"iteration {state.iteration}: the update would make theta non-finite (step size "
                f"{state.step_size:g}, step norm {metrics['step_norm']:g}); theta kept: lower agent.step_size")
        with np.errstate(over="ignore", invalid="ignore"):
            obs_stats = state.obs_stats.merge(results.obs_stats)
        if not (np.isfinite(obs_stats.mean).all() and np.isfinite(obs_stats.m2).all()):
            raise NonFiniteUpdate(
                f"iteration {state.iteration}: the observation statistics would become non-finite (the env "
                "returned inf/NaN or overflowing observations); state kept")
        new_state = replace(
            state,
            theta=theta,
            step_size=state.step_size * c.decay,
            noise=state.noise * c.decay,
            iteration=state.iteration + 1,
            obs_stats=obs_stats,
            env_steps=state.env_steps + int(results.steps.sum()),
        )
        return new_state, metrics
