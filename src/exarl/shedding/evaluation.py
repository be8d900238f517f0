"""Per-case evaluation: a policy and the baselines on the same faults, side by side.

:func:`run` plays one controller on a list of scenarios in one batched simulation and returns
one :class:`CaseResult` per scenario: Eq. 1's total reward, whether every observed bus meets
the recovery envelope (0.8 / 0.9 / 0.95 pu within 0.33 / 0.5 / 1.5 s of clearing, for good),
MW shed per controlled bus, and the time after clearing from which each observed bus holds
0.8 / 0.9 / 0.95 pu. :func:`best_open_loop` searches a schedule per case; :func:`write` saves
the table (CSV and markdown).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exarl.grid.recovery import LEVELS, recovery_figures
from exarl.grid.scenario import Scenario
from exarl.shedding.baselines import CONTROLLED, OBSERVED, OpenLoopSchedule, open_loop_family, refine, schedule
from exarl.shedding.env import LoadSheddingEnv, load_shedding
from exarl.shedding.scenarios import point_name

ENV_ONLY = ("scenarios", "fault_buses", "fault_durations", "operating_points", "fault_start", "fault_starts")
"""Training-time env arguments that do not apply when the scenarios are given."""
PAPER_RULE = {"hard_limit_s": 4.0, "hard_limit_ends": True, "hard_limit_envelope": False}
"""Eq. 1's -M as the paper has it (below 0.95 pu 4 s after clearing, ending the episode; not on the
envelope's earlier points): what reported rewards use."""


@dataclass
class CaseResult:
    """One controller on one scenario."""

    controller: str
    fault_bus: int | None
    fault_duration: float
    reward: float
    meets_envelope: bool
    shed_mw: dict[int, float]
    """MW shed at each controlled bus over the episode."""
    recovery_s: dict[int, dict[float, float]]
    """Per observed bus, per level: seconds after clearing from which |V| stays above it (inf: never)."""
    steps: int
    operating_point: str = "base"
    """Name of the scenario's operating point (:func:`exarl.shedding.scenarios.point_name`)."""
    diverged: bool = False
    fault_start: float = 1.0
    trace: dict | None = None
    """With ``run(..., traces=True)``: ``t`` (n_t,) s and ``v`` (n_t, 4) |V| pu at the observed buses."""
    schedule: list = field(default_factory=list)
    """For an open-loop schedule: the fraction shed at each bus at control steps 0, 1, .. (n_steps, 3)."""

    @property
    def case(self) -> str:
        fault = "no fault" if self.fault_bus is None else f"bus {self.fault_bus}, {self.fault_duration:g} s"
        if self.fault_bus is not None and abs(self.fault_start - 1.0) > 1e-9:
            fault += f" from {self.fault_start:g} s"
        return fault if self.operating_point == "base" else f"{fault} at {self.operating_point}"


def env_kwargs(kwargs: dict) -> dict:
    """A trained env's arguments minus those that choose scenarios (the evaluation does)."""
    return {k: v for k, v in kwargs.items() if k not in ENV_ONLY}


def reported_kwargs(kwargs: dict) -> dict:
    """A trained env's arguments for reporting: :func:`env_kwargs` under the paper's Eq. 1 (:data:`PAPER_RULE`)."""
    return {**env_kwargs(kwargs), **PAPER_RULE}


