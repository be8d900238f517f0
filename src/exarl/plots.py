"""Figures: learning curves of one or several runs (or of groups of seeds), a scaling curve."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from exarl.runs import RunDir  # noqa: E402


def learning_curve(runs: Sequence[str | Path], out: str | Path, title: str | None = None) -> Path:
    """Mean/max candidate return and evaluation return vs env steps, one colour per run."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, path in enumerate(runs):
        run = RunDir.open(path)
        rows = run.metrics.rows()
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
    return finish(fig, ax, out)


def seed_groups(runs: Sequence[str | Path]) -> dict[str, list[RunDir]]:
    """Runs grouped by their config with the seed left out; each group named by the longest
    common prefix of its run directory names (``lstm32-s0``, ``lstm32-s1`` -> ``lstm32``)."""
    groups: dict[str, list[RunDir]] = {}
    for path in runs:
        run = RunDir.open(path)
        config = run.config()
        config.train.seed = 0
        config.train.iterations = 0
        groups.setdefault(config.to_toml(), []).append(run)
    named = {}
    for members in groups.values():
        names = [m.path.name for m in members]
        prefix = names[0][:len(_common_prefix(names))].rstrip("-_ s") or names[0]
        named[prefix if prefix not in named else f"{prefix} ({len(named)})"] = members
    return named


def _common_prefix(names: list[str]) -> str:
    first, last = min(names), max(names)
    n = next((i for i, (a, b) in enumerate(zip(first, last)) if a != b), min(len(first), len(last)))
    return first[:n] if len(names) > 1 else first


def learning_curve_bands(runs: Sequence[str | Path], out: str | Path, title: str | None = None) -> Path:
    """Evaluation return vs iteration per group of seeds: the mean and the min-max band."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, (name, members) in enumerate(seed_groups(runs).items()):
        curves = []
        for run in members:
            rows = [(r["iteration"], r["eval_return"]) for r in run.metrics.rows() if r.get("eval_return") is not None]
            curves.append(dict(rows))
        iterations = sorted(set.intersection(*(set(c) for c in curves)))
        values = np.array([[c[j] for j in iterations] for c in curves])
        colour = f"C{i % 10}"
        ax.plot(iterations, values.mean(axis=0), "o-", ms=2.5, color=colour, lw=1.6,
                label=f"{name} (mean of {len(members)} seed{'s' * (len(members) > 1)})")
        ax.fill_between(iterations, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.2, lw=0)
    ax.set_xlabel("iteration")
    ax.set_ylabel("evaluation return")
    ax.set_title(title or "learning curves (band: min-max over seeds)")
    return finish(fig, ax, out)


def scaling_curve(table: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Speed-up vs ranks from a CSV with columns ``workflow, ranks, speedup, kind`` (``measured``
    or ``projected``): solid for measured points, dashed for projections, the ideal line."""
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    fig, ax = plt.subplots(figsize=(6, 4.2), dpi=120)
    top = max(int(r["ranks"]) for r in rows)
    ax.plot([1, top], [1, top], color="0.6", lw=1, label="ideal")
    for i, workflow in enumerate(dict.fromkeys(r["workflow"] for r in rows)):
        for kind, style in (("measured", "o-"), ("projected", "s--")):
            pts = sorted((int(r["ranks"]), float(r["speedup"])) for r in rows
                         if r["workflow"] == workflow and r["kind"] == kind)
            if pts:
                ax.plot(*zip(*pts), style, color=f"C{i}", ms=4, label=f"{workflow}, {kind}")
    ax.set_xlabel("MPI ranks")
    ax.set_ylabel("speed-up vs 1 rank")
    ax.set_title(title or "speed-up")
    return finish(fig, ax, out)


def finish(fig, ax, out: str | Path) -> Path:
    """Grid and legend on ``ax`` (None: already done), the layout tightened, ``fig`` written to
    ``out`` and closed; the path."""
    if ax is not None:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
