"""Learning agents as ask/tell strategies (pure numpy, no I/O, no MPI)."""

from exarl.agents.ars import ARS, ARSParams, ARSState, Candidates, Results, ars_step, select_top

__all__ = ["ARS", "ARSParams", "ARSState", "Candidates", "Results", "ars_step", "select_top"]