def run(controller, scenarios: Sequence[Scenario], kwargs: dict | None = None,
        traces: bool = False) -> list[CaseResult]:
    """Play ``controller`` on every scenario (one batched simulation) with env arguments ``kwargs``;
    with ``traces`` each result keeps its voltage trace (every integration step)."""
    kwargs = {**env_kwargs(kwargs or {}), **controller.env_overrides}
    pool = load_shedding(len(scenarios), record=True, **kwargs)
    env = pool.unwrapped
    obs = pool.reset(scenarios=scenarios)
    controller.reset(scenarios, env.initial_load_pu * 100.0)
    k = len(scenarios)
    total, steps = np.zeros(k), np.zeros(k, int)
    active = np.ones(k, bool)
    while active.any():  # an ended episode sheds no more (step masks it): online is its final state
        obs, reward, terminated, truncated = pool.step(controller.act(env.sim.t, obs), active)
        total += np.where(active, reward, 0.0)
        steps += active
        active &= ~(terminated | truncated)
    trace = env.sim.trace()
    shed_mw = (1.0 - env.sim.online.T) * env.initial_load_pu * 100.0
    results = [_case_result(controller.name, s, total[i], steps[i], env, trace, i, shed_mw[i])
               for i, s in enumerate(scenarios)]
    if traces:
        columns = [list(trace["buses"]).index(b) for b in OBSERVED]
        for i, r in enumerate(results):
            upto = trace["t"] <= r.steps * env.control_interval + 1e-9
            r.trace = {"t": trace["t"][upto], "v": np.abs(trace["v"][upto][:, columns, i])}
    return results


def _case_result(name: str, s: Scenario, reward: float, steps: int, env: LoadSheddingEnv, trace: dict, i: int,
                 shed_mw: np.ndarray) -> CaseResult:
    t = trace["t"]
    t_stop = steps * env.control_interval
    upto = t <= t_stop + 1e-9
    clear = s.fault_end if s.has_fault else s.fault_start
    recovery, meets = {}, True
    buses = list(trace["buses"])
    for bus in OBSERVED:
        v = np.abs(trace["v"][upto, buses.index(bus), i])
        fig = recovery_figures(t[upto], v, clear)
        recovery[bus] = {level: fig[f"t_{level:g}"] for level in LEVELS}
        meets &= fig["meets_envelope"]
    diverged = bool(env.sim.diverged[i])
    return CaseResult(name, s.fault_bus if s.has_fault else None, s.fault_duration if s.has_fault else 0.0,
                      float(reward), bool(meets and not diverged), dict(zip(CONTROLLED, map(float, shed_mw))),
                      recovery, int(steps), point_name(s), diverged, s.fault_start)


def best_open_loop(scenarios: Sequence[Scenario], kwargs: dict | None = None, batch: int = 512) -> list[CaseResult]:
    """Per scenario, the best-reward schedule of :func:`~exarl.shedding.baselines.open_loop_family`
    (totals 0, 20, .., 100 % per bus, from the fault's step or the next; then ±10 % per bus
    around the best), and the best-reward one of those that meets the envelope (if any does):
    two results per scenario, ``best open loop`` and ``best open loop meeting the envelope``."""
    kwargs = env_kwargs(kwargs or {})
    probe = load_shedding(1, **kwargs).unwrapped
    n_steps, dt = probe.steps_per_episode, probe.control_interval
    out = []
    for s in scenarios:
        fault_step = int(math.ceil(s.fault_start / dt - 1e-9))
        tried = _run_schedules(s, open_loop_family(fault_step, n_steps), kwargs, batch)
        for passing, name in ((False, "best open loop"), (True, "best open loop meeting the envelope")):
            pool = [rf for rf in tried if rf[0].meets_envelope or not passing]
            if not pool:
                continue
            first, f = max(pool, key=lambda rf: rf[0].reward)
            start = int(np.flatnonzero(f.any(axis=1))[0]) if f.any() else fault_step
            finer = [schedule(t, start, n_steps) for t in refine(f.sum(axis=0))]
            pool += [rf for rf in _run_schedules(s, finer, kwargs, batch) if rf[0].meets_envelope or not passing]
            r, f = max(pool, key=lambda rf: rf[0].reward)
            out.append(dataclasses.replace(r, controller=name, schedule=f.tolist()))
    return out


