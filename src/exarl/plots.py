"""Figures: learning curves of one or several runs."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from exarl.runs import RunDir  # noqa: E402


def learning_curve(runs: Sequence[str | Path], out: str | Path, title: str | None = None) -> Path:
    """Mean/max candidate return and evaluation return vs env steps, one colour per run."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, path in enumerate(runs):
        run = RunDir.open(path)
        rows = run.metrics()
        colour = f"C{i % 10}"
        label = run.path.name if len(runs) > 1 else ""
        steps = [r["env_steps"] for r in rows]
        ax.plot(steps, [r["return_mean"] for r in rows], color=colour, alpha=0.45, lw=1,
                label=f"{label} candidates (mean)".strip())
        ev = [(r["env_steps"], r["eval_return"]) for r in rows if r.get("eval_return") is not None]
        if ev:
            ax.plot(*zip(*ev), "o-", color=colour, ms=3, lw=1.6, label=f"{label} evaluation".strip())
    ax.set_xlabel("training env steps")
    ax.set_ylabel("episode return")
    ax.set_title(title or ("learning curve: " + ", ".join(Path(p).name for p in runs)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
