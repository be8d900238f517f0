"""Training progress on the terminal: a live bar when interactive, a line per evaluation otherwise."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from exarl.config import Config


class TrainingProgress:
    """Context manager; ``update(row)`` takes one metrics row per iteration."""

    def __init__(self, config: Config, enabled: bool = True):
        self.total = config.train.iterations
        self.console = Console(stderr=True)
        self.enabled = enabled
        self.live = enabled and self.console.is_terminal
        self.last_eval: float | None = None
        self._prev = (0.0, 0)  # (wall time, env steps) of the previous row
        self.progress = Progress(
            TextColumn("[bold]iter"), MofNCompleteColumn(), BarColumn(bar_width=10),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
            console=self.console, disable=not self.live,
        )
        self.task = self.progress.add_task("train", total=self.total, info="")

    def __enter__(self) -> TrainingProgress:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.__exit__(*exc)

    def update(self, row: dict) -> None:
        wall, steps = row["wall_time_s"], row["env_steps"]
        rate = (steps - self._prev[1]) / max(wall - self._prev[0], 1e-9)
        self._prev = (wall, steps)
        if row.get("eval_return") is not None:
            self.last_eval = row["eval_return"]
        last = "-" if self.last_eval is None else f"{self.last_eval:.1f}"
        info = (f"{steps:,.0f} steps {rate:,.0f}/s  best {row['return_max']:.1f} "
                f"mean {row['return_mean']:.1f}  eval {last}")
        self.progress.update(self.task, completed=row["iteration"], info=info)
        if self.enabled and not self.live and row.get("eval_return") is not None:
            print(f"iter {row['iteration']}/{self.total}  {info}", file=sys.stderr, flush=True)
