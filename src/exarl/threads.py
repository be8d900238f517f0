"""BLAS thread pinning: every exarl process runs its numpy linear algebra on ``n`` threads.

Rollouts are many small matrix products; a multi-threaded BLAS spends more on waking its threads
than on the arithmetic, and with one process per core (MPI ranks) extra threads only fight over
the cores. Measured on the IEEE 39-bus env: a 64-episode iteration took 11-12 s with OpenBLAS's
default threads and 2.4 s with one.
"""

from __future__ import annotations

import os

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def pin_blas_threads(n: int) -> None:
    """Limit the loaded BLAS/OpenMP libraries to ``n`` threads (0: leave them alone), and set the
    environment variables so the processes this one starts (MPI ranks) begin pinned too."""
    if n <= 0:
        return
    from threadpoolctl import threadpool_limits

    for name in THREAD_VARIABLES:
        os.environ[name] = str(n)
    threadpool_limits(n)
