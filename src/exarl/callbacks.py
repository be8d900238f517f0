"""Callbacks: what runs after every iteration, the run's own bookkeeping included.

A callback is called with the iteration's metrics row (a dict: the columns of ``metrics.csv``)
and those of the keyword arguments ``state`` (the :class:`~exarl.agents.SearchState`),
``run_dir`` (the :class:`~exarl.runs.RunDir`) and ``trainer`` that it names (all of them if it
takes ``**kwargs``); returning ``False`` stops the run cleanly, SB3's ``on_step`` convention.
Every run calls :data:`BUILTIN` first -- the evaluation (which adds its columns to the row), the
metrics files, the checkpoints -- then the user's, in order, on the same row.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable

import numpy as np

Callback = Callable[..., "bool | None"]
KEYWORDS = ("state", "run_dir", "trainer")


def evaluation(row: dict, *, state, trainer) -> None:
    """θ itself on its evaluation episodes when due (every ``eval_every`` iterations and at the
    last): ``eval_return``, ``eval_std`` and ``eval_s`` into the row, its time into ``wall_time_s``."""
    if not trainer.eval_due(state):
        return
    t0 = time.perf_counter()
    returns = trainer.evaluate(state)
    eval_s = time.perf_counter() - t0
    row.update(eval_return=float(returns.mean()), eval_std=float(returns.std()), eval_s=eval_s,
               wall_time_s=row["wall_time_s"] + eval_s)


def metrics(row: dict, *, run_dir, trainer) -> None:
    """The iteration's rows of ``timing.csv`` (one per rank, if the workflow times its ranks),
    their summary into the row, then the row into ``metrics.csv``."""
    take = getattr(trainer.workflow, "take_timing", None)
    if take is not None:
        wall_s = row["rollout_s"] + row["update_s"] + row["eval_s"]
        rows = take(int(row["iteration"]), wall_s, row["update_s"])
        run_dir.metrics.append_timing(rows)
        learner = next(r for r in rows if r["rank"] == 0)
        actors = [r for r in rows if r["role"] != "learner"]
        row.update(comm_s=learner["comm_s"], idle_s=learner["idle_s"],
                   utilization=float(np.mean([r["utilization"] for r in actors])) if actors else 0.0)
    run_dir.metrics.append(row)


def checkpoint(row: dict, *, state, run_dir, trainer) -> None:
    """A checkpoint every ``checkpoint_every`` iterations (the trainer writes the last one)."""
    t = trainer.settings
    if state.iteration % t.checkpoint_every == 0:
        run_dir.checkpoints.save(state, row["wall_time_s"], t.keep_checkpoints)


BUILTIN: tuple[Callback, ...] = (evaluation, metrics, checkpoint)
"""The callbacks of every run, before the user's."""


def keywords(callback: Callback) -> tuple[str, ...]:
    """The keyword arguments (:data:`KEYWORDS`) ``callback`` takes."""
    try:
        params = inspect.signature(callback).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: the row alone
        return ()
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return KEYWORDS
    return tuple(p.name for p in params if p.name in KEYWORDS)
