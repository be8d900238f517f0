"""Training progress on the terminal: a live bar when interactive, a line per evaluation otherwise.

The bar and the lines count iterations, or env steps when the step budget (``train.max_env_steps``)
is what ends the run: ``iter 50  1,204,000/3,000,000 steps``, not ``iter 50/100000``.
"""

from __future__ import annotations

import sys

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from exarl.trainer import TrainConfig


class TrainingProgress:
    """Context manager; ``update(row)`` takes one metrics row per iteration."""

    def __init__(self, settings: TrainConfig, enabled: bool = True):
        self.total = settings.iterations
        self.max_steps = settings.max_env_steps
        self.console = Console(stderr=True)
        self.enabled = enabled
        self.live = enabled and self.console.is_terminal
        self.last_eval: float | None = None
        self._prev = (0.0, 0)  # (wall time, env steps) of the previous row
        self.progress = Progress(
            TextColumn("[bold]{task.fields[where]}"), BarColumn(bar_width=10),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
            console=self.console, disable=not self.live,
        )
        self.task = self.progress.add_task("train", total=self.total, info="", where=f"iter 0/{self.total}")

    def __enter__(self) -> TrainingProgress:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.__exit__(*exc)

    def steps_bind(self, iteration: int, steps: float) -> bool:
        """Whether the step budget, not the iteration count, is ending the run (the one nearer its end)."""
        return self.max_steps > 0 and steps / self.max_steps >= iteration / max(self.total, 1)

    def position(self, iteration: int, steps: float) -> tuple[str, float, float]:
        """(text, completed, total) of the bound that ends the run."""
        if self.steps_bind(iteration, steps):
            text = f"iter {iteration}  {steps:,.0f}/{self.max_steps:,} steps"
            return text, min(steps, self.max_steps), self.max_steps
        return f"iter {iteration}/{self.total}", iteration, self.total

    def update(self, row: dict) -> None:
        wall, steps = row["wall_time_s"], row["env_steps"]
        rate = (steps - self._prev[1]) / max(wall - self._prev[0], 1e-9)
        self._prev = (wall, steps)
        if row.get("eval_return") is not None:
            self.last_eval = row["eval_return"]
        last = "-" if self.last_eval is None else f"{self.last_eval:.1f}"
        where, completed, total = self.position(int(row["iteration"]), steps)
        counted = "" if self.steps_bind(int(row["iteration"]), steps) else f"{steps:,.0f} steps "
        info = (f"{counted}{rate:,.0f}/s  best {row['return_max']:.1f} "
                f"mean {row['return_mean']:.1f}  eval {last}")
        self.progress.update(self.task, completed=completed, total=total, info=info, where=where)
        if self.enabled and not self.live and row.get("eval_return") is not None:
            print(f"{where}  {info}", file=sys.stderr, flush=True)
