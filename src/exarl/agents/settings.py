"""The agents' settings: the ``[agent]`` section, composed by :mod:`exarl.config`.

Every field's docstring documents its key (its first paragraph is the key's row in README.md's
configuration table, :func:`exarl.config.config_table`). Which ``kind`` names an agent is the
registry's to say (:func:`exarl.agents.settings_problems`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AgentConfig", "ENV_SEEDINGS", "INITS"]

ENV_SEEDINGS = ("pair", "iteration", "fixed")
"""Which candidates share env seeds: ``pair`` — the + and - member of a direction (common random
numbers); ``iteration`` — every candidate of an iteration; ``fixed`` — episode e of every
candidate, in every iteration, starts from env seed e (a fixed training set)."""

INITS = ("zero", "random", "random-output0")
"""Initial parameters: zero, random, or random with a zero output layer."""


@dataclass
class AgentConfig:
    """The agent's settings: ARS and the ES read the same section (``kind`` picks one)."""

    kind: str = "ars"
    """`ars` (ARS/PARS: the top b directions) or `es` (an OpenAI-ES-style antithetic ES: all 2N
    candidates, centered-rank fitness shaping)"""
    n_directions: int = 4
    """N: random directions per iteration (2N candidates)"""
    top_directions: int = 1
    """b: directions kept for the update, ranked by max(r+, r−) (ars)"""
    step_size: float = 0.018
    """η: step size of the update"""
    noise: float = 0.1
    """σ: standard deviation of the parameter perturbation"""
    decay: float = 1.0
    """ε: η and σ are multiplied by it after every iteration"""
    normalize_obs: bool = True
    """V2 (true): observations normalized by the running statistics of all training states"""
    center_obs: bool = True
    """V2 subtracts the running mean (true) or only divides by the running std (false: an
    observation of 0 stays 0, e.g. the grid env's deviations before a fault)"""
    reward_shift: float = 0.0
    """subtracted from every training reward (cancels an alive bonus); never in evaluation"""
    episodes_per_candidate: int = 1
    """episodes averaged for each candidate's return"""
    env_seeds: str = "pair"
    """which episodes share env seeds: `pair` (the ± candidates of a direction), `iteration` (all
    2N candidates of an iteration: top-b ranks directions on equal starts) or `fixed` (episode e
    of every candidate and of the in-training evaluation starts from seed e, every iteration: a
    fixed training set)

    ``iteration`` makes top-b rank directions on the same starts, not on lucky ones; ``fixed`` is
    e.g. the grid env's training cases (see :data:`ENV_SEEDINGS`)."""
    init: str = "zero"
    """initial parameters: `zero`, `random` (N(0, 1/fan_in) weights, from the seed) or
    `random-output0` (random, with a zero output layer: the policy starts at output 0)

    Biases start at 0 either way. ``random-output0``: the hidden layers already respond to the
    input; with LSTMs, from all-zero parameters only the output bias gets a first-order gradient."""

    def problems(self, max_size: int) -> list[tuple[bool, str]]:
        """``(is wrong, message)`` of every check of these numbers and choices (the kind aside);
        counts at most ``max_size``."""
        return [
            (self.n_directions < 1, "agent.n_directions must be >= 1"),
            (self.n_directions > max_size, f"agent.n_directions = {self.n_directions} must be <= {max_size:,}"),
            (not 1 <= self.top_directions <= self.n_directions,
             f"agent.top_directions = {self.top_directions} must be in [1, n_directions = {self.n_directions}]"),
            (self.step_size <= 0, f"agent.step_size = {self.step_size} must be > 0"),
            (self.noise <= 0, f"agent.noise = {self.noise} must be > 0"),
            (not 0 < self.decay <= 1, f"agent.decay = {self.decay} must be in (0, 1]"),
            (self.episodes_per_candidate < 1, "agent.episodes_per_candidate must be >= 1"),
            (self.episodes_per_candidate > max_size,
             f"agent.episodes_per_candidate = {self.episodes_per_candidate} must be <= {max_size:,}"),
            (self.init not in INITS, f"agent.init = {self.init!r} must be one of {', '.join(INITS)}"),
            (self.env_seeds not in ENV_SEEDINGS,
             f"agent.env_seeds = {self.env_seeds!r} must be one of {', '.join(ENV_SEEDINGS)}"),
        ]
