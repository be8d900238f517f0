"""Augmented Random Search (Mania, Guy & Recht 2018, Algorithm 2 — V1/V2, top-b), as ask/tell.

Iteration j: draw delta_k ~ N(0, I) from (seed, j, k), evaluate theta ± sigma·delta_k on the same
env seeds, keep the b directions with the largest max(r+, r-), and step

    theta <- theta + eta / (b·sigma_R) · sum_top (r+_k - r-_k) delta_k,

sigma_R the population std of the 2b kept returns; then eta <- eps·eta, sigma <- eps·sigma.

The agent does no I/O and knows nothing of workflows: ``ask`` describes the candidates (seeds
and scalars only), any actor rebuilds their parameters, ``tell`` takes their results.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from exarl import noise
from exarl.errors import AllCandidatesFailed, NonFiniteUpdate
from exarl.normalizer import ObsNormalizer, RunningStats


ENV_SEEDINGS = ("pair", "iteration", "fixed")
"""Which candidates share env seeds: ``pair`` — the + and - member of a direction (common random
numbers); ``iteration`` — every candidate of an iteration; ``fixed`` — episode e of every
candidate, in every iteration, starts from env seed e (a fixed training set)."""


def select_top(r_plus: np.ndarray, r_minus: np.ndarray, b: int) -> np.ndarray:
    """Indices of the b directions with the largest max(r+, r-); ties go to the lower index."""
    score = np.maximum(r_plus, r_minus)
    return np.argsort(-score, kind="stable")[:b]


def ars_step(r_plus: np.ndarray, r_minus: np.ndarray, deltas: np.ndarray, step_size: float) -> np.ndarray:
    """The update eta / (b·sigma_R) · sum (r+ - r-) delta over the kept directions (b, P).

    sigma_R is the population std of the 2b returns; if it is 0 the returns carry no
    information and the step is 0.
    """
    sigma_r = np.concatenate([r_plus, r_minus]).std()
    if sigma_r == 0:
        return np.zeros(deltas.shape[1])
    return step_size / (len(r_plus) * sigma_r) * ((r_plus - r_minus) @ deltas)


@dataclass(frozen=True)
class ARSParams:
    """Settings fixed for a run (shape-fixing and algorithm choices)."""

    n_params: int
    n_directions: int = 4
    top_directions: int = 1
    decay: float = 1.0
    normalize_obs: bool = True
    reward_shift: float = 0.0
    episodes_per_candidate: int = 1
    env_seeds: str = "pair"
    seed: int = 0


@dataclass
class ARSState:
    """Everything that changes during training; a checkpoint is exactly this."""

    theta: np.ndarray
    step_size: float
    noise: float
    iteration: int
    obs_stats: RunningStats
    env_steps: int = 0


@dataclass(frozen=True)
class Candidates:
    """The 2N candidates of one iteration, described by seeds and scalars.

    Candidate c is direction k = c // 2 with sign + for even c and - for odd c, so a ± pair is
    adjacent and contiguous blocks of candidates keep pairs together.
    """

    seed: int
    iteration: int
    theta: np.ndarray
    noise: float
    normalizer: ObsNormalizer
    n_directions: int
    episodes: int
    reward_shift: float
    env_seeds: str = "pair"
    """How episodes are seeded, one of :data:`ENV_SEEDINGS`."""

    @property
    def size(self) -> int:
        return 2 * self.n_directions

    def params(self, indices) -> np.ndarray:
        """theta ± sigma·delta_k for candidate indices, shape (len(indices), P)."""
        indices = np.asarray(indices, dtype=np.int64)
        ks = (indices // 2).tolist()
        row = {k: i for i, k in enumerate(dict.fromkeys(ks))}  # direction -> row of deltas
        deltas = noise.directions(self.seed, self.iteration, list(row), len(self.theta))
        signs = (1.0 - 2.0 * (indices % 2))[:, None]
        return self.theta + signs * self.noise * deltas[[row[k] for k in ks]]

    def episode_seeds(self, indices, episode: int) -> list[int]:
        """Env seed of each candidate for one episode (see :data:`ENV_SEEDINGS`)."""
        if self.env_seeds == "fixed":
            return [episode] * len(indices)
        ks = [0 if self.env_seeds == "iteration" else int(c) // 2 for c in indices]
        seeds = {k: noise.env_seed(self.seed, self.iteration, k, episode) for k in dict.fromkeys(ks)}
        return [seeds[k] for k in ks]


@dataclass
class Results:
    """What actors report for the 2N candidates (in candidate order)."""

    returns: np.ndarray
    """(2N,) mean return over the candidate's episodes; NaN/inf marks a failed rollout."""
    steps: np.ndarray
    """(2N,) env steps used."""
    obs_stats: RunningStats
    """Observation statistics pooled over the finite-return candidates' rollouts."""
    extra: dict = field(default_factory=dict)


class ARS:
    """ARS/PARS with explicit state: ``init -> ask -> (actors) -> tell -> ...``."""

    def __init__(self, params: ARSParams):
        self.params = params

    def init(self, theta0: np.ndarray, step_size: float, sigma: float, obs_dim: int) -> ARSState:
        return ARSState(np.array(theta0, dtype=np.float64), float(step_size), float(sigma), 0,
                        RunningStats.empty(obs_dim))

    def normalizer(self, state: ARSState) -> ObsNormalizer:
        """The observation normalizer of this iteration (V2), or the identity (V1)."""
        if self.params.normalize_obs:
            return state.obs_stats.freeze()
        return ObsNormalizer.identity(len(state.obs_stats.mean))

    def ask(self, state: ARSState) -> Candidates:
        p = self.params
        return Candidates(p.seed, state.iteration, state.theta.copy(), state.noise, self.normalizer(state),
                          p.n_directions, p.episodes_per_candidate, p.reward_shift, p.env_seeds)

    def tell(self, state: ARSState, candidates: Candidates, results: Results) -> tuple[ARSState, dict]:
        """Update theta from the results; drop directions with a non-finite return."""
        p = self.params
        if candidates.iteration != state.iteration:
            raise ValueError(f"results of iteration {candidates.iteration} told at iteration {state.iteration}")
        pairs = results.returns.reshape(p.n_directions, 2)
        valid = np.isfinite(pairs).all(axis=1)
        if not valid.any():
            raise AllCandidatesFailed(f"iteration {state.iteration}: every candidate returned NaN/inf; theta kept")
        ks = np.flatnonzero(valid)
        r_plus, r_minus = pairs[ks, 0], pairs[ks, 1]
        top = ks[select_top(r_plus, r_minus, min(p.top_directions, len(ks)))]
        deltas = noise.directions(p.seed, state.iteration, top, len(state.theta))
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below, not warned about
            step = ars_step(pairs[top, 0], pairs[top, 1], deltas, state.step_size)
            theta = state.theta + step
            step_norm = float(np.linalg.norm(step))
        finite = np.isfinite(results.returns)
        metrics = {
            "return_mean": float(results.returns[finite].mean()),
            "return_max": float(results.returns[finite].max()),
            "return_std": float(results.returns[finite].std()),
            "top_return": float(np.maximum(pairs[top, 0], pairs[top, 1]).max()),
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
            step_size=state.step_size * p.decay,
            noise=state.noise * p.decay,
            iteration=state.iteration + 1,
            obs_stats=obs_stats,
            env_steps=state.env_steps + int(results.steps.sum()),
        )
        return new_state, metrics
