"""Workflows move job specs to actors and results back; the agent does all the math.

``sync`` (:mod:`.sync`), ``async`` (:mod:`.async_`) and ``rma`` (:mod:`.rma`) implement
:class:`~exarl.workflows.base.Workflow` over the buffers of :mod:`.tasks`; :mod:`.mpi` starts
them on the ranks of an MPI job. Nothing here imports the actor (or gymnasium).
"""

from exarl.workflows.base import Workflow, blocks  # noqa: F401  (benchmarks/scaling.py imports blocks from here)

WORKFLOWS = ("sync", "async", "rma")
"""The values of ``train.workflow``."""