def _run_schedules(s: Scenario, family: list[np.ndarray], kwargs: dict, batch: int) -> list[tuple]:
    """(result, schedule) of every schedule of ``family`` on scenario ``s``."""
    out = []
    for start in range(0, len(family), batch):
        part = np.array(family[start:start + batch])
        out += zip(run(OpenLoopSchedule(part), [s] * len(part), kwargs), part)
    return out


def table_rows(results: Sequence[CaseResult]) -> list[dict]:
    """Flat rows (one per controller and case) for CSV / JSON."""
    rows = []
    for r in results:
        row = {"controller": r.controller, "fault_bus": r.fault_bus, "fault_duration": r.fault_duration,
               "fault_start": r.fault_start, "operating_point": r.operating_point,
               "reward": round(r.reward, 3), "meets_envelope": r.meets_envelope, "diverged": r.diverged,
               "steps": r.steps}
        row.update({f"shed_mw_{b}": round(mw, 2) for b, mw in r.shed_mw.items()})
        for bus, times in r.recovery_s.items():
            row.update({f"t{level:g}_{bus}": (None if math.isinf(x) else round(x, 3)) for level, x in times.items()})
        rows.append(row)
    return rows


def to_csv(results: Sequence[CaseResult]) -> str:
    rows = table_rows(results)
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def to_markdown(results: Sequence[CaseResult], title: str = "") -> str:
    """Two tables: per case and controller (reward, envelope, MW shed, seconds after clearing
    to 0.8 / 0.9 / 0.95 pu at each observed bus), and per controller the totals."""
    lines = [f"### {title}", ""] if title else []
    lines += ["| case | controller | reward | envelope | MW shed 504 / 507 / 518 | "
              + " | ".join(f"{b}: s to 0.8 / 0.9 / 0.95 pu" for b in OBSERVED) + " |",
              "|---|---|---|---|---|" + "---|" * len(OBSERVED)]
    for r in sorted(results, key=lambda r: (r.operating_point != "base", r.operating_point, r.fault_bus is None,
                                            r.fault_bus or 0, r.fault_duration)):
        shed = " / ".join(f"{r.shed_mw[b]:.0f}" for b in CONTROLLED)
        rec = " | ".join(" / ".join(_seconds(r.recovery_s[b][lv]) for lv in LEVELS) for b in OBSERVED)
        lines.append(f"| {r.case} | {r.controller} | {r.reward:.1f}{' (diverged)' if r.diverged else ''} | "
                     f"{'pass' if r.meets_envelope else 'FAIL'} | {shed} | {rec} |")
    lines += ["", "| controller | total reward | envelope passed | MW shed in all |", "|---|---|---|---|"]
    for name, group in summary(results).items():
        lines.append(f"| {name} | {group['total_reward']:.1f} | {group['passed']} / {group['cases']} | "
                     f"{group['shed_mw']:.0f} |")
    return "\n".join(lines) + "\n"


def summary(results: Sequence[CaseResult]) -> dict[str, dict]:
    """Per controller: total reward, cases passing the envelope, MW shed in all."""
    out: dict[str, dict] = {}
    for r in results:
        g = out.setdefault(r.controller, {"total_reward": 0.0, "passed": 0, "cases": 0, "shed_mw": 0.0})
        g["total_reward"] += r.reward
        g["passed"] += int(r.meets_envelope)
        g["cases"] += 1
        g["shed_mw"] += sum(r.shed_mw.values())
    return out


def _seconds(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:.2f}"


def to_json(results: Sequence[CaseResult]) -> str:
    return json.dumps({"cases": table_rows(results), "summary": summary(results)}, default=_json_default)


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(type(value))


def write(results: Sequence[CaseResult], directory: Path, stem: str, title: str = "") -> tuple[Path, Path]:
    """``directory/stem.csv`` and ``stem.md``; returns both paths."""
    directory.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = directory / f"{stem}.csv", directory / f"{stem}.md"
    csv_path.write_text(to_csv(results))
    md_path.write_text(to_markdown(results, title))
    return csv_path, md_path

