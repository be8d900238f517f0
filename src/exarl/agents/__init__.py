"""Learning agents as ask/tell strategies (pure numpy, no I/O, no MPI), by ``agent.kind``.

Every agent follows :class:`exarl.jobs.Agent`: ``ask`` returns a job spec of its own
(``spec_type``) that actors run and workflows move as buffers, ``tell`` takes the results.
"""

from exarl.agents.antithetic import AntitheticSearch, Candidates, SearchState
from exarl.agents.ars import ARS, ARSState, ars_step, select_top
from exarl.agents.es import ES, centered_ranks, es_step
from exarl.jobs import Results

AGENTS = {"ars": ARS, "es": ES}
"""``agent.kind`` -> agent class: ``ars`` (ARS/PARS, top-b directions) or ``es`` (an OpenAI-ES-style
antithetic ES with centered ranks)."""


def agent_type(kind: str) -> type:
    """The agent class of ``agent.kind`` (KeyError for an unknown kind; the config refuses those)."""
    return AGENTS[kind]


def make_agent(config, n_params: int):
    """The configured agent (``config``: a :class:`~exarl.config.Config`) for ``n_params`` parameters."""
    return agent_type(config.agent.kind)(n_params, config.agent, config.train.seed)


__all__ = ["AGENTS", "ARS", "ARSState", "AntitheticSearch", "Candidates", "ES", "Results", "SearchState",
           "agent_type", "ars_step", "centered_ranks", "es_step", "make_agent", "select_top"]
