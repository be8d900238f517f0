"""``exarl train ... -n P``: start the MPI job ourselves.

The command re-executes itself as ``mpiexec -n P python -m mpi4py -m exarl.cli train ...`` with
the same arguments; each rank knows it is one of the job's (:func:`must_launch`) and runs.
Running under ``python -m mpi4py`` makes an exception on any rank abort the whole job instead
of leaving the other ranks waiting forever.

The ``mpiexec`` used is ``$EXARL_MPIEXEC`` if set, else the one on PATH (in a venv with the
``mpich`` wheel: that wheel's Hydra). On a cluster, launch with the site's launcher instead
(``srun exarl train ...``; see README.md, 'Parallel training with MPI'): exarl detects the ranks itself.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from exarl.errors import ConfigError
from exarl.workflows import beacon
from exarl.workflows.comm import check_launch

KNOWN_CODES = (0, 1, 2, 130)
"""Exit codes exarl itself returns (see exarl.cli)."""


def must_launch(procs: int | None) -> bool:
    """Whether ``exarl train -n procs`` has to start the MPI job: it was given ``-n`` and is not
    already one of the ranks :func:`launch` started."""
    return procs is not None and beacon.JOB_DIR_VAR not in os.environ


def mpiexec_command(procs: int) -> list[str]:
    """The launcher command line prefix; ConfigError naming what is missing."""
    if importlib.util.find_spec("mpi4py") is None:
        raise ConfigError(f"-n {procs} needs MPI, but mpi4py is not installed: pip install 'exarl[mpi]' "
                          "(or, on a cluster, mpi4py built against the site's MPI; "
                          "see README.md, 'Parallel training with MPI')")
    launcher = os.environ.get("EXARL_MPIEXEC") or shutil.which("mpiexec")
    if not launcher:
        raise ConfigError(f"-n {procs} needs MPI, but no mpiexec was found on PATH (set EXARL_MPIEXEC, or "
                          "pip install mpich; see README.md, 'Parallel training with MPI')")
    return [*launcher.split(), "-n", str(procs)]


def launch(workflow: str, procs_per_env: int, procs: int, argv: list[str]) -> int:
    """Run ``exarl`` with ``argv`` on ``procs`` ranks (``workflow`` with ``procs_per_env`` ranks per
    env); returns the job's exit code."""
    check_launch(workflow, procs_per_env, procs)
    cmd = mpiexec_command(procs) + [sys.executable, "-m", "mpi4py", "-m", "exarl.cli", *argv]
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the ranks; rank 0 checkpoints
    with tempfile.TemporaryDirectory(prefix="exarl-job-") as job_dir:
        try:
            job = subprocess.Popen(cmd, env={**os.environ, beacon.JOB_DIR_VAR: job_dir})
            first = beacon.watch(job, Path(job_dir), procs)
        finally:
            signal.signal(signal.SIGINT, previous)
        code, run_dir = job.returncode, beacon.run_dir(Path(job_dir))
        sys.stderr.write(beacon.errors(Path(job_dir)))
    if code in KNOWN_CODES:
        return code
    resume = f"continue with exarl train --resume {run_dir or 'RUN_DIR'}"
    how = f"killed by signal {-code}" if code < 0 else f"mpiexec exit code {code}"
    who = f"; {beacon.report(first)}" if first else ""
    print(f"exarl: error: the MPI job ended abnormally ({how}){who}. The run directory keeps its last checkpoint: "
          f"{resume}", file=sys.stderr)
    return 128 - code if code < 0 else code
