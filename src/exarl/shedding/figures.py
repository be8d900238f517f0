"""Figure 3b of the paper: bus voltages after a fault against the recovery envelope, for a
trained policy and the baselines."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from exarl.grid.recovery import envelope
from exarl.grid.scenario import Scenario
from exarl.shedding.studies import IEEE39


def voltage_recovery(results: Sequence, scenario: Scenario, out: str | Path, title: str = "") -> Path:
    """One panel per observed bus: |V| of every controller's run (``CaseResult`` with a trace)
    and the envelope (0.7 / 0.8 / 0.9 / 0.95 pu after clearing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from exarl.plots import finish

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), dpi=120, sharex=True, sharey=True)
    t_end = max(r.trace["t"][-1] for r in results)
    t = np.linspace(0.0, t_end, 2000)
    floor = np.where(t >= scenario.fault_end, envelope(t - scenario.fault_end), np.nan)
    for ax, (column, bus) in zip(axes.flat, enumerate(IEEE39.observed)):
        for i, r in enumerate(results):
            label = f"{r.controller} ({'meets' if r.meets_envelope else 'fails'} the envelope)"
            ax.plot(r.trace["t"], r.trace["v"][:, column], color=f"C{i}", lw=1.3, label=label)
        ax.plot(t, floor, "k--", lw=1.0, label="recovery envelope")
        ax.set_title(f"bus {bus}")
        ax.set_ylim(0.0, 1.1)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("|V| (pu)")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(title or f"fault at bus {scenario.fault_bus}, {scenario.fault_duration:g} s")
    return finish(fig, None, out)
