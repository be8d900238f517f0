"""The run directory: resolved config, metrics, checkpoints, final policy; resume.

Layout::

    RUN_DIR/
      config.toml            the resolved config (every key, defaults included)
      metrics.csv            one row per iteration (see :data:`~exarl.runs.metrics.METRICS`)
      timing.csv             one row per iteration and MPI rank: rollout / comm / update / idle seconds
      checkpoints/ckpt_XXXXXX.npz   agent state after XXXXXX iterations (last few kept)
      policy.npz             theta + observation normalizer + what it takes to rebuild the policy
                             (the format: :mod:`exarl.policy_file`)
      learning_curve.png

:class:`RunDir` is the layout; its ``metrics`` (:mod:`.metrics`) and ``checkpoints``
(:mod:`.checkpoints`) own their files. Every file is written to a temporary name and renamed,
so a kill leaves the previous version intact; a resumed run drops metric rows newer than its
checkpoint.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from exarl.errors import ConfigError, RunDirError, cut
from exarl.files import atomic_write
from exarl.normalizer import ObsNormalizer
from exarl.policy_file import write_policy_file
from exarl.runs.checkpoints import Checkpoint, Checkpoints, read_checkpoint
from exarl.runs.metrics import METRICS, TIMING, MetricsLog

__all__ = ["METRICS", "TIMING", "Checkpoint", "Checkpoints", "MetricsLog", "RunDir", "read_checkpoint"]


class RunDir:
    """A run directory on disk: where its files are, making a new one, opening one to resume."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.metrics = MetricsLog(self.path)
        self.checkpoints = Checkpoints(self.path / "checkpoints")
        self._made: list[Path] = []  # what create() made, for discard()
        self._made_files: list[Path] = []

    @property
    def config_path(self) -> Path:
        return self.path / "config.toml"

    @property
    def policy_path(self) -> Path:
        return self.path / "policy.npz"

    def holds_a_run(self) -> bool:
        return self.metrics.metrics_path.exists() or self.checkpoints.path.exists()

    @staticmethod
    def check_new(path: str | Path | None) -> None:
        """RunDirError unless a new run directory can be made at ``path`` (None: under runs/);
        creates nothing."""
        if path is None:
            return
        if str(path).strip() == "":
            raise RunDirError("--out '': name a run directory (or leave --out out for a new one under runs/)")
        path = Path(path)
        name = cut(path)
        if any(len(os.fsencode(part)) > 255 for part in path.absolute().parts):
            raise RunDirError(f"--out {name}: a path component is longer than 255 bytes")
        try:
            if path.exists() and not path.is_dir():
                raise RunDirError(f"--out {name}: exists and is not a directory")
            if path.is_dir() and RunDir(path).holds_a_run():
                raise ConfigError(f"{name} already holds a run: use --resume {name} or another --out")
            for parent in path.absolute().parents:
                if parent.exists():
                    if not parent.is_dir():
                        raise RunDirError(f"--out {name}: {cut(parent)} is not a directory")
                    if not os.access(parent, os.W_OK | os.X_OK):
                        raise RunDirError(f"--out {name}: cannot create it in {cut(parent)} (permission denied)")
                    break
        except OSError as err:
            raise RunDirError(f"--out {name}: {err.strerror or err}") from None

    @classmethod
    def create(cls, path: str | Path | None, config_toml: str, env_id: str) -> RunDir:
        """A new run directory holding ``config_toml`` as config.toml (``runs/<env_id>-<time>``
        when no path is given)."""
        cls.check_new(path)
        if path is None:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            name = env_id.replace("/", "_").replace(":", "_")
            path = Path("runs") / f"{name}-{stamp}"
            n = 1
            while path.exists():
                path = Path("runs") / f"{name}-{stamp}-{n}"
                n += 1
        run = cls(path)
        if run.holds_a_run():
            raise ConfigError(f"{cut(run.path)} already holds a run: use --resume {cut(run.path)} or another --out")
        run._made = [p for p in [run.path, *run.path.parents] if not p.exists()]
        run._made_files = [p for p in (run.config_path, run.metrics.metrics_path, run.metrics.timing_path)
                           if not p.exists()]
        try:
            run.path.mkdir(parents=True, exist_ok=True)
            run.save_config(config_toml)
            run.metrics.start()
        except OSError as err:
            run.discard()
            raise RunDirError(f"cannot create the run directory {cut(run.path)}: {err.strerror or err}") from None
        return run

    def discard(self) -> bool:
        """Remove what :meth:`create` made (a run that failed before its first checkpoint):
        its own files, then the directories it made if they are empty; whether the run
        directory itself is gone."""
        self.metrics.close()
        for path in self._made_files + [self.path / ".config.toml.tmp", self.path / ".metrics.csv.tmp"]:
            if path.is_file():
                path.unlink()
        for directory in self._made:
            try:
                directory.rmdir()
            except OSError:
                break
        self._made, self._made_files = [], []
        return not self.path.exists()

    def save_config(self, config_toml: str) -> None:
        atomic_write(self.config_path, config_toml.encode())

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        """An existing run directory (one holding a config.toml); RunDirError naming it otherwise."""
        if str(path).strip() == "":
            raise RunDirError("'' is not a run directory: name one")
        run = cls(path)
        name = cut(run.path)
        if not run.path.exists():
            raise RunDirError(f"run directory not found: {name}")
        if not run.path.is_dir():
            raise RunDirError(f"{name} is not a run directory (it is a file)")
        if not run.config_path.is_file():
            raise RunDirError(f"{name} is not a run directory (no config.toml)")
        return run

    def check_resumable(self) -> None:
        """RunDirError unless this run can be continued: a checkpoint file, and metrics and timing
        files that are files (cheap: nothing is read)."""
        if not self.checkpoints.paths():
            raise RunDirError(f"{cut(self.path)}: no checkpoint to resume from (in {cut(self.checkpoints.path)})")
        for path in (self.metrics.metrics_path, self.metrics.timing_path):
            if path.exists() and not path.is_file():
                raise RunDirError(f"{cut(path)}: not a file (move it away to resume)")

    def save_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, meta: dict) -> None:
        """Write ``policy.npz`` (:func:`exarl.policy_file.write_policy_file`)."""
        write_policy_file(self.policy_path, theta, normalizer, meta)
