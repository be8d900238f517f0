"""Learning agents as ask/tell strategies (pure numpy, no I/O, no MPI), by ``agent.kind``.

Every agent follows :class:`exarl.jobs.Agent`: ``ask`` returns a job spec of its own
(``spec_type``) that actors run and workflows move as buffers, ``tell`` takes the results.
"""

from exarl.agents.antithetic import AntitheticSearch, Candidates, SearchState
from exarl.agents.ars import ARS, ARSState, ars_step, select_top
from exarl.agents.es import ES, centered_ranks, es_step
from exarl.agents.settings import ENV_SEEDINGS, INITS, AgentConfig
from exarl.jobs import Results

AGENTS = {"ars": ARS, "es": ES}
"""``agent.kind`` -> agent class: ``ars`` (ARS/PARS, top-b directions) or ``es`` (an OpenAI-ES-style
antithetic ES with centered ranks)."""


def settings_problems(settings: AgentConfig, max_size: int) -> list[tuple[bool, str]]:
    """``(is wrong, message)`` of every check of the ``[agent]`` section: a known kind, then
    :meth:`AgentConfig.problems`."""
    return [(settings.kind not in AGENTS, f"agent.kind = {settings.kind!r} must be one of {', '.join(AGENTS)}"),
            *settings.problems(max_size)]


def agent_type(kind: str) -> type:
    """The agent class of ``agent.kind`` (KeyError for an unknown kind; the config refuses those)."""
    return AGENTS[kind]


def make_agent(settings: AgentConfig, n_params: int, seed: int):
    """The agent ``settings.kind`` names, for ``n_params`` parameters and the run's ``seed``."""
    return agent_type(settings.kind)(n_params, settings, seed)


__all__ = ["AGENTS", "ARS", "ARSState", "AgentConfig", "AntitheticSearch", "Candidates", "ENV_SEEDINGS", "ES",
           "INITS", "Results", "SearchState", "agent_type", "ars_step", "centered_ranks", "es_step", "make_agent",
           "select_top", "settings_problems"]
