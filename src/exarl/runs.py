"""The run directory: resolved config, metrics, checkpoints, final policy; resume.

Layout::

    RUN_DIR/
      config.toml            the resolved config (every key, defaults included)
      metrics.csv            one row per iteration (see METRICS)
      timing.csv             one row per iteration and MPI rank: rollout / comm / update / idle seconds
      checkpoints/ckpt_XXXXXX.npz   agent state after XXXXXX iterations (last few kept)
      policy.npz             theta + observation normalizer + what it takes to rebuild the policy
      learning_curve.png

Every file is written to a temporary name and renamed, so a kill leaves the previous version
intact; ``resume`` drops metric rows newer than the last checkpoint.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exarl.agents.ars import ARSState
from exarl.config import Config, load_config
from exarl.errors import ConfigError, RunDirError
from exarl.normalizer import ObsNormalizer, RunningStats

METRICS = [
    "iteration", "env_steps", "wall_time_s", "return_mean", "return_max", "return_std", "top_return",
    "eval_return", "eval_std", "step_size", "noise", "step_norm", "bad_candidates",
    "rollout_s", "update_s", "eval_s", "comm_s", "idle_s", "utilization",
]
"""Columns of metrics.csv; ``eval_return``/``eval_std`` are empty on rows without evaluation.
``comm_s``/``idle_s`` are the learner's, ``utilization`` the actors' mean rollout share of the
iteration's wall time (per rank: timing.csv)."""

TIMING = ["iteration", "rank", "role", "tasks", "rollout_s", "env_s", "comm_s", "idle_s", "update_s", "utilization"]
"""Columns of timing.csv: one row per iteration and rank (seconds; ``env_s`` the part of the
rollouts spent inside the env — the simulation; utilization = rollout / wall)."""


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


@dataclass
class Checkpoint:
    state: ARSState
    wall_time_s: float


