"""A run's checkpoints: ``RUN_DIR/checkpoints/ckpt_XXXXXX.npz``, the agent state after XXXXXX
iterations (the last few kept), written atomically, read back checked."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exarl.agents.antithetic import SearchState
from exarl.errors import RunDirError, cut
from exarl.files import UNREADABLE, atomic_write, unreadable_reason
from exarl.normalizer import RunningStats


@dataclass
class Checkpoint:
    state: SearchState
    wall_time_s: float
    path: Path | None = None
    skipped: list[str] = field(default_factory=list)
    """Newer checkpoints passed over on the way to this one, each as 'NAME: why'."""


class Checkpoints:
    """The checkpoint files of one run directory, in ``path``."""

    def __init__(self, path: Path):
        self.path = path

    def save(self, state: SearchState, wall_time_s: float, keep: int) -> Path:
        """Write the checkpoint of ``state``; keep the ``keep`` newest."""
        self.path.mkdir(exist_ok=True)
        path = self.path / f"ckpt_{state.iteration:06d}.npz"
        buf = io.BytesIO()
        np.savez(buf, theta=state.theta, step_size=state.step_size, noise=state.noise,
                 iteration=state.iteration, env_steps=state.env_steps, wall_time_s=wall_time_s,
                 stats_count=state.obs_stats.count, stats_mean=state.obs_stats.mean, stats_m2=state.obs_stats.m2)
        atomic_write(path, buf.getvalue())
        for old in sorted(self.path.glob("ckpt_*.npz"))[:-keep]:
            old.unlink()
        return path

    def paths(self) -> list[Path]:
        """Checkpoint files, newest first."""
        if not self.path.is_dir():
            return []
        return sorted(self.path.glob("ckpt_*.npz"), reverse=True)

    def latest(self, n_params: int | None = None, obs_dim: int | None = None) -> Checkpoint:
        """The newest usable checkpoint: readable, finite and (when given) of ``n_params`` parameters
        and ``obs_dim`` observations; a damaged or foreign newer one is passed over and named in
        ``skipped``. RunDirError naming each one when none is usable. Each file is read once."""
        paths = self.paths()
        if not paths:
            raise RunDirError(f"{cut(self.path.parent)}: no checkpoint to resume from (in {cut(self.path)})")
        skipped = []
        for path in paths:
            try:
                ckpt = read_checkpoint(path)
            except RunDirError as err:
                skipped.append(f"{path.name}: {err.args[0].split(': ', 1)[-1]}")
                continue
            theta, mean = ckpt.state.theta, ckpt.state.obs_stats.mean
            if n_params is not None and len(theta) != n_params:
                skipped.append(f"{path.name}: {len(theta)} parameters, the configured policy has {n_params}")
            elif obs_dim is not None and len(mean) != obs_dim:
                skipped.append(f"{path.name}: observations of size {len(mean)}, the env's are {obs_dim}")
            else:
                ckpt.skipped = skipped
                return ckpt
        what = "corrupt or not of this run's config" if n_params is not None else "corrupt"
        raise RunDirError(f"{cut(self.path.parent)}: no usable checkpoint, every one is {what} ({'; '.join(skipped)})")


def read_checkpoint(path: Path) -> Checkpoint:
    """One checkpoint file, checked (shapes agree, numbers finite); RunDirError naming what is wrong."""
    try:
        with np.load(path) as z:
            theta = np.asarray(z["theta"], dtype=np.float64).copy()
            stats = RunningStats(float(z["stats_count"]), np.asarray(z["stats_mean"], dtype=np.float64).copy(),
                                 np.asarray(z["stats_m2"], dtype=np.float64).copy())
            state = SearchState(theta, float(z["step_size"]), float(z["noise"]), int(z["iteration"]), stats,
                                int(z["env_steps"]))
            wall = float(z["wall_time_s"])
    except UNREADABLE as err:
        raise RunDirError(f"{cut(path)}: {unreadable_reason(err)}") from None
    problem = _state_problem(state)
    if problem:
        raise RunDirError(f"{cut(path)}: {problem}")
    return Checkpoint(state, wall, path)


def _state_problem(state: SearchState) -> str | None:
    stats = state.obs_stats
    if state.theta.ndim != 1 or stats.mean.ndim != 1 or stats.mean.shape != stats.m2.shape:
        return "arrays of the wrong shape"
    if not (np.isfinite(state.theta).all() and np.isfinite(stats.mean).all() and np.isfinite(stats.m2).all()
            and math.isfinite(stats.count)):
        return "non-finite theta or observation statistics"
    if not (math.isfinite(state.step_size) and math.isfinite(state.noise) and state.step_size > 0 and state.noise > 0):
        return f"step size {state.step_size} and noise {state.noise} must be finite and > 0"
    if state.iteration < 0 or state.env_steps < 0 or stats.count < 0:
        return "negative iteration, step or sample count"
    return None