class RunDir:
    """A run directory on disk."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def timing_path(self) -> Path:
        return self.path / "timing.csv"

    @property
    def policy_path(self) -> Path:
        return self.path / "policy.npz"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    @classmethod
    def create(cls, path: str | Path | None, config: Config) -> RunDir:
        """A new run directory (``runs/<env>-<time>`` when no path is given)."""
        if path is None:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            name = config.env.id.replace("/", "_").replace(":", "_")
            path = Path("runs") / f"{name}-{stamp}"
            n = 1
            while path.exists():
                path = Path("runs") / f"{name}-{stamp}-{n}"
                n += 1
        run = cls(path)
        if run.metrics_path.exists() or run.checkpoint_dir.exists():
            raise ConfigError(f"{run.path} already holds a run: use --resume {run.path} or another --out")
        run.path.mkdir(parents=True, exist_ok=True)
        run.save_config(config)
        _atomic_write(run.metrics_path, (",".join(METRICS) + "\n").encode())
        return run

    def save_config(self, config: Config) -> None:
        _atomic_write(self.path / "config.toml", config.to_toml().encode())

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        run = cls(path)
        if not run.path.is_dir():
            raise RunDirError(f"run directory not found: {run.path}")
        if not (run.path / "config.toml").is_file():
            raise RunDirError(f"{run.path} is not a run directory (no config.toml)")
        return run

    def config(self) -> Config:
        return load_config(self.path / "config.toml")

    # -- metrics ----------------------------------------------------------------------------
    def append_metrics(self, row: dict) -> None:
        line = io.StringIO()
        csv.DictWriter(line, METRICS, extrasaction="ignore").writerow(
            {k: ("" if row.get(k) is None else row[k]) for k in METRICS})
        with open(self.metrics_path, "a") as f:
            f.write(line.getvalue())
            f.flush()

    def append_timing(self, rows: list[dict]) -> None:
        out = io.StringIO()
        writer = csv.writer(out)
        if not self.timing_path.exists():
            writer.writerow(TIMING)
        writer.writerows([f"{row[k]:.6f}" if isinstance(row[k], float) else row[k] for k in TIMING] for row in rows)
        with open(self.timing_path, "a") as f:
            f.write(out.getvalue())

    def timing(self) -> list[dict]:
        """Rows of timing.csv (numbers as floats, role as text); [] if there is none."""
        if not self.timing_path.is_file():
            return []
        with open(self.timing_path, newline="") as f:
            return [{k: (v if k == "role" else float(v)) for k, v in row.items()} for row in csv.DictReader(f)]

    def metrics(self) -> list[dict[str, float | None]]:
        """Rows of metrics.csv as floats (None for empty cells); malformed rows are skipped."""
        if not self.metrics_path.is_file():
            raise RunDirError(f"{self.path}: no metrics.csv")
        rows = []
        with open(self.metrics_path, newline="") as f:
            for raw in csv.DictReader(f):
                try:
                    rows.append({k: (float(v) if v not in ("", None) else None) for k, v in raw.items() if k})
                except ValueError:
                    continue
        return rows

    def truncate_metrics(self, iteration: int) -> None:
        """Keep only rows up to ``iteration`` (after resuming from that checkpoint)."""
        keep = [",".join(METRICS)]
        with open(self.metrics_path, newline="") as f:
            reader = csv.reader(f)
            next(reader, None)
            for cells in reader:
                try:
                    if len(cells) == len(METRICS) and int(float(cells[0])) <= iteration:
                        keep.append(",".join(cells))
                except ValueError:
                    continue
        _atomic_write(self.metrics_path, ("\n".join(keep) + "\n").encode())
        if self.timing_path.is_file():
            rows = []
            with open(self.timing_path, newline="") as f:
                for row in csv.DictReader(f):
                    try:
                        if int(float(row["iteration"])) <= iteration and None not in row.values():
                            rows.append(row)
                    except (TypeError, ValueError):  # a row cut short by a kill
                        continue
            out = io.StringIO()
            writer = csv.DictWriter(out, TIMING)
            writer.writeheader()
            writer.writerows(rows)
            _atomic_write(self.timing_path, out.getvalue().encode())

    # -- checkpoints ------------------------------------------------------------------------
    def save_checkpoint(self, state: ARSState, wall_time_s: float, keep: int) -> Path:
        self.checkpoint_dir.mkdir(exist_ok=True)
        path = self.checkpoint_dir / f"ckpt_{state.iteration:06d}.npz"
        buf = io.BytesIO()
        np.savez(buf, theta=state.theta, step_size=state.step_size, noise=state.noise,
                 iteration=state.iteration, env_steps=state.env_steps, wall_time_s=wall_time_s,
                 stats_count=state.obs_stats.count, stats_mean=state.obs_stats.mean, stats_m2=state.obs_stats.m2)
        _atomic_write(path, buf.getvalue())
        for old in sorted(self.checkpoint_dir.glob("ckpt_*.npz"))[:-keep]:
            old.unlink()
        return path

    def latest_checkpoint(self) -> Checkpoint:
        """The newest readable checkpoint (a corrupt newest one falls back to the previous)."""
        paths = sorted(self.checkpoint_dir.glob("ckpt_*.npz"), reverse=True)
        if not paths:
            raise RunDirError(f"{self.path}: no checkpoint to resume from (in {self.checkpoint_dir})")
        errors = []
        for path in paths:
            try:
                return _read_checkpoint(path)
            except (OSError, KeyError, ValueError) as err:
                errors.append(f"{path.name}: {err}")
        raise RunDirError(f"{self.path}: every checkpoint is corrupt ({'; '.join(errors)})")

    # -- policy -----------------------------------------------------------------------------
    def save_policy(self, theta: np.ndarray, normalizer: ObsNormalizer, meta: dict) -> None:
        buf = io.BytesIO()
        np.savez(buf, theta=theta, obs_mean=normalizer.mean, obs_inv_std=normalizer.inv_std,
                 meta=np.array(json.dumps(meta)))
        _atomic_write(self.policy_path, buf.getvalue())


def _read_checkpoint(path: Path) -> Checkpoint:
    with np.load(path) as z:
        stats = RunningStats(float(z["stats_count"]), z["stats_mean"].copy(), z["stats_m2"].copy())
        state = ARSState(z["theta"].copy(), float(z["step_size"]), float(z["noise"]), int(z["iteration"]),
                         stats, int(z["env_steps"]))
        return Checkpoint(state, float(z["wall_time_s"]))


def read_policy_file(path: str | Path) -> tuple[np.ndarray, ObsNormalizer, dict]:
    """theta, normalizer and metadata of a policy.npz (or of RUN_DIR/policy.npz)."""
    path = Path(path)
    if path.is_dir():
        path = path / "policy.npz"
    if not path.is_file():
        raise RunDirError(f"policy file not found: {path}")
    try:
        with np.load(path) as z:
            return z["theta"].copy(), ObsNormalizer(z["obs_mean"].copy(), z["obs_inv_std"].copy()), json.loads(
                str(z["meta"]))
    except (OSError, KeyError, ValueError) as err:
        raise RunDirError(f"{path}: not a readable exarl policy file ({err})") from None
